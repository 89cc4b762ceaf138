/*
 * ladder_ecu_shared.c - the portable C ECU node as a host shared library, so that a lock-step
 * run's ECU node is the whole C ECU (tools/core/c_ecu.py loads it with ctypes; docs/c_twin.md
 * "The C ECU").
 *
 * One translation unit, as ladder_shared.c: the ECU, the generated codec and the cycle's sources
 * are included, compiled with the strict flags plus -shared -fPIC. It exports ladder_ecu.h
 * unchanged, and the one thing a caller outside C cannot know: the size of the ECU state it
 * must allocate.
 */
#include <stddef.h>

#include "ladder_ecu.h"

#include "ladder_ecu.c"
#include "ladder_dbc.c"
#include "ladder_cycle.c"
#include "ladder_state_machine.c"

size_t ladder_ecu_size(void);

/* sizeof(ladder_ecu_t), bytes: the caller allocates the state, as on the MCU */
size_t ladder_ecu_size(void)
{
    return sizeof(ladder_ecu_t);
}
