/*
 * ladder_ecu_lockstep.h - the C ECU process in lock-step with a `ladder plant` process
 * (ladder_ecu_lockstep.c; the protocol: can_io/nodes/sync.py).
 */
#ifndef LADDER_ECU_LOCKSTEP_H
#define LADDER_ECU_LOCKSTEP_H

#include <signal.h>

#include "ladder_ecu.h"
#include "ladder_ecu_platform.h"

#define LOCKSTEP_CONNECT_TIMEOUT_S 30.0 /* can_io.defaults.DEFAULT_CONNECT_TIMEOUT_S */

/* serve the lock-step protocol on p's socket with ecu until the plant's END (0), a stop signal
   (*stop set: report, 128 + the signal) or a plant that does not start within
   connect_timeout_s or goes silent for 10 s (one line, 3); prints the report of `ladder ecu`
   in lock-step */
int serve_lockstep(platform_t *p, ladder_ecu_t *ecu, double connect_timeout_s, const volatile sig_atomic_t *stop);

#endif
