/*
 * ladder_harness.c - the test-vector harness around the C twin of the fixed-point
 * controller cycle (ladder_cycle.c): speaks the line protocol of docs/vectors.md, so
 *
 *     ladder vectors verify DIR --implementation c
 *
 * builds this file and checks the C cycle against the controller's vectors. Built from
 * tools/vectors/harness_example.c: the column tables (one X-macro list per table, in
 * manifest order), cycle_reset and cycle_step; the protocol is vectors_harness.h.
 *
 * For your own firmware build: keep this file, compile it with -DLADDER_HARNESS_LINKED
 * and link your build of the cycle's sources (CYCLE_SOURCES in the Makefile: ladder_cycle.c
 * and ladder_state_machine.c; the default includes them, so that one gcc call on this
 * file builds the whole harness), then run
 * `ladder vectors verify DIR --implementation ./ladder_harness`.
 *
 * Benchmark mode: `ladder_harness --bench REPEATS LAW OBSERVER < inputs.hex` reads a
 * recorded input stream (rows of an inputs.hex, '#' lines skipped), replays it REPEATS
 * times from a fresh state, and prints one line `cycles_per_second <r1> <r2> ...`
 * (clock_gettime, CLOCK_MONOTONIC) and `checksum <sum of the valve words>`.
 *
 * Build: gcc -std=c99 -O2 -Ifirmware_ref/c firmware_ref/c/ladder_harness.c -o ladder_harness
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */

#include <time.h>

#include "fxp_ops.h"
#include "ladder_cycle.h"
#include "vectors_harness.h"
#ifndef LADDER_HARNESS_LINKED
#include "ladder_cycle.c"
#include "ladder_state_machine.c"
#endif


/* ---- cycle under test: the controller (tools/vectors/controller.py) -------------- */

/* X(name, word length, signed, value): o is the cycle's outputs, s its state after the cycle */
#define PARAM_COLUMNS(X) \
    X(law, 2, 0, _) \
    X(observer, 1, 0, _)

/* inputs: X(name, word length, signed, its C type in ladder_inputs_t) */
#define INPUT_COLUMNS(X) \
    X(lever, 16, 1, int16_t) X(deadman, 1, 0, uint8_t) X(angle, 20, 1, int32_t) X(strain, 24, 1, int32_t) \
    X(gyro, 16, 1, int16_t) X(length, 16, 0, uint16_t) X(load, 16, 0, uint16_t) X(lever_fresh, 1, 0, uint8_t) \
    X(angle_fresh, 1, 0, uint8_t) X(strain_fresh, 1, 0, uint8_t) X(gyro_fresh, 1, 0, uint8_t) \
    X(length_load_fresh, 1, 0, uint8_t)

/* the scheduled coefficients in LADDER_COEF_ order (qformats.COEFFICIENTS): C(X, name, NAME) */
#define COEFFICIENTS(C, X) \
    C(X, inv_w0_sq, INV_W0_SQ) C(X, kappa0, KAPPA0) C(X, inv_l_eff, INV_L_EFF) C(X, k3, K3) \
    C(X, strain_to_deflection, STRAIN_TO_DEFLECTION) C(X, gyro_to_rate, GYRO_TO_RATE) C(X, ff_damping, FF_DAMPING) \
    C(X, ad00, AD00) C(X, ad01, AD01) C(X, ad10, AD10) C(X, ad11, AD11) C(X, ad22, AD22) C(X, ad23, AD23) \
    C(X, ad32, AD32) C(X, ad33, AD33) C(X, bd0, BD0) C(X, bd1, BD1) C(X, bd2, BD2) C(X, bd3, BD3) \
    C(X, band_notch_b0, BAND_NOTCH_B0) C(X, band_notch_b1, BAND_NOTCH_B1) C(X, band_notch_p1, BAND_NOTCH_P1) \
    C(X, band_notch_p2, BAND_NOTCH_P2) C(X, band_high_b0, BAND_HIGH_B0) C(X, band_high_b1, BAND_HIGH_B1) \
    C(X, band_high_p1, BAND_HIGH_P1) C(X, band_high_p2, BAND_HIGH_P2) C(X, band_low_b0, BAND_LOW_B0) \
    C(X, band_low_b1, BAND_LOW_B1) C(X, band_low_p1, BAND_LOW_P1) C(X, band_low_p2, BAND_LOW_P2) \
    C(X, c_sigma, C_SIGMA) C(X, c_psi, C_PSI) \
    C(X, m00, M00) C(X, m01, M01) C(X, m10, M10) C(X, m11, M11) C(X, m20, M20) C(X, m21, M21) C(X, m30, M30) \
    C(X, m31, M31) C(X, m40, M40) C(X, m41, M41) C(X, fb_gain, FB_GAIN)

