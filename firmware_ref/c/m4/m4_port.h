/*
 * m4_port.h - force-included (-include) into every source of the Cortex-M4 build
 * (docs/pil.md): what picolibc lacks for ladder_harness.c, so that the harness and
 * the cycle compile unchanged.
 *
 * picolibc declares clock_gettime() only where _POSIX_TIMERS is defined (not on a
 * bare-metal ARM target); the harness's benchmark mode uses it. m4_support.c defines
 * it from semihosting's host clock (gettimeofday: microseconds). The protocol mode,
 * which is what `ladder vectors verify` runs, never calls it.
 */
#ifndef M4_PORT_H
#define M4_PORT_H

#include <time.h>

#ifndef CLOCK_MONOTONIC
#define CLOCK_MONOTONIC 4 /* picolibc's value; the only clock the harness asks for */
int clock_gettime(clockid_t clock_id, struct timespec *now);
#endif

#endif /* M4_PORT_H */
