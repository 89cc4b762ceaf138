/*
 * ladder_ecu_report.c - the Linux ECU process's bus errors and summary (ladder_ecu_report.h).
 */
#define _GNU_SOURCE /* strerrorname_np */

#include "ladder_ecu_report.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* SocketCAN error classes (linux/can/error.h), as reception.error_frame_condition reads them */
#define ERR_CRTL 0x004u
#define ERR_BUSOFF 0x040u
#define ERR_RESTARTED 0x100u
#define CRTL_PASSIVE 0x30u
#define CRTL_WARNING 0x0Cu

const char *errno_name(int number)
{
    const char *name = strerrorname_np(number);
    return name != NULL ? name : "E?";
}

void bus_errors_count(bus_errors_t *errors, const char *kind, const char *text)
{
    unsigned index = 0;
    while (index < errors->kinds && strcmp(errors->kind[index], kind) != 0) {
        index++;
    }
    if (index == errors->kinds) {
        if (errors->kinds == MAX_ERROR_KINDS) {
            index = MAX_ERROR_KINDS - 1; /* more kinds than slots: the last slot takes the rest */
        } else {
            snprintf(errors->kind[index], ERROR_KIND_LEN, "%s", kind);
            errors->kinds++;
        }
    }
    errors->count[index]++;
    snprintf(errors->last, ERROR_TEXT_LEN, "%s", text);
}

void bus_errors_count_os(bus_errors_t *errors, const char *action, int number)
{
    char kind[ERROR_KIND_LEN], text[ERROR_TEXT_LEN];
    snprintf(kind, sizeof kind, "%s OSError %s", action, errno_name(number));
    snprintf(text, sizeof text, "%s: [Errno %d] %s", action, number, strerror(number));
    bus_errors_count(errors, kind, text);
}

static const char *error_frame_condition(uint32_t error_class, unsigned controller)
{
    if (error_class & ERR_BUSOFF) {
        return "bus-off";
    }
    if ((error_class & ERR_CRTL) && (controller & CRTL_PASSIVE)) {
        return "error-passive";
    }
    if ((error_class & ERR_CRTL) && (controller & CRTL_WARNING)) {
        return "error-warning";
    }
    if (error_class & ERR_RESTARTED) {
        return "restarted";
    }
    return "other";
}

void bus_errors_count_error_frame(bus_errors_t *errors, uint32_t error_class, unsigned controller)
{
    char kind[ERROR_KIND_LEN], text[ERROR_TEXT_LEN];
    snprintf(kind, sizeof kind, "error frame %s", error_frame_condition(error_class, controller));
    snprintf(text, sizeof text, "error frame 0x%08X", (unsigned)error_class);
    bus_errors_count(errors, kind, text);
}

void describe_errors(const bus_errors_t *errors, char *line, size_t size)
{
    if (errors->kinds == 0) {
        snprintf(line, size, "bus errors: none");
        return;
    }
    size_t used = (size_t)snprintf(line, size, "bus errors: ");
    for (unsigned i = 0; i < errors->kinds && used < size; i++) {
        used += (size_t)snprintf(line + used, size - used, "%s%s %lu", i ? ", " : "", errors->kind[i],
                                 errors->count[i]);
    }
    if (used < size) {
        snprintf(line + used, size - used, " (last: %s)", errors->last);
    }
}

static int compare_int64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* nearest-rank percentile (realtime.percentile) of count sorted values, in us: the value of
   rank ceil(percent / 100 * count) */
static double percentile_us(const int64_t *sorted, uint32_t count, uint32_t percent)
{
    if (count == 0) {
        return 0.0;
    }
    uint64_t rank = ((uint64_t)percent * count + 99u) / 100u;
    return (double)sorted[rank > 0 ? rank - 1 : 0] / NS_PER_US;
}

void report_summary(const run_record_t *run, const bus_errors_t *errors, const ladder_ecu_t *ecu)
{
    uint32_t late = 0, n = run->activations;
    for (uint32_t i = 0; i < n; i++) {
        late += run->lateness_ns[i] >= CYCLE_US * NS_PER_US;
    }
    qsort(run->lateness_ns, n, sizeof *run->lateness_ns, compare_int64);
    qsort(run->execution_ns, n, sizeof *run->execution_ns, compare_int64);
    double max_lateness = n ? (double)run->lateness_ns[n - 1] / NS_PER_US : 0.0;
    double max_execution = n ? (double)run->execution_ns[n - 1] / NS_PER_US : 0.0;
    char bus_line[BUS_ERRORS_LINE_LEN];
    describe_errors(errors, bus_line, sizeof bus_line);
    printf("ladder ecu: real time over socketcan %s\n", run->channel);
    printf("  ecu: %u activations, start lateness median %.0f us, p99 %.0f us, max %.0f us; %u started 10 ms late "
           "or more, %u overruns; execution median %.0f us, max %.0f us; %s\n", (unsigned)n,
           percentile_us(run->lateness_ns, n, 50), percentile_us(run->lateness_ns, n, 99), max_lateness,
           (unsigned)late, (unsigned)run->overruns, percentile_us(run->execution_ns, n, 50), max_execution,
           run->scheduling);
    printf("  ecu: %s\n", bus_line);
    report_ecu(ecu);
}

void report_ecu(const ladder_ecu_t *ecu)
{
    static const char *const states[] = {"INIT", "STANDBY", "ACTIVE", "FAULT"};
    uint8_t state = ladder_ecu_state(ecu);
    ladder_ecu_counts_t c;
    ladder_ecu_counts(ecu, &c);
    printf("  ECU (" LABEL "): %u cycles, final state %s\n", (unsigned)ladder_ecu_cycles(ecu),
           state < 4 ? states[state] : "?");
    printf("  ECU received: accepted %u, error %u, remote %u, extended %u, fd %u, unknown_id %u, ignored %u, "
           "dlc %u, crc %u, counter_repeat %u, counter_skip %u, frames_lost %u, stale %u\n",
           c.accepted, c.error, c.remote, c.extended, c.fd, c.unknown_id, c.ignored, c.dlc, c.crc,
           c.counter_repeat, c.counter_skip, c.frames_lost, c.stale);
    fflush(stdout);
}
