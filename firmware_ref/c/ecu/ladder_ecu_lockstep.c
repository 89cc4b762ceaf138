/*
 * ladder_ecu_lockstep.c - the C ECU process in lock-step with a `ladder plant` process on the
 * raw SocketCAN socket of the Linux platform: the ECU side of the protocol of
 * can_io/nodes/sync.py (serve_lockstep_ecu), so that a run does not depend on the speed of
 * either process and gives the trace of a run in one process, to the bit.
 *
 *   HilSync 0x6C0 (plant -> ECU), 8 bytes: kind, count, t_us (uint48, little-endian):
 *     START the run begins; TIME t the frames that follow are received at t; CYCLE t, count
 *     run cycle k at t (count: the frames the plant sent since the previous CYCLE, mod 256);
 *     END t the run is over.
 *   HilReply 0x6C1 (ECU -> plant), 8 bytes: kind, frames sent, 1 = every frame of the plant
 *     arrived, k (uint32, little-endian), 0: HELLO every 0.2 s until the START, DONE after
 *     cycle k's frames.
 *
 * A plant that does not start within the connect timeout, or sends nothing for 10 s once
 * started: one line, exit 3 (as `ladder ecu` exits on a LockstepError). SIGINT/SIGTERM: the
 * report of what was served, exit 130/143. The ECU's own frames and replies met on the bus
 * are dropped; the bus errors are counted and survived (ladder_ecu_platform.h).
 */
#define _POSIX_C_SOURCE 200809L /* poll, clock_gettime */

#include "ladder_ecu_lockstep.h"

#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#define SYNC_ID 0x6C0u
#define REPLY_ID 0x6C1u
#define SYNC_LENGTH 8u
#define SYNC_START 0u
#define SYNC_TIME 1u
#define SYNC_CYCLE 2u
#define SYNC_END 3u
#define REPLY_HELLO 0u
#define REPLY_DONE 1u
#define HELLO_INTERVAL_NS (NS_PER_S / 5)
#define IDLE_TIMEOUT_NS (10 * NS_PER_S)
#define NS_PER_MS 1000000LL
#define MAX_WAIT_MS 1000LL /* the longest poll: a longer wait is polled again (int milliseconds) */

/* what the ECU served: cycles run, data frames received and sent, the simulated end time (us) */
typedef struct {
    uint32_t cycles;
    uint32_t received;
    uint32_t sent;
    int64_t end_us;
} served_t;

static int64_t monotonic_ns(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (int64_t)now.tv_sec * NS_PER_S + now.tv_nsec;
}

/* a HilReply frame (sync.reply_frame) */
static ladder_ecu_frame_t reply_frame(unsigned kind, uint32_t k, unsigned sent, int complete)
{
    ladder_ecu_frame_t frame;
    memset(&frame, 0, sizeof frame);
    frame.can_id = REPLY_ID;
    frame.len = SYNC_LENGTH;
    frame.data[0] = (uint8_t)kind;
    frame.data[1] = (uint8_t)sent;
    frame.data[2] = (uint8_t)(complete != 0);
    for (unsigned i = 0; i < 4u; i++) {
        frame.data[3u + i] = (uint8_t)(k >> (8u * i));
    }
    return frame;
}

/* a frame within timeout_ns (ns), into *frame: a PLATFORM_* verdict (NONE after the timeout
   or a signal) */
static int next_frame(platform_t *p, ladder_ecu_frame_t *frame, int64_t timeout_ns)
{
    struct pollfd wait = {p->sock, POLLIN, 0};
    int64_t timeout_ms = timeout_ns > 0 ? (timeout_ns + NS_PER_MS - 1) / NS_PER_MS : 0;
    if (poll(&wait, 1, (int)(timeout_ms < MAX_WAIT_MS ? timeout_ms : MAX_WAIT_MS)) <= 0) {
        return PLATFORM_NONE; /* EINTR: a signal, the caller looks at the stop flag */
    }
    int64_t receive_us; /* the kernel's stamp: unused, lock-step frames are received at the TIME's t */
    return platform_receive(p, frame, &receive_us);
}

static void report(const platform_t *p, const ladder_ecu_t *ecu, const served_t *served)
{
    char bus_line[BUS_ERRORS_LINE_LEN];
    describe_errors(&p->errors, bus_line, sizeof bus_line);
    printf("ladder ecu: lock-step over socketcan %s\n", p->channel);
    printf("  ECU lock-step: %u cycles to t = %g s, %u frames received, %u sent\n", (unsigned)served->cycles,
           (double)served->end_us / 1e6, (unsigned)served->received, (unsigned)served->sent);
    printf("  ECU %s\n", bus_line);
    report_ecu(ecu);
}

