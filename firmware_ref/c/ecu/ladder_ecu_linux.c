/*
 * ladder_ecu_linux.c - the Linux platform of the C ECU: main() of the ECU process on a
 * SocketCAN bus (docs/hil.md, docs/vcan.md).
 *
 * Everything the portable ECU (ladder_ecu.h: E2E, mailboxes, frame acceptance, the cycle,
 * the frames a cycle sends) does not do, and an MCU port replaces: the CAN driver, the
 * clock, the scheduler and the summary. It mirrors the Python `ladder ecu --realtime`
 * (can_io/nodes/realtime.py run_ecu_realtime, can_io/reception.py BusErrors):
 *   - a raw SocketCAN socket with CAN FD frames on (so FD frames are received and counted),
 *     error frames on (CAN_RAW_ERR_FILTER) and kernel receive time stamps (SO_TIMESTAMPNS,
 *     CLOCK_REALTIME, mapped to CLOCK_MONOTONIC when read); its own frames are dropped
 *     uncounted, as the Python loop drops the node's tx ids;
 *   - cycle k due at start + k * 10 ms: a timerfd on CLOCK_MONOTONIC with absolute expiries
 *     wakes the loop, so lateness never accumulates; frames are received until the
 *     deadline, then at most DRAIN_LIMIT more already queued; the cycle latches at
 *     max(deadline, now) and sends its five frames (MSG_DONTWAIT: a full queue loses the
 *     frame, counted, never blocks the cycle);
 *   - SCHED_FIFO at --rt-priority where permitted (else the default scheduler, said in the
 *     report); SIGINT/SIGTERM stop the run at the next cycle: report, exit 130/143;
 *   - receive and send errors counted by kind and survived (1 ms pause after a failed
 *     receive); every receive failing with ENODEV/ENXIO/ENETDOWN/EBADF for 2 s: the
 *     interface is gone, one line, exit 3.
 * With --lockstep, main() hands the socket to the lock-step server instead
 * (ladder_ecu_lockstep.c: the plant's simulated clock, no timer, no scheduling class).
 * Exit codes: 0 done, 2 bad usage, 3 environment (no AF_CAN, no such interface, bus gone).
 * The bus errors' counting and the summary: ladder_ecu_report.c.
 */
#define _GNU_SOURCE /* strerrorname_np; the Linux socket and CAN headers */

#include <errno.h>
#include <limits.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#include "ladder_ecu.h"
#include "ladder_ecu_lockstep.h"
#include "ladder_ecu_platform.h"
#include "ladder_ecu_report.h"

#define PROGRAM "ladder_ecu"
#define USAGE "usage: ladder_ecu [--lockstep [--connect-timeout S]] [--channel CH] [--duration S] " \
              "[--rt-priority P] [--law off|feedforward|full] [--observer mimo|paper]"

#define DRAIN_LIMIT 64                 /* frames taken after a deadline (realtime.py DRAIN_LIMIT) */
#define ERROR_PAUSE_NS 1000000LL       /* pause after a failed receive (reception.ERROR_PAUSE_S) */
#define GONE_AFTER_NS (2 * NS_PER_S)   /* reception.GONE_AFTER_S */
#define MAX_DURATION_S 86400.0         /* the lateness records of a day: 8.64 M cycles, 138 MB */
typedef struct {
    const char *channel;
    double duration_s;
    int rt_priority;
    int law;
    int observer;
    int lockstep;             /* 1: serve the lock-step protocol (ladder_ecu_lockstep.c), else real time */
    double connect_timeout_s; /* with --lockstep: the longest wait for the plant's START */
} options_t;

static volatile sig_atomic_t stop_signal = 0;
static ladder_ecu_t ecu; /* statically allocated, as on the MCU */

static void on_stop_signal(int signum)
{
    if (stop_signal == 0) {
        stop_signal = signum;
    }
}

static int64_t clock_ns(clockid_t clock)
{
    struct timespec now;
    clock_gettime(clock, &now);
    return (int64_t)now.tv_sec * NS_PER_S + now.tv_nsec;
}

