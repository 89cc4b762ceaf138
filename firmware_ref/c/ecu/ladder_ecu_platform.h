/*
 * ladder_ecu_platform.h - the Linux platform's raw SocketCAN socket (ladder_ecu_linux.c), shared by
 * its two loops: real time (ladder_ecu_linux.c) and lock-step (ladder_ecu_lockstep.c).
 */
#ifndef LADDER_ECU_PLATFORM_H
#define LADDER_ECU_PLATFORM_H

#include <stdint.h>

#include "ladder_ecu.h"
#include "ladder_ecu_report.h"

/* what platform_receive took off the socket */
#define PLATFORM_FAILED (-1) /* the receive failed (counted in the bus errors) */
#define PLATFORM_NONE 0      /* nothing queued */
#define PLATFORM_SKIPPED 1   /* a frame not for the ECU: its own, or of neither CAN_MTU nor CANFD_MTU bytes */
#define PLATFORM_FRAME 2     /* a frame for the ECU */

typedef struct {
    int sock;
    int timer;
    int64_t start_ns; /* CLOCK_MONOTONIC at the start of the run */
    const char *channel;
    bus_errors_t errors;
} platform_t;

/* the raw socket bound to channel (CAN FD frames, error frames, receive time stamps on); one
   line and exit 3 when it cannot be opened */
int open_can_socket(const char *channel);
/* one frame from the socket without waiting, into *received with its kernel receive time
   (us since p->start_ns) in *t_us: a PLATFORM_* verdict; error frames are counted in p->errors
   and handed on; a bus gone for 2 s: one line and exit 3 */
int platform_receive(platform_t *p, ladder_ecu_frame_t *received, int64_t *t_us);
/* a failed receive with errno number: counted, 1 ms pause; after 2 s of "gone" errnos, exit 3 */
void receive_failed(bus_errors_t *errors, int number, const char *channel);
/* count frames onto the bus without blocking; a failed send is counted, the frame lost */
void send_frames(platform_t *p, const ladder_ecu_frame_t *frames, unsigned count);

#endif