/* a HilSync frame: START, TIME, CYCLE (the ECU's cycle, its frames, DONE) or END; 1 at the END */
static int on_sync(platform_t *p, ladder_ecu_t *ecu, const ladder_ecu_frame_t *sync, served_t *served,
                   int64_t *now_us, unsigned *received_since_cycle)
{
    int64_t t_us = 0;
    for (unsigned i = 0; i < 6u; i++) {
        t_us |= (int64_t)sync->data[2u + i] << (8u * i);
    }
    if (sync->data[0] == SYNC_TIME) {
        *now_us = t_us;
    } else if (sync->data[0] == SYNC_CYCLE) {
        int complete = (*received_since_cycle & 0xFFu) == sync->data[1];
        *received_since_cycle = 0;
        *now_us = t_us;
        uint32_t k = ladder_ecu_cycles(ecu);
        ladder_ecu_frame_t out[LADDER_ECU_TX_FRAMES];
        unsigned count = ladder_ecu_cycle(ecu, t_us, out);
        send_frames(p, out, count);
        ladder_ecu_frame_t done = reply_frame(REPLY_DONE, k, count, complete);
        send_frames(p, &done, 1);
        served->cycles++;
        served->sent += count;
    } else if (sync->data[0] == SYNC_END) {
        served->end_us = t_us;
        return 1;
    }
    return 0; /* START, or a kind of a later protocol: the run has started */
}

int serve_lockstep(platform_t *p, ladder_ecu_t *ecu, double connect_timeout_s, const volatile sig_atomic_t *stop)
{
    served_t served = {0, 0, 0, 0};
    const ladder_ecu_frame_t hello = reply_frame(REPLY_HELLO, 0, 0, 1);
    int64_t connect_deadline_ns = monotonic_ns() + (int64_t)(connect_timeout_s * (double)NS_PER_S);
    int64_t next_hello_ns = 0, heard_ns = monotonic_ns(); /* heard: when the plant last sent something */
    int64_t now_us = 0;
    unsigned received_since_cycle = 0;
    int started = 0;
    while (*stop == 0) {
        int64_t wall_ns = monotonic_ns(), wait_ns;
        if (!started) {
            if (wall_ns >= connect_deadline_ns) {
                fprintf(stderr, "ladder_ecu: no lock-step plant started within %g s: start `ladder plant -i "
                        "socketcan -c %s` (or give a longer --connect-timeout)\n", connect_timeout_s, p->channel);
                return 3;
            }
            if (wall_ns >= next_hello_ns) {
                send_frames(p, &hello, 1);
                next_hello_ns = wall_ns + HELLO_INTERVAL_NS;
            }
            wait_ns = next_hello_ns < connect_deadline_ns ? next_hello_ns - wall_ns : connect_deadline_ns - wall_ns;
        } else {
            if (wall_ns >= heard_ns + IDLE_TIMEOUT_NS) {
                fprintf(stderr, "ladder_ecu: the plant sent nothing for %g s (t = %lld us, cycle %u): did `ladder "
                        "plant` stop?\n", (double)IDLE_TIMEOUT_NS / NS_PER_S, (long long)now_us,
                        (unsigned)ladder_ecu_cycles(ecu));
                return 3;
            }
            wait_ns = heard_ns + IDLE_TIMEOUT_NS - wall_ns;
        }
        ladder_ecu_frame_t frame;
        int taken = next_frame(p, &frame, wait_ns);
        if (taken == PLATFORM_NONE || taken == PLATFORM_FAILED) {
            continue;
        }
        heard_ns = monotonic_ns();
        if (taken == PLATFORM_SKIPPED) {
            continue;
        }
        if (frame.can_id == SYNC_ID && !frame.fd && frame.len == SYNC_LENGTH) {
            started = 1;
            if (on_sync(p, ecu, &frame, &served, &now_us, &received_since_cycle)) {
                report(p, ecu, &served);
                return 0;
            }
        } else if (started && frame.can_id != REPLY_ID) { /* before the run, or our replies: dropped */
            ladder_ecu_receive(ecu, &frame, now_us);
            if ((frame.can_id & (LADDER_ECU_RTR_FLAG | LADDER_ECU_ERR_FLAG)) == 0 && !frame.fd) {
                received_since_cycle++; /* a data frame, counted against the CYCLE's count */
                served.received++;
            }
        }
    }
    served.end_us = now_us;
    report(p, ecu, &served);
    fprintf(stderr, "ladder ecu: interrupted by %s: no trace, report of the first %.2f s\n",
            *stop == SIGINT ? "SIGINT" : "SIGTERM", (double)now_us / 1e6);
    return 128 + *stop;
}