static void usage_error(const char *what, const char *value)
{
    fprintf(stderr, PROGRAM ": %s%s%s%s; " USAGE "\n", what, value ? " '" : "", value ? value : "",
            value ? "'" : "");
    exit(2);
}

static int choice(const char *value, const char *const names[], int count, const char *option)
{
    for (int i = 0; i < count; i++) {
        if (strcmp(value, names[i]) == 0) {
            return i;
        }
    }
    usage_error(option, value);
    return -1;
}

static options_t parse_options(int argc, char **argv)
{
    static const char *const laws[] = {"off", "feedforward", "full"};         /* LADDER_LAW_* */
    static const char *const observers[] = {"mimo", "paper"};                /* LADDER_OBSERVER_* */
    options_t options = {"vcan0", 60.0, 10, 2, 0, 0, LOCKSTEP_CONNECT_TIMEOUT_S};
    for (int i = 1; i < argc; i++) {
        const char *option = argv[i];
        if (strcmp(option, "--help") == 0 || strcmp(option, "-h") == 0) {
            printf(USAGE "\n  defaults: real time (--lockstep: follow a `ladder plant` through the lock-step "
                   "protocol until its END; --duration and --rt-priority do not apply) --connect-timeout 30 "
                   "--channel vcan0 --duration 60 --rt-priority 10 (0: the default scheduler) --law full "
                   "--observer mimo\n");
            exit(0);
        }
        if (strcmp(option, "--lockstep") == 0) {
            options.lockstep = 1;
            continue;
        }
        if (i + 1 >= argc) {
            usage_error(strncmp(option, "--", 2) == 0 ? "missing value or unknown option" : "unexpected argument",
                        option);
        }
        const char *value = argv[++i];
        char *end = NULL;
        if (strcmp(option, "--channel") == 0) {
            if (value[0] == '\0' || strlen(value) >= IFNAMSIZ) {
                usage_error("--channel: an interface name of 1 to 15 characters, got", value);
            }
            options.channel = value;
        } else if (strcmp(option, "--duration") == 0) {
            options.duration_s = strtod(value, &end);
            if (end == value || *end != '\0' || !(options.duration_s > 0.0) || options.duration_s > MAX_DURATION_S) {
                usage_error("--duration: seconds, more than 0 and at most 86400, got", value);
            }
        } else if (strcmp(option, "--connect-timeout") == 0) {
            options.connect_timeout_s = strtod(value, &end);
            if (end == value || *end != '\0' || !(options.connect_timeout_s > 0.0) ||
                options.connect_timeout_s > MAX_DURATION_S) {
                usage_error("--connect-timeout: seconds, more than 0 and at most 86400, got", value);
            }
        } else if (strcmp(option, "--rt-priority") == 0) {
            long priority = strtol(value, &end, 10);
            if (end == value || *end != '\0' || priority < 0 || priority > 99) {
                usage_error("--rt-priority: a whole number 0..99, got", value);
            }
            options.rt_priority = (int)priority;
        } else if (strcmp(option, "--law") == 0) {
            options.law = choice(value, laws, 3, "--law: off, feedforward or full, got");
        } else if (strcmp(option, "--observer") == 0) {
            options.observer = choice(value, observers, 2, "--observer: mimo or paper, got");
        } else {
            usage_error("unknown option", option);
        }
    }
    return options;
}

/* ---- bus errors (reception.BusErrors) ---- */

static int is_gone(int number)
{
    return number == ENODEV || number == ENXIO || number == ENETDOWN || number == EBADF;
}