/* a scheduled coefficient's column: state word sched_<name>, the cycle's coef entry */
#define SCHED_COLUMN(X, name, NAME) X(sched_##name, 32, 1, s->coef[LADDER_COEF_##NAME])

/* a band filter chain's LADDER_BAND_STATES state words: columns <name>_0 .. <name>_7 */
#define BAND_STATE_COLUMNS(X, name) \
    X(name##_0, 32, 1, s->name[0]) X(name##_1, 32, 1, s->name[1]) X(name##_2, 32, 1, s->name[2]) \
    X(name##_3, 32, 1, s->name[3]) X(name##_4, 32, 1, s->name[4]) X(name##_5, 32, 1, s->name[5]) \
    X(name##_6, 32, 1, s->name[6]) X(name##_7, 32, 1, s->name[7])

#define OUTPUT_COLUMNS(X) \
    X(valve, 16, 1, o->valve) X(mode, 2, 0, o->mode) X(fault_code, 16, 0, o->fault_code) \
    X(causes, 16, 0, o->causes) X(schedule_clamped, 1, 0, o->schedule_clamped) \
    X(saturated, 1, 0, o->saturated) X(saturations, 32, 0, o->saturations) \
    X(div_by_zero, 32, 0, o->div_by_zero) X(u_ff, 32, 1, o->u_ff) X(u_fb, 32, 1, o->u_fb) \
    X(z1_ref, 32, 1, o->z1_ref) X(z2_ref, 32, 1, o->z2_ref) X(z3_ref, 32, 1, o->z3_ref) \
    X(z4_ref, 32, 1, o->z4_ref) X(nu_ref, 32, 1, o->nu_ref) \
    X(reference_at_rest, 1, 0, o->reference_at_rest) X(v0_hat, 32, 1, o->v0_hat) \
    X(v1_hat, 32, 1, o->v1_hat) X(offset_hat, 32, 1, o->offset_hat) \
    X(strain_deflection, 32, 1, o->strain_deflection) \
    X(valid_cycles, 8, 0, s->valid_cycles) X(pending, 2, 0, s->pending) X(lever, 16, 1, s->lever) \
    X(deadman, 1, 0, s->deadman) X(angle, 20, 1, s->angle) X(strain, 24, 1, s->strain) \
    X(gyro, 16, 1, s->gyro) X(length, 16, 0, s->length) X(load, 16, 0, s->load) \
    X(lever_stale, 8, 0, s->lever_stale) X(angle_stale, 8, 0, s->angle_stale) \
    X(strain_stale, 8, 0, s->strain_stale) X(gyro_stale, 8, 0, s->gyro_stale) \
    X(length_load_stale, 8, 0, s->length_load_stale) X(prev_angle, 20, 1, s->prev_angle) \
    X(prev_length, 16, 0, s->prev_length) X(prev_load, 16, 0, s->prev_load) \
    X(sched_length, 32, 1, s->sched_length) X(sched_load, 32, 1, s->sched_load) \
    COEFFICIENTS(SCHED_COLUMN, X) \
    X(phi_m, 32, 1, s->phi_m) X(dphi_m, 32, 1, s->dphi_m) X(v0, 32, 1, s->v0) X(dv0, 32, 1, s->dv0) \
    X(v1, 32, 1, s->v1) X(dv1, 32, 1, s->dv1) X(offset, 32, 1, s->offset) \
    X(history_newest, 16, 1, s->history[s->head]) X(head, 16, 0, s->head) \
    X(idle_cycles, 16, 0, s->idle_cycles) X(jerk, 32, 1, s->jerk) X(accel, 32, 1, s->accel) \
    X(vel, 32, 1, s->vel) X(pos, 64, 1, s->pos) X(committed, 32, 1, s->committed) \
    X(committed_lo, 32, 1, s->committed_lo) X(committed_hi, 32, 1, s->committed_hi) \
    X(anchor, 32, 1, s->anchor) X(ref_angle, 32, 1, s->ref_angle) X(u_off, 32, 1, s->u_off) \
    X(overtone_v1, 32, 1, s->overtone_v1) X(overtone_dv1, 32, 1, s->overtone_dv1) \
    X(adapt_phase, 2, 0, s->adapt_phase) X(adapt_strain, 32, 1, s->adapt_strain) \
    X(adapt_gyro, 32, 1, s->adapt_gyro) X(adapt_gyro_first, 32, 1, s->adapt_gyro_first) \
    X(adapt_angle, 20, 1, s->adapt_angle) BAND_STATE_COLUMNS(X, band_a_states) \
    BAND_STATE_COLUMNS(X, band_b_states) X(sum_ab, 32, 1, s->sum_ab) X(sum_bb, 32, 1, s->sum_bb) \
    X(strain_gain, 32, 1, s->strain_gain) X(inv_strain_gain, 32, 1, s->inv_strain_gain) \
    X(reset_inv_w0_sq, 32, 1, s->reset_inv_w0_sq)

#define COLUMN_ENTRY(name, bits, is_signed, value) {#name, bits, is_signed},
#define COUNT_ENTRY(name, bits, is_signed, value) +1
#define N_PARAMS (0 PARAM_COLUMNS(COUNT_ENTRY))
#define N_INPUTS (0 INPUT_COLUMNS(COUNT_ENTRY))
#define N_OUTPUTS (0 OUTPUT_COLUMNS(COUNT_ENTRY))

static const column_t param_columns[N_PARAMS] = {PARAM_COLUMNS(COLUMN_ENTRY)};
static const column_t input_columns[N_INPUTS] = {INPUT_COLUMNS(COLUMN_ENTRY)};
static const column_t output_columns[N_OUTPUTS] = {OUTPUT_COLUMNS(COLUMN_ENTRY)};

typedef struct {
    ladder_state_t state;
    ladder_outputs_t outputs;
} cycle_t;

/* law and observer: 0 on success, -1 (problem set) when either is unknown. */
static int cycle_reset(void *state, const int64_t *param)
{
    cycle_t *cycle = state;
    if (ladder_initial_state(&cycle->state, (int)param[0], (int)param[1]) != 0) {
        snprintf(problem, sizeof problem, "law %" PRId64 " or observer %" PRId64 " is unknown (law 0..2, "
                 "observer 0..1)", param[0], param[1]);
        return -1;
    }
    return 0;
}

/* The raw input fields (each already checked against its word) as the cycle's inputs. */
static ladder_inputs_t cycle_inputs(const int64_t *in)
{
    ladder_inputs_t inputs;
    int i = 0;
#define INPUT_FIELD(name, bits, is_signed, type) inputs.name = (type)in[i++];
    INPUT_COLUMNS(INPUT_FIELD)
#undef INPUT_FIELD
    return inputs;
}

/* One cycle: 0, or -1 (problem set) on an int64 accumulator overflow, where the Python
 * reference raises OverflowError instead of giving outputs. */
static int cycle_step(void *state, const int64_t *in, int64_t *out)
{
    cycle_t *cycle = state;
    const ladder_inputs_t inputs = cycle_inputs(in);
    const ladder_state_t *s = &cycle->state;
    const ladder_outputs_t *o = &cycle->outputs;
    int i = 0;
    ladder_step(&cycle->state, &inputs, &cycle->outputs);
    if (s->counter.acc_overflow != 0u) {
        snprintf(problem, sizeof problem, "int64 accumulator overflow in the cycle (the Python reference "
                 "raises OverflowError here)");
        return -1;
    }
#define OUTPUT_VALUE(name, bits, is_signed, value) out[i++] = (int64_t)(value);
    OUTPUT_COLUMNS(OUTPUT_VALUE)
#undef OUTPUT_VALUE
    return 0;
}

/* ---- benchmark mode ---------------------------------------------------------------- */

#define MAX_BENCH_CYCLES 65536
#define MAX_BENCH_REPEATS 64

static ladder_inputs_t bench_inputs[MAX_BENCH_CYCLES];

static double seconds_now(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

/* --bench REPEATS LAW OBSERVER: replays the input rows on stdin; exit status 0, or 2
 * with a message on stderr. */
static int bench(int argc, char **argv)
{
    static char line[MAX_LINE];
    int64_t in[N_INPUTS];
    long repeats, law, observer, cycles = 0, line_no = 0, repeat, k;
    int64_t checksum = 0;
    cycle_t cycle;
    char *end;
    if (argc != 5) {
        fprintf(stderr, "usage: %s --bench REPEATS LAW OBSERVER < inputs.hex\n", argv[0]);
        return 2;
    }
    repeats = strtol(argv[2], &end, 10);
    law = strtol(argv[3], NULL, 10);
    observer = strtol(argv[4], NULL, 10);
    if (*end != '\0' || repeats < 1 || repeats > MAX_BENCH_REPEATS) {
        fprintf(stderr, "--bench: REPEATS '%s' is not 1..%d\n", argv[2], MAX_BENCH_REPEATS);
        return 2;
    }
    while (fgets(line, sizeof line, stdin) != NULL) {
        ++line_no;
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '#' || line[0] == '\0') {
            continue;
        }
        if (cycles == MAX_BENCH_CYCLES) {
            fprintf(stderr, "--bench: more than %d input rows\n", MAX_BENCH_CYCLES);
            return 2;
        }
        if (parse_row(line, input_columns, N_INPUTS, in) != 0) {
            fprintf(stderr, "--bench: line %ld: %s\n", line_no, problem);
            return 2;
        }
        bench_inputs[cycles++] = cycle_inputs(in);
    }
    printf("cycles_per_second");
    for (repeat = 0; repeat < repeats; ++repeat) {
        double start;
        if (ladder_initial_state(&cycle.state, (int)law, (int)observer) != 0) {
            fprintf(stderr, "--bench: law %ld or observer %ld is unknown\n", law, observer);
            return 2;
        }
        start = seconds_now();
        for (k = 0; k < cycles; ++k) {
            ladder_step(&cycle.state, &bench_inputs[k], &cycle.outputs);
            checksum += cycle.outputs.valve;
        }
        printf(" %.6g", (double)cycles / (seconds_now() - start));
    }
    printf("\nchecksum %" PRId64 "\n", checksum);
    return 0;
}

int main(int argc, char **argv)
{
    static const harness_t harness = {param_columns, N_PARAMS, input_columns, N_INPUTS,
                                      output_columns, N_OUTPUTS, cycle_reset, cycle_step};
    static cycle_t cycle;
    if (argc > 1 && strcmp(argv[1], "--bench") == 0) {
        return bench(argc, argv);
    }
    return harness_run(&harness, &cycle);
}
