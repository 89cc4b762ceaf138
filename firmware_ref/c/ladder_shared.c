/*
 * ladder_shared.c - the C twin as a host shared library, so that a lock-step run's ECU
 * node runs the C cycle (`ladder hil --controller c`; tools/core/c_cycle.py loads it with
 * ctypes; docs/c_twin.md "The C cycle in the loop").
 *
 * One translation unit, as the harness: the cycle's sources are included, compiled with
 * the strict flags plus -shared -fPIC. It exports ladder_initial_state and ladder_step
 * (ladder_cycle.h) unchanged, and the one thing a caller outside C cannot know: the size
 * of the state it must allocate.
 */
#include <stddef.h>

#include "ladder_cycle.h"

#include "ladder_cycle.c"
#include "ladder_state_machine.c"

size_t ladder_state_size(void);

/* sizeof(ladder_state_t), bytes: the caller allocates the state, as on the MCU */
size_t ladder_state_size(void)
{
    return sizeof(ladder_state_t);
}