/* a failed receive: counted; after GONE_AFTER_NS of "gone" errnos, one line and exit 3 */
void receive_failed(bus_errors_t *errors, int number, const char *channel)
{
    bus_errors_count_os(errors, "receive", number);
    if (!is_gone(number)) {
        errors->gone_since_ns = -1;
    } else {
        int64_t now = clock_ns(CLOCK_MONOTONIC);
        if (errors->gone_since_ns < 0) {
            errors->gone_since_ns = now;
        } else if (now - errors->gone_since_ns >= GONE_AFTER_NS) {
            fprintf(stderr, PROGRAM ": the bus (socketcan channel '%s') is gone: every receive for %.1f s failed "
                    "with %s (%s); check the interface (cable, driver, `ip link`) and start again\n", channel,
                    (double)(now - errors->gone_since_ns) / NS_PER_S, errno_name(number), strerror(number));
            exit(3);
        }
    }
    struct timespec pause = {0, ERROR_PAUSE_NS};
    nanosleep(&pause, NULL);
}

/* ---- the socket ---- */

static void environment_error(const char *what, const char *channel, int number, const char *hint)
{
    fprintf(stderr, PROGRAM ": cannot open socketcan channel '%s': %s: %s; %s\n", channel, what,
            strerror(number), hint);
    exit(3);
}

int open_can_socket(const char *channel)
{
    int sock = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (sock < 0) {
        environment_error("socket(AF_CAN)", channel, errno,
                          "this kernel has no SocketCAN (modprobe can_raw), or run it in the vcan tier's VM "
                          "(docs/vcan.md)");
    }
    int on = 1;
    can_err_mask_t error_mask = CAN_ERR_MASK;
    if (setsockopt(sock, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0 ||
        setsockopt(sock, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &error_mask, sizeof error_mask) != 0 ||
        setsockopt(sock, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0) {
        environment_error("setsockopt", channel, errno, "a kernel with CAN FD support (Linux 3.6 or later)");
    }
    struct sockaddr_can address;
    memset(&address, 0, sizeof address);
    address.can_family = AF_CAN;
    unsigned index = if_nametoindex(channel);
    if (index == 0) {
        environment_error("no such interface", channel, errno,
                          "create it (ip link add dev vcan0 type vcan; ip link set up vcan0) or give --channel");
    }
    address.can_ifindex = (int)index;
    if (bind(sock, (struct sockaddr *)&address, sizeof address) != 0) {
        environment_error("bind", channel, errno, "check the interface (ip link)");
    }
    return sock;
}

/* the kernel's receive stamp of a message (CLOCK_REALTIME) on CLOCK_MONOTONIC, at most now_ns */
static int64_t receive_time_ns(struct msghdr *message, int64_t now_ns)
{
    for (struct cmsghdr *c = CMSG_FIRSTHDR(message); c != NULL; c = CMSG_NXTHDR(message, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
            struct timespec stamp;
            memcpy(&stamp, CMSG_DATA(c), sizeof stamp);
            int64_t realtime_to_monotonic = clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC);
            int64_t stamped = (int64_t)stamp.tv_sec * NS_PER_S + stamp.tv_nsec - realtime_to_monotonic;
            return stamped < now_ns ? stamped : now_ns;
        }
    }
    return now_ns;
}

/* ---- the loop (realtime.py _ecu_loop, _receive_until) ---- */

int platform_receive(platform_t *p, ladder_ecu_frame_t *received, int64_t *t_us)
{
    struct canfd_frame frame;
    char control[CMSG_SPACE(sizeof(struct timespec))];
    struct iovec io = {&frame, sizeof frame};
    struct msghdr message;
    memset(&message, 0, sizeof message);
    message.msg_iov = &io;
    message.msg_iovlen = 1;
    message.msg_control = control;
    message.msg_controllen = sizeof control;
    ssize_t size = recvmsg(p->sock, &message, MSG_DONTWAIT);
    if (size < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
            p->errors.gone_since_ns = -1; /* the socket answers: the interface is there */
            return PLATFORM_NONE;
        }
        receive_failed(&p->errors, errno, p->channel);
        return PLATFORM_FAILED;
    }
    p->errors.gone_since_ns = -1;
    if (size != CAN_MTU && size != CANFD_MTU) {
        bus_errors_count(&p->errors, "receive short frame", "receive: a frame of neither CAN_MTU nor CANFD_MTU bytes");
        return PLATFORM_SKIPPED;
    }
    if (frame.can_id & CAN_ERR_FLAG) {
        bus_errors_count_error_frame(&p->errors, frame.can_id & CAN_ERR_MASK, frame.len > 1 ? frame.data[1] : 0u);
    }
    if (ladder_ecu_is_own(frame.can_id)) {
        return PLATFORM_SKIPPED;
    }
    int64_t now_ns = clock_ns(CLOCK_MONOTONIC);
    int64_t t_ns = receive_time_ns(&message, now_ns) - p->start_ns;
    received->can_id = frame.can_id;
    received->fd = size == CANFD_MTU;
    received->len = frame.len <= LADDER_ECU_MAX_DATA ? frame.len : LADDER_ECU_MAX_DATA;
    memcpy(received->data, frame.data, LADDER_ECU_MAX_DATA);
    *t_us = t_ns > 0 ? t_ns / NS_PER_US : 0;
    return PLATFORM_FRAME;
}

