/*
 * ladder_ecu_report.h - what the Linux ECU process counts and prints (ladder_ecu_linux.c):
 * its bus errors, counted by kind as can_io/reception.py BusErrors counts them, and its
 * summary in the format of the Python `ladder ecu --realtime` (can_io.nodes.realtime
 * JitterReport.lines(), tools/hil/output.py ecu_lines), so one parser reads both ECUs'.
 */
#ifndef LADDER_ECU_REPORT_H
#define LADDER_ECU_REPORT_H

#include <stddef.h>
#include <stdint.h>

#include "ladder_ecu.h"

#define NS_PER_US 1000LL
#define NS_PER_S 1000000000LL
#define CYCLE_US 10000LL /* TS_US: the ECU's cycle time */
#define LABEL "C ECU firmware, firmware_ref/c/ecu" /* what the ready line and the summary name */
#define MAX_ERROR_KINDS 16u
#define ERROR_KIND_LEN 48u
#define ERROR_TEXT_LEN 160u
#define BUS_ERRORS_LINE_LEN (MAX_ERROR_KINDS * (ERROR_KIND_LEN + 16u) + ERROR_TEXT_LEN) /* describe_errors */

/* receive and send errors and error frames, by kind, as reception.BusErrors counts them */
typedef struct {
    char kind[MAX_ERROR_KINDS][ERROR_KIND_LEN];
    unsigned long count[MAX_ERROR_KINDS];
    unsigned kinds;
    char last[ERROR_TEXT_LEN];
    int64_t gone_since_ns; /* first of an unbroken run of receives failing with a "gone" errno; -1: none */
} bus_errors_t;

/* what the summary reports of a run: its cycles' start lateness and execution times (ns, one
   per activation; sorted in place by report_summary) and the cycles that overran */
typedef struct {
    const char *channel;
    const char *scheduling; /* "SCHED_FIFO 10", or what the loop got instead */
    int64_t *lateness_ns;
    int64_t *execution_ns;
    uint32_t activations;
    uint32_t overruns;
} run_record_t;

/* the symbolic name of errno `number` (ENOBUFS, ...) */
const char *errno_name(int number);
/* one error of `kind` (e.g. "send OSError ENOBUFS"), `text` the last error's */
void bus_errors_count(bus_errors_t *errors, const char *kind, const char *text);
/* a failed `action` ("receive", "send") with errno `number` */
void bus_errors_count_os(bus_errors_t *errors, const char *action, int number);
/* an error frame of SocketCAN error class `error_class` (its can_id without the flag) and
   controller status `controller` (data byte 1) */
void bus_errors_count_error_frame(bus_errors_t *errors, uint32_t error_class, unsigned controller);
/* the bus errors' report line ("bus errors: none", or the counts by kind and the last error) */
void describe_errors(const bus_errors_t *errors, char *line, size_t size);
/* the ECU's lines of a summary (output.ecu_lines): its cycles and final state, its received
   frames by kind; stdout flushed */
void report_ecu(const ladder_ecu_t *ecu);
/* the summary on stdout: the run line, the jitter and bus error lines, the ECU's lines */
void report_summary(const run_record_t *run, const bus_errors_t *errors, const ladder_ecu_t *ecu);

#endif