/* one frame from the socket, without waiting, filed with the ECU at its receive time: 1 one
   taken off the queue, 0 none, -1 failed */
static int receive_one(platform_t *p)
{
    ladder_ecu_frame_t received;
    int64_t t_us;
    int taken = platform_receive(p, &received, &t_us);
    if (taken == PLATFORM_FRAME) {
        ladder_ecu_receive(&ecu, &received, t_us);
    }
    return taken == PLATFORM_FAILED ? -1 : taken != PLATFORM_NONE;
}

/* frames until deadline_ns (monotonic), then at most DRAIN_LIMIT more already queued */
static void receive_until(platform_t *p, int64_t deadline_ns)
{
    struct pollfd waits[2] = {{p->sock, POLLIN, 0}, {p->timer, POLLIN, 0}};
    while (stop_signal == 0 && clock_ns(CLOCK_MONOTONIC) < deadline_ns) {
        if (poll(waits, 2, -1) < 0) {
            continue; /* EINTR: a signal; the loop looks at stop_signal */
        }
        if (waits[1].revents & POLLIN) {
            uint64_t expirations;
            if (read(p->timer, &expirations, sizeof expirations) < 0) {
                continue; /* EAGAIN: another reader took it; the clock decides */
            }
        }
        if (waits[0].revents) {
            receive_one(p);
        }
    }
    for (int drained = 0; drained < DRAIN_LIMIT && stop_signal == 0; drained++) {
        if (receive_one(p) != 1) {
            return; /* the queue is empty, or the socket failed (counted): the cycle runs now */
        }
    }
}

void send_frames(platform_t *p, const ladder_ecu_frame_t *frames, unsigned count)
{
    for (unsigned i = 0; i < count; i++) {
        struct canfd_frame frame;
        memset(&frame, 0, sizeof frame);
        frame.can_id = frames[i].can_id;
        frame.len = frames[i].len;
        memcpy(frame.data, frames[i].data, frames[i].len);
        size_t size = frames[i].fd ? CANFD_MTU : CAN_MTU;
        if (send(p->sock, &frame, size, MSG_DONTWAIT) != (ssize_t)size) {
            bus_errors_count_os(&p->errors, "send", errno);
        }
    }
}

static void start_timer(platform_t *p)
{
    p->timer = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    struct itimerspec schedule = {{0, CYCLE_US * NS_PER_US}, {p->start_ns / NS_PER_S, p->start_ns % NS_PER_S}};
    if (p->timer < 0 || timerfd_settime(p->timer, TFD_TIMER_ABSTIME, &schedule, NULL) != 0) {
        fprintf(stderr, PROGRAM ": timerfd on CLOCK_MONOTONIC: %s; a Linux kernel 2.6.25 or later\n",
                strerror(errno));
        exit(3);
    }
}

/* the socket on channel, time started before it opens (every frame it receives is stamped
   after the start), then the ready line */
static platform_t open_platform(const char *channel)
{
    platform_t p = {.start_ns = clock_ns(CLOCK_MONOTONIC), .channel = channel};
    p.sock = open_can_socket(channel);
    p.errors.gone_since_ns = -1;
    printf("ladder ecu: ready on socketcan %s (" LABEL ")\n", channel);
    fflush(stdout);
    return p;
}

static const char *realtime_scheduling(int priority, char *description, size_t size)
{
    if (priority <= 0) {
        return "SCHED_OTHER";
    }
    struct sched_param parameter = {.sched_priority = priority};
    if (sched_setscheduler(0, SCHED_FIFO, &parameter) != 0) {
        snprintf(description, size, "SCHED_OTHER (SCHED_FIFO %d not permitted: %s)", priority, strerror(errno));
    } else {
        snprintf(description, size, "SCHED_FIFO %d", priority);
    }
    return description;
}

int main(int argc, char **argv)
{
    options_t options = parse_options(argc, argv);
    if (ladder_ecu_init(&ecu, options.law, options.observer) != 0) {
        usage_error("the ECU refuses --law/--observer", NULL);
    }
    struct sigaction handler;
    memset(&handler, 0, sizeof handler);
    handler.sa_handler = on_stop_signal;
    sigemptyset(&handler.sa_mask);
    sigaction(SIGINT, &handler, NULL);
    sigaction(SIGTERM, &handler, NULL);
    if (options.lockstep) {
        platform_t p = open_platform(options.channel);
        int code = serve_lockstep(&p, &ecu, options.connect_timeout_s, &stop_signal);
        close(p.sock);
        return code;
    }
    uint32_t cycles = (uint32_t)(options.duration_s * 1e6 / (double)CYCLE_US + 0.5); /* rounded */
    cycles = cycles > 0 ? cycles : 1;
    int64_t *lateness_ns = malloc(cycles * sizeof *lateness_ns);
    int64_t *execution_ns = malloc(cycles * sizeof *execution_ns);
    if (lateness_ns == NULL || execution_ns == NULL) {
        fprintf(stderr, PROGRAM ": no memory for the lateness records of %u cycles; give a shorter --duration\n",
                (unsigned)cycles);
        return 3;
    }
    char scheduling_text[96];
    const char *scheduling = realtime_scheduling(options.rt_priority, scheduling_text, sizeof scheduling_text);
    platform_t p = open_platform(options.channel);
    start_timer(&p);

    uint32_t activations = 0, overruns = 0;
    ladder_ecu_frame_t out[LADDER_ECU_TX_FRAMES];
    for (uint32_t k = 0; k < cycles && stop_signal == 0; k++) {
        int64_t deadline_ns = p.start_ns + (int64_t)k * CYCLE_US * NS_PER_US;
        receive_until(&p, deadline_ns);
        if (stop_signal != 0) {
            break;
        }
        int64_t begin_ns = clock_ns(CLOCK_MONOTONIC);
        lateness_ns[activations] = begin_ns - deadline_ns;
        int64_t latch_ns = begin_ns > deadline_ns ? begin_ns : deadline_ns;
        unsigned count = ladder_ecu_cycle(&ecu, (latch_ns - p.start_ns) / NS_PER_US, out);
        send_frames(&p, out, count);
        int64_t end_ns = clock_ns(CLOCK_MONOTONIC);
        execution_ns[activations++] = end_ns - begin_ns;
        overruns += end_ns > deadline_ns + CYCLE_US * NS_PER_US;
    }
    run_record_t run = {options.channel, scheduling, lateness_ns, execution_ns, activations, overruns};
    report_summary(&run, &p.errors, &ecu);
    close(p.timer);
    close(p.sock);
    free(lateness_ns);
    free(execution_ns);
    if (stop_signal != 0) {
        fprintf(stderr, "ladder ecu: interrupted by %s: no trace, report of the first %.2f s\n",
                stop_signal == SIGINT ? "SIGINT" : "SIGTERM", (double)activations * CYCLE_US / 1e6);
        return 128 + stop_signal;
    }
    return 0;
}
