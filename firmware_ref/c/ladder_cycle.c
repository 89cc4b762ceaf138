/*
 * ladder_cycle.c - the fixed-point controller cycle, a line-by-line transcription of
 * firmware_ref/fixed/cycle.py (and of state_machine.py, its step 8).
 *
 * Read the two side by side: same names, same order of operations, same state
 * layout, only the operators of fxp_ops.h, the tables of ladder_tables.h. Where
 * Python passes the int64 result of a mac into an int32 operand, C casts it; each
 * such place is bounded by construction (comment).
 *
 * Order of one cycle: 1. latch inputs; 2. schedule (bilinear, skipped when length and
 * load are unchanged) and the pending restarts; 4a. actuator model corrected by the
 * encoder; 3. trajectory generator; 4b. observer correction; 5. feedforward;
 * 6. feedback; 7. output limits, rate limit, time update; 8. state machine.
 */
#include "ladder_cycle.h"

/* --- constants: generated coefficients, and shift counts from the Q-format table --- */
#define LENGTH_ORIGIN LADDER_LENGTH_AXIS_ORIGIN
#define LENGTH_SHIFT LADDER_LENGTH_AXIS_SHIFT
#define LENGTH_POINTS LADDER_LENGTH_AXIS_POINTS
#define LOAD_ORIGIN LADDER_LOAD_AXIS_ORIGIN
#define LOAD_SHIFT LADDER_LOAD_AXIS_SHIFT
#define LOAD_POINTS LADDER_LOAD_AXIS_POINTS
#define ANGLE_ORIGIN LADDER_ANGLE_AXIS_ORIGIN
#define ANGLE_SHIFT LADDER_ANGLE_AXIS_SHIFT
#define ANGLE_POINTS LADDER_ANGLE_AXIS_POINTS
#define LENGTH_LAST (LENGTH_ORIGIN + ((LENGTH_POINTS - 1) << LENGTH_SHIFT))
#define LOAD_LAST (LOAD_ORIGIN + ((LOAD_POINTS - 1) << LOAD_SHIFT))
#define ANGLE_ORIGIN_Q8 (ANGLE_ORIGIN * (INT32_C(1) << LADDER_ANGLE_Q)) /* no left shift of a negative */
#define ANGLE_SHIFT_Q8 (ANGLE_SHIFT + LADDER_ANGLE_Q)
#define NODES LADDER_NODES
#define KA LADDER_KA
#define CRUISE LADDER_CRUISE
#define N_NODE LADDER_N_NODE
#define N_COEF LADDER_N_COEF
#define I_K3 LADDER_COEF_K3
#define I_INV_L_EFF LADDER_COEF_INV_L_EFF
#define I_FB_GAIN N_NODE

#define ANGLE_ONE (INT32_C(1) << LADDER_ANGLE_Q) /* raw mdeg -> Q8 */
#define GYRO_ONE (INT32_C(1) << LADDER_RATE_Q)  /* raw mdeg/s -> Q15 */
#define GAIN_PHI LADDER_GAIN_PHI
#define GAIN_DPHI LADDER_GAIN_DPHI
#define GAIN_Q LADDER_Q_GAIN_PHI
#define GAIN_ONE (INT32_C(1) << GAIN_Q)
#define DPHI_SHIFT (LADDER_Q_GAIN_DPHI + LADDER_ANGLE_Q - LADDER_RATE_Q) /* gain x angle error -> rate */
#define DPHI_ONE (INT32_C(1) << DPHI_SHIFT)
#define CRUISE_SHIFT LADDER_Q_CRUISE

/* trajectory generator: windows N1, N2, N3 cycles */
#define N1 LADDER_WINDOWS_N1
#define N2 LADDER_WINDOWS_N2
#define N3 LADDER_WINDOWS_N3
#define AT_REST_CYCLES (N1 + N2 + N3 + 1) /* idle commands until the reference is exactly at rest */
#define RING_SIZE LADDER_RING_SIZE
#define RING_MASK (RING_SIZE - 1u)
#define LEVER_FULL LADDER_LEVER_FULL
#define LEVER_FULL_NEG (-LADDER_LEVER_FULL)
#define VEL_SCALE LADDER_VEL_SCALE
#define ACC_SCALE LADDER_ACC_SCALE
#define JERK_SCALE LADDER_JERK_SCALE
#define SNAP_SCALE LADDER_SNAP_SCALE
#define Z2_SHIFT (LADDER_Q_VEL_SCALE - LADDER_RATE_Q)
#define Z3_SHIFT (LADDER_Q_ACC_SCALE - LADDER_ACCEL_Q)
#define Z3_MID_SHIFT (Z3_SHIFT + 2) /* (4 A + 4 J + D) / 4 */
#define Z4_SHIFT (LADDER_Q_JERK_SCALE - LADDER_ACCEL_Q)
#define NU_SHIFT (LADDER_Q_SNAP_SCALE - LADDER_ACCEL_Q)
#define POS_DIVISOR LADDER_POS_DIVISOR
#define STEPS_PER_ANGLE LADDER_STEPS_PER_ANGLE
#define STEPS_SHIFT LADDER_Q_STEPS_PER_ANGLE
#define WINDOW_LO (LADDER_ANGLE_WINDOW[0])
#define WINDOW_HI (LADDER_ANGLE_WINDOW[1])

/* feedforward (one MAC chain over the reference counts) and the k_A lookup angle */
#define FF_VEL LADDER_FF_VEL
#define FF_ACC LADDER_FF_ACC
#define FF_JERK LADDER_FF_JERK
#define FF_SNAP LADDER_FF_SNAP
#define FF_JERK_SNAP LADDER_FF_JERK_SNAP
#define FF_MID_JERK_SHIFT (LADDER_Q_FF_JERK_SNAP - LADDER_ACCEL_Q)
#define FF_SHIFT (LADDER_Q_FF_VEL - LADDER_RATE_Q)
#define HALF_TS LADDER_HALF_TS
#define PHI_REF_SHIFT (LADDER_Q_INV_W0_SQ + LADDER_ACCEL_Q - LADDER_ANGLE_Q)
#define KA_Q LADDER_Q_KA
#define RATE_TO_COMMAND (INT32_C(1) << (LADDER_COMMAND_Q + KA_Q - LADDER_RATE_Q)) /* rate / k_A -> Q28 */
#define RATE_TO_VALVE (INT32_C(1) << (LADDER_VALVE_Q + KA_Q - LADDER_RATE_Q))     /* rate / k_A -> Q15 */
#define COMMAND_TO_VALVE (LADDER_COMMAND_Q - LADDER_VALVE_Q)

/* feedback */
#define V0_REF_SHIFT (LADDER_Q_KAPPA0 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q)
#define FB_SHIFT (LADDER_Q_FB_GAIN + LADDER_DEFLECTION_Q - LADDER_RATE_Q)
#define TAU_MDEG LADDER_TAU_MDEG
#define K3_L_SHIFT (LADDER_Q_K3 + LADDER_Q_INV_L_EFF - LADDER_Q_K3_INV_L_EFF)
#define FB_GAIN_SHIFT (LADDER_Q_K3_INV_L_EFF + LADDER_Q_TAU_MDEG - LADDER_Q_FB_GAIN)

/* output stage */
#define MAX_RATE LADDER_MAX_RATE
#define MAX_RATE_NEG (-LADDER_MAX_RATE)
#define LIMIT_NUMERATOR LADDER_LIMIT_NUMERATOR
#define VALVE_MAX ((INT32_C(1) << LADDER_VALVE_Q) - 1) /* |u| <= 1 - 2^-15 */
#define VALVE_MIN (1 - (INT32_C(1) << LADDER_VALVE_Q))
#define OFF_RATE_PER_STEP LADDER_OFF_RATE_PER_STEP
#define OFF_RAMP LADDER_OFF_RAMP
#define OFF_RAMP_NEG (-LADDER_OFF_RAMP)
#define SLEW_ACTIVE_NEG (-LADDER_SM_SLEW_ACTIVE)
#define STOP_RAMP_NEG (-LADDER_SM_STOP_RAMP)

/* estimators' time update */
#define RATE_COMMAND_SHIFT (KA_Q + LADDER_VALVE_Q - LADDER_RATE_Q)
#define ACCEL_PER_RATE LADDER_ACCEL_PER_RATE
#define ACCEL_SHIFT (LADDER_Q_ACCEL_PER_RATE + LADDER_RATE_Q - LADDER_ACCEL_Q)
#define ONE_MINUS_DECAY LADDER_ONE_MINUS_DECAY
#define DECAY_Q LADDER_Q_ONE_MINUS_DECAY
#define DECAY_ONE (INT32_C(1) << DECAY_Q)
#define COUPLING LADDER_COUPLING
#define TS_MINUS_COUPLING LADDER_TS_MINUS_COUPLING
#define PHI_STEP_SHIFT (LADDER_Q_COUPLING + LADDER_RATE_Q - LADDER_ANGLE_Q)

/* observer: residual chains and correction rows (x * 2^q + m0 r1 + m1 r2), prediction rows */
#define SD_SHIFT (LADDER_Q_STRAIN_TO_DEFLECTION - LADDER_DEFLECTION_Q)
#define C_SIGMA_Q LADDER_Q_C_SIGMA
#define C_PSI_Q LADDER_Q_C_PSI
#define C_SIGMA_ONE (INT32_C(1) << C_SIGMA_Q)
#define C_PSI_ONE (INT32_C(1) << C_PSI_Q)
#define GYRO_RATE_SHIFT (LADDER_Q_GYRO_TO_RATE + LADDER_RATE_Q - LADDER_DEFLECTION_Q)
#define M0_Q LADDER_Q_M00
#define M1_Q LADDER_Q_M10
#define M2_Q LADDER_Q_M20
#define M3_Q LADDER_Q_M30
#define M4_Q LADDER_Q_M40
#define M0_ONE (INT32_C(1) << M0_Q)
#define M1_ONE (INT32_C(1) << M1_Q)
#define M2_ONE (INT32_C(1) << M2_Q)
#define M3_ONE (INT32_C(1) << M3_Q)
#define M4_ONE (INT32_C(1) << M4_Q)
#define AD0_Q LADDER_Q_AD00
#define AD1_Q LADDER_Q_AD10
#define AD2_Q LADDER_Q_AD22
#define AD3_Q LADDER_Q_AD32

#if LADDER_Q_M00 != LADDER_Q_M01 || LADDER_Q_M10 != LADDER_Q_M11 || LADDER_Q_M20 != LADDER_Q_M21 \
    || LADDER_Q_M30 != LADDER_Q_M31 || LADDER_Q_M40 != LADDER_Q_M41 \
    || LADDER_Q_AD00 != LADDER_Q_AD01 || LADDER_Q_AD00 != LADDER_Q_BD0 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_AD10 != LADDER_Q_AD11 || LADDER_Q_AD10 != LADDER_Q_BD1 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_AD22 != LADDER_Q_AD23 || LADDER_Q_AD22 != LADDER_Q_BD2 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_AD32 != LADDER_Q_AD33 || LADDER_Q_AD32 != LADDER_Q_BD3 + LADDER_ACCEL_Q - LADDER_DEFLECTION_Q \
    || LADDER_Q_FF_ACC != LADDER_Q_FF_VEL || LADDER_Q_FF_JERK != LADDER_Q_FF_VEL \
    || LADDER_Q_FF_SNAP != LADDER_Q_FF_VEL || LADDER_Q_INV_W0_SQ + LADDER_ACCEL_Q != LADDER_Q_FF_VEL \
    || LADDER_Q_JERK_SCALE != LADDER_Q_FF_JERK_SNAP \
    || LADDER_Q_HALF_TS + LADDER_RATE_Q != LADDER_Q_INV_W0_SQ + LADDER_ACCEL_Q \
    || LADDER_Q_TS_MINUS_COUPLING != LADDER_Q_COUPLING \
    || LADDER_Q_LIMIT_NUMERATOR - KA_Q != LADDER_VALVE_Q || LADDER_Q_MAX_RATE != LADDER_RATE_Q \
    || LADDER_Q_CRUISE != LADDER_Q_CRUISE_FRACTION \
    || AT_REST_CYCLES > RING_SIZE || (RING_SIZE & (RING_SIZE - 1)) != 0 || RING_SIZE > 256 \
    || LADDER_LEVER_FULL * LADDER_OFF_RATE_PER_STEP > INT32_MAX
#error "the Q formats and constants of ladder_tables.h do not fit the cycle's MAC chains (conditions above)"
#endif

/* --- state machine (state_machine.py) ---------------------------------------------- */
#define INIT LADDER_SM_INIT
#define STANDBY LADDER_SM_STANDBY
#define ACTIVE LADDER_SM_ACTIVE
#define FAULT LADDER_SM_FAULT
#define STALE_LIMIT_CYCLES LADDER_SM_STALE_LIMIT_CYCLES
#define STALE_CAP LADDER_SM_STALE_CAP
#define INIT_CYCLES LADDER_SM_INIT_CYCLES
#define RECOVERY_CYCLES LADDER_SM_RECOVERY_CYCLES
#define RESTART_ESTIMATORS LADDER_SM_RESTART_ESTIMATORS
#define RESET_REFERENCE LADDER_SM_RESET_REFERENCE
#define VALID_CAP (RECOVERY_CYCLES > INIT_CYCLES ? RECOVERY_CYCLES : INIT_CYCLES)
#define ANGLE_JUMP_MIN (-LADDER_SM_ANGLE_JUMP_MDEG)
#define LENGTH_JUMP_MIN (-LADDER_SM_LENGTH_JUMP_MM)
#define LOAD_JUMP_MIN (-LADDER_SM_LOAD_JUMP_RAW)

/* low <= value <= high (Python's chained comparison) */
static int in_range(int32_t value, int32_t low, int32_t high)
{
    return low <= value && value <= high;
}

/* Fault bits of this cycle's latched inputs (stale, out of range, jumping). */
static uint16_t fault_causes(fxp_counter_t *st, const ladder_state_t *s)
{
    unsigned causes = 0u;
    int32_t change;
    if (s->lever_stale > STALE_LIMIT_CYCLES) {
        causes |= LADDER_SM_LEVER_STALE;
    }
    if (s->angle_stale > STALE_LIMIT_CYCLES) {
        causes |= LADDER_SM_ANGLE_STALE;
    }
    if (s->strain_stale > STALE_LIMIT_CYCLES) {
        causes |= LADDER_SM_STRAIN_STALE;
    }
    if (s->gyro_stale > STALE_LIMIT_CYCLES) {
        causes |= LADDER_SM_GYRO_STALE;
    }
    if (s->length_load_stale > STALE_LIMIT_CYCLES) {
        causes |= LADDER_SM_LENGTH_LOAD_STALE;
    }
    if (!in_range(s->lever, LADDER_MIN_LEVER, LADDER_MAX_LEVER)) {
        causes |= LADDER_SM_LEVER_RANGE;
    }
    if (!in_range(s->angle, LADDER_MIN_ANGLE, LADDER_MAX_ANGLE)) {
        causes |= LADDER_SM_ANGLE_RANGE;
    }
    if (!in_range(s->strain, LADDER_MIN_STRAIN, LADDER_MAX_STRAIN)) {
        causes |= LADDER_SM_STRAIN_RANGE;
    }
    if (!in_range(s->gyro, LADDER_MIN_GYRO, LADDER_MAX_GYRO)) {
        causes |= LADDER_SM_GYRO_RANGE;
    }
    if (!in_range(s->length, LADDER_MIN_LENGTH, LADDER_MAX_LENGTH)) {
        causes |= LADDER_SM_LENGTH_RANGE;
    }
    if (!in_range(s->load, LADDER_MIN_LOAD, LADDER_MAX_LOAD)) {
        causes |= LADDER_SM_LOAD_RANGE;
    }
    change = fxp_sub_sat(st, s->angle, s->prev_angle, 32);
    if (!in_range(change, ANGLE_JUMP_MIN, LADDER_SM_ANGLE_JUMP_MDEG)) {
        causes |= LADDER_SM_ANGLE_JUMP;
    }
    change = fxp_sub_sat(st, s->length, s->prev_length, 32);
    if (!in_range(change, LENGTH_JUMP_MIN, LADDER_SM_LENGTH_JUMP_MM)) {
        causes |= LADDER_SM_LENGTH_JUMP;
    }
    change = fxp_sub_sat(st, s->load, s->prev_load, 32);
    if (!in_range(change, LOAD_JUMP_MIN, LADDER_SM_LOAD_JUMP_RAW)) {
        causes |= LADDER_SM_LOAD_JUMP;
    }
    return (uint16_t)causes;
}

/* Transition of s->mode at the end of a cycle; sets fault_code, valid_cycles and the
 * pending restarts of the next cycle. */
static void advance(ladder_state_t *s, uint16_t causes)
{
    if (causes) {
        s->valid_cycles = 0;
    } else if (s->valid_cycles < VALID_CAP) {
        ++s->valid_cycles;
    }
    if (s->mode == INIT) {
        if (causes) {
            s->pending = RESTART_ESTIMATORS;
        } else if (s->valid_cycles >= INIT_CYCLES) {
            s->mode = STANDBY;
        }
    } else if (s->mode == FAULT) {
        s->fault_code = (uint16_t)(s->fault_code | causes);
        if (causes) {
            s->pending = RESTART_ESTIMATORS;
        } else if (s->valid_cycles >= RECOVERY_CYCLES && !s->deadman && s->valve == 0) {
            s->mode = STANDBY;
            s->fault_code = 0;
        }
    } else if (causes) {
        s->mode = FAULT;
        s->fault_code = causes;
        s->pending = RESTART_ESTIMATORS;
    } else if (s->mode == STANDBY) {
        if (s->deadman) {
            s->mode = ACTIVE;
            s->pending = RESET_REFERENCE;
        }
    } else if (!s->deadman) {
        s->mode = STANDBY;
    }
}

/* --- the cycle ----------------------------------------------------------------------- */

static void restart_estimators(ladder_state_t *s, int32_t angle_q8);
static void reset_reference(ladder_state_t *s, int32_t angle_q8);
static void anchor(ladder_state_t *s, fxp_counter_t *st, int32_t angle_q8);

int ladder_initial_state(ladder_state_t *s, int law, int observer)
{
    static const ladder_state_t power_up; /* all zero */
    if (law != LADDER_LAW_OFF && law != LADDER_LAW_FEEDFORWARD && law != LADDER_LAW_FULL) {
        return -1;
    }
    if (observer != LADDER_OBSERVER_MIMO && observer != LADDER_OBSERVER_PAPER) {
        return -1;
    }
    *s = power_up;
    s->law = (uint8_t)law;
    s->observer = (uint8_t)observer;
    s->mode = INIT;
    s->pending = RESTART_ESTIMATORS;
    s->lever_stale = STALE_CAP;
    s->angle_stale = STALE_CAP;
    s->strain_stale = STALE_CAP;
    s->gyro_stale = STALE_CAP;
    s->length_load_stale = STALE_CAP;
    s->sched_length = -1;
    s->sched_load = -1;
    s->idle_cycles = AT_REST_CYCLES;
    return 0;
}

void ladder_schedule_coefficients(fxp_counter_t *st, int32_t length, int32_t load, int observer,
                                  int32_t coef[LADDER_N_COEF])
{
    const fxp_breakpoint_t bi = fxp_locate_breakpoint(fxp_sub_sat(st, length, LENGTH_ORIGIN, 32),
                                                      LENGTH_SHIFT, LENGTH_POINTS);
    const fxp_breakpoint_t bj = fxp_locate_breakpoint(fxp_sub_sat(st, load, LOAD_ORIGIN, 32),
                                                      LOAD_SHIFT, LOAD_POINTS);
    const int32_t i = bi.index, fi = bi.frac, j = bj.index, fj = bj.frac;
    const int32_t (*nodes)[LOAD_POINTS][N_NODE] = NODES[observer];
    const int32_t *n00 = nodes[i][j], *n01 = nodes[i][j + 1], *n10 = nodes[i + 1][j],
                  *n11 = nodes[i + 1][j + 1];
    int32_t k3_inv_l_eff;
    int k;
    for (k = 0; k < N_NODE; ++k) {
        coef[k] = fxp_interp2(n00[k], n01[k], n10[k], n11[k], fi, LENGTH_SHIFT, fj, LOAD_SHIFT);
    }
    k3_inv_l_eff = fxp_mul_requant(st, coef[I_K3], coef[I_INV_L_EFF], K3_L_SHIFT, 32);
    coef[I_FB_GAIN] = fxp_mul_requant(st, k3_inv_l_eff, TAU_MDEG, FB_GAIN_SHIFT, 32);
}

void ladder_step(ladder_state_t *s, const ladder_inputs_t *inputs, ladder_outputs_t *out)
{
    fxp_counter_t *st = &s->counter;
    const uint32_t saturations_before = st->saturations;
    int32_t angle, angle_q8, phi_m, dphi_m, angle_error, cruise_fraction, command, command_clipped, window_ago;
    uint16_t length, load;
    int32_t w, change, committed_next, snap_count, jerk, accel, vel, z1_ref, z2_ref, z3_ref, z4_ref, nu_ref;
    int32_t v0, dv0, v1, dv1, offset, strain_deflection, strain_prediction, strain_residual;
    int32_t gyro_rate, gyro_prediction, gyro_residual, ka_measured, u_ff, u_fb, valve_target;
    int32_t rate_target, slew_neg, slew, valve, rate_command, rate_error, accel_input;
    int64_t pos;
    int16_t *history;
    unsigned head;
    int32_t committed;
    int at_rest, mode, law;
    uint16_t causes;
    int32_t strain_to_deflection, gyro_to_rate, c_sigma, c_psi, m00, m01, m10, m11, m20, m21, m30, m31, m40, m41;
    int32_t ad00, ad01, ad10, ad11, ad22, ad23, ad32, ad33, bd0, bd1, bd2, bd3;

    /* 1. latch inputs */
    if (inputs->lever_fresh) {
        s->lever = inputs->lever;
        s->deadman = inputs->deadman;
        s->lever_stale = 0;
    } else if (s->lever_stale < STALE_CAP) {
        ++s->lever_stale;
    }
    if (inputs->angle_fresh) {
        angle = inputs->angle;
        s->angle = angle;
        s->angle_stale = 0;
    } else {
        angle = s->angle;
        if (s->angle_stale < STALE_CAP) {
            ++s->angle_stale;
        }
    }
    if (inputs->strain_fresh) {
        s->strain = inputs->strain;
        s->strain_stale = 0;
    } else if (s->strain_stale < STALE_CAP) {
        ++s->strain_stale;
    }
    if (inputs->gyro_fresh) {
        s->gyro = inputs->gyro;
        s->gyro_stale = 0;
    } else if (s->gyro_stale < STALE_CAP) {
        ++s->gyro_stale;
    }
    if (inputs->length_load_fresh) {
        length = inputs->length;
        load = inputs->load;
        s->length = length;
        s->load = load;
        s->length_load_stale = 0;
    } else {
        length = s->length;
        load = s->load;
        if (s->length_load_stale < STALE_CAP) {
            ++s->length_load_stale;
        }
    }

    /* 2. schedule, and the restarts the state machine asked for */
    if (length != s->sched_length || load != s->sched_load) {
        ladder_schedule_coefficients(st, length, load, s->observer, s->coef);
        s->schedule_clamped = (length < LENGTH_ORIGIN || length > LENGTH_LAST || load > LOAD_LAST) ? 1 : 0;
        s->sched_length = length;
        s->sched_load = load;
    }
    /* cycle.py unpacks s.coef here; C reads each coefficient in the step that uses it (4b, 5, 6,
     * 7b): the same values (s->coef is not written after this point), fewer registers spilled */
    angle_q8 = (int32_t)fxp_mac(st, 0, angle, ANGLE_ONE); /* |angle| < 2^19: fits int32 */
    if (s->pending) {
        if (s->pending & RESTART_ESTIMATORS) {
            restart_estimators(s, angle_q8);
        }
        reset_reference(s, angle_q8);
        s->pending = 0;
    }
    mode = s->mode;
    law = s->law;

    /* 4a. actuator model corrected by the encoder (the design does this first) */
    phi_m = s->phi_m;
    dphi_m = s->dphi_m;
    angle_error = fxp_sub_sat(st, angle_q8, phi_m, 32);
    phi_m = fxp_dot2_requant(st, phi_m, GAIN_ONE, GAIN_PHI, angle_error, GAIN_Q, 32);
    dphi_m = fxp_dot2_requant(st, dphi_m, DPHI_ONE, GAIN_DPHI, angle_error, DPHI_SHIFT, 32);

    /* 3. trajectory generator: command -> limits -> history -> exact integer reference */
    cruise_fraction = fxp_interp_table(st, CRUISE, ANGLE_POINTS, s->ref_angle, ANGLE_ORIGIN_Q8, ANGLE_SHIFT_Q8);
    command = fxp_mul_requant(st, mode == ACTIVE && s->deadman ? s->lever : 0, cruise_fraction, CRUISE_SHIFT, 32);
    if (s->idle_cycles >= AT_REST_CYCLES) {
        anchor(s, st, angle_q8);
    }
    history = s->history;
    head = s->head;
    committed = s->committed;
    head += 1u;
    head &= RING_MASK;
    window_ago = history[(head - N1) & RING_MASK];
    command_clipped = (int32_t)fxp_clamp(command, LEVER_FULL_NEG, LEVER_FULL); /* full scale */
    w = command_clipped;
    change = fxp_sub_sat(st, w, window_ago, 32); /* acceleration limit: one full lever per N1 cycles */
    if (change > LEVER_FULL) {
        w = fxp_add_sat(st, window_ago, LEVER_FULL, 32);
    } else if (change < LEVER_FULL_NEG) {
        w = fxp_add_sat(st, window_ago, LEVER_FULL_NEG, 32);
    }
    committed_next = fxp_add_sat(st, committed, w, 32); /* the rest position stays in the window */
    if (w > 0 && committed_next > s->committed_hi) {
        w = (int32_t)fxp_clamp(fxp_sub_sat(st, s->committed_hi, committed, 32), 0, INT32_MAX);
        committed_next = fxp_add_sat(st, committed, w, 32);
    } else if (w < 0 && committed_next < s->committed_lo) {
        w = (int32_t)fxp_clamp(fxp_sub_sat(st, s->committed_lo, committed, 32), INT32_MIN, 0);
        committed_next = fxp_add_sat(st, committed, w, 32);
    }
    s->committed = committed_next;
    if (w != 0) {
        s->idle_cycles = 0;
    } else if (s->idle_cycles < AT_REST_CYCLES) {
        ++s->idle_cycles;
    }
    history[head] = (int16_t)w; /* |w| <= LEVER_FULL */
    s->head = (uint8_t)head;
    /* the three box derivatives, D = w - w[N3] - w[N2] + w[N2+N3] - w[N1] + w[N1+N3] + w[N1+N2]
     * - w[N1+N2+N3] (w[n]: n cycles ago); |D| <= 8 full levers, exact */
    snap_count = (int32_t)fxp_mac(st, fxp_mac3(st, fxp_mac3(st, w, history[(head - N3) & RING_MASK], -1,
                                                            history[(head - N2) & RING_MASK], -1,
                                                            history[(head - N2 - N3) & RING_MASK], 1),
                                               window_ago, -1, history[(head - N1 - N3) & RING_MASK], 1,
                                               history[(head - N1 - N2) & RING_MASK], 1),
                                  history[(head - N1 - N2 - N3) & RING_MASK], -1);
    jerk = s->jerk;
    accel = s->accel;
    vel = s->vel;
    pos = s->pos;
    at_rest = snap_count == 0 && vel == 0 && accel == 0 && jerk == 0;
    z1_ref = fxp_add_sat(st, s->anchor, fxp_div_trunc(st, pos, POS_DIVISOR, 32), 32);
    z2_ref = fxp_mul_requant(st, vel, VEL_SCALE, Z2_SHIFT, 32);
    z3_ref = fxp_mul_requant(st, accel, ACC_SCALE, Z3_SHIFT, 32);
    z4_ref = fxp_mul_requant(st, jerk, JERK_SCALE, Z4_SHIFT, 32);
    nu_ref = fxp_mul_requant(st, snap_count, SNAP_SCALE, NU_SHIFT, 32);
    s->pos = fxp_mac(st, fxp_mac3(st, pos, 4, vel, 6, accel, 4, jerk), 1, snap_count); /* int64, exact */
    s->vel = fxp_sat(st, fxp_mac3(st, vel, 3, accel, 3, jerk, 1, snap_count), 32);
    s->accel = fxp_sat(st, fxp_mac2(st, accel, 2, jerk, 1, snap_count), 32);
    s->jerk = fxp_add_sat(st, jerk, snap_count, 32);
    s->ref_angle = z1_ref;

    /* 4b. observer correction (current estimator): residuals of both sensors, x += M r */
    strain_to_deflection = s->coef[LADDER_COEF_STRAIN_TO_DEFLECTION];
    c_sigma = s->coef[LADDER_COEF_C_SIGMA];
    gyro_to_rate = s->coef[LADDER_COEF_GYRO_TO_RATE];
    c_psi = s->coef[LADDER_COEF_C_PSI];
    m00 = s->coef[LADDER_COEF_M00];
    m01 = s->coef[LADDER_COEF_M01];
    m10 = s->coef[LADDER_COEF_M10];
    m11 = s->coef[LADDER_COEF_M11];
    m20 = s->coef[LADDER_COEF_M20];
    m21 = s->coef[LADDER_COEF_M21];
    m30 = s->coef[LADDER_COEF_M30];
    m31 = s->coef[LADDER_COEF_M31];
    m40 = s->coef[LADDER_COEF_M40];
    m41 = s->coef[LADDER_COEF_M41];
    v0 = s->v0;
    dv0 = s->dv0;
    v1 = s->v1;
    dv1 = s->dv1;
    offset = s->offset;
    strain_deflection = fxp_mul_requant(st, s->strain, strain_to_deflection, SD_SHIFT, 32);
    strain_prediction = fxp_dot2_requant(st, v0, C_SIGMA_ONE, c_sigma, v1, C_SIGMA_Q, 32);
    strain_residual = fxp_sub_sat(st, strain_deflection, strain_prediction, 32);
    gyro_rate = fxp_mul_requant(st, fxp_sub_sat(st, (int32_t)fxp_mac(st, 0, s->gyro, GYRO_ONE), /* int16 x 2^15 */
                                                dphi_m, 32), gyro_to_rate, GYRO_RATE_SHIFT, 32);
    gyro_prediction = fxp_dot3_requant(st, dv0, C_PSI_ONE, c_psi, dv1, offset, C_PSI_ONE, C_PSI_Q, 32);
    gyro_residual = fxp_sub_sat(st, gyro_rate, gyro_prediction, 32);
    v0 = fxp_dot3_requant(st, v0, M0_ONE, m00, strain_residual, m01, gyro_residual, M0_Q, 32);
    dv0 = fxp_dot3_requant(st, dv0, M1_ONE, m10, strain_residual, m11, gyro_residual, M1_Q, 32);
    v1 = fxp_dot3_requant(st, v1, M2_ONE, m20, strain_residual, m21, gyro_residual, M2_Q, 32);
    dv1 = fxp_dot3_requant(st, dv1, M3_ONE, m30, strain_residual, m31, gyro_residual, M3_Q, 32);
    offset = fxp_dot3_requant(st, offset, M4_ONE, m40, strain_residual, m41, gyro_residual, M4_Q, 32);

    /* 5. feedforward and 6. feedback: rates at mid-cycle / on the v0 error, divided by k_A */
    ka_measured = fxp_interp_table(st, KA, ANGLE_POINTS, angle, ANGLE_ORIGIN, ANGLE_SHIFT);
    u_ff = u_fb = 0;
    if (law == LADDER_LAW_OFF) { /* the lever's command (full scale), stopped at the window's edge */
        int32_t off_target, u_off;
        if ((command_clipped > 0 && angle_q8 >= WINDOW_HI) || (command_clipped < 0 && angle_q8 <= WINDOW_LO)) {
            command_clipped = 0;
        }
        /* |command_clipped| <= LEVER_FULL, so the inner mac's result is an int32 operand */
        off_target = fxp_div_trunc(st, fxp_mac(st, 0, (int32_t)fxp_mac(st, 0, command_clipped, OFF_RATE_PER_STEP),
                                               RATE_TO_VALVE), ka_measured, 32);
        u_off = fxp_add_sat(st, s->u_off, (int32_t)fxp_clamp(fxp_sub_sat(st, off_target, s->u_off, 32),
                                                             OFF_RAMP_NEG, OFF_RAMP), 32);
        s->u_off = u_off;
        valve_target = (int32_t)fxp_clamp(u_off, VALVE_MIN, VALVE_MAX);
    } else {
        const int32_t inv_w0_sq = s->coef[LADDER_COEF_INV_W0_SQ];
        int32_t ff_mid_jerk, ff_rate, z3_mid, phi_ref, ka_reference;
        ff_mid_jerk = fxp_dot2_requant(st, jerk, JERK_SCALE, snap_count, FF_JERK_SNAP, FF_MID_JERK_SHIFT, 32);
        ff_rate = fxp_requant(st, fxp_mac2(st, fxp_mac3(st, 0, vel, FF_VEL, accel, FF_ACC, jerk, FF_JERK),
                                           snap_count, FF_SNAP, inv_w0_sq, ff_mid_jerk), FF_SHIFT, 32);
        z3_mid = fxp_mul_requant(st, (int32_t)fxp_mac2(st, snap_count, 4, accel, 4, jerk), /* bounded */
                                 ACC_SCALE, Z3_MID_SHIFT, 32);
        phi_ref = fxp_add_sat(st, z1_ref, fxp_dot2_requant(st, inv_w0_sq, z3_mid, z2_ref, HALF_TS, PHI_REF_SHIFT, 32),
                              32);
        ka_reference = fxp_interp_table(st, KA, ANGLE_POINTS, phi_ref, ANGLE_ORIGIN_Q8, ANGLE_SHIFT_Q8);
        u_ff = fxp_div_trunc(st, fxp_mac(st, 0, ff_rate, RATE_TO_COMMAND), ka_reference, 32);
        if (law == LADDER_LAW_FULL) {
            const int32_t kappa0 = s->coef[LADDER_COEF_KAPPA0], fb_gain = s->coef[LADDER_COEF_FB_GAIN];
            const int32_t v0_ref = fxp_mul_requant(st, kappa0, z3_ref, V0_REF_SHIFT, 32);
            const int32_t fb_rate = fxp_mul_requant(st, fb_gain, fxp_sub_sat(st, v0, v0_ref, 32), FB_SHIFT, 32);
            u_fb = fxp_div_trunc(st, fxp_mac(st, 0, fb_rate, RATE_TO_COMMAND), ka_reference, 32);
        }
        valve_target = (int32_t)fxp_clamp(fxp_shr_round(fxp_add_sat(st, u_ff, u_fb, 32), COMMAND_TO_VALVE),
                                          VALVE_MIN, VALVE_MAX);
    }

    /* 7. output limits: |u| <= 1 (above) and |k_A u| <= max rate; rate limit: the law's
     * command in ACTIVE, a ramp to 0 otherwise */
    rate_target = fxp_mul_requant(st, ka_measured, valve_target, RATE_COMMAND_SHIFT, 32);
    if (rate_target > MAX_RATE || rate_target < MAX_RATE_NEG) {
        valve_target = fxp_div_trunc(st, LIMIT_NUMERATOR, ka_measured, 32);
        if (rate_target < 0) {
            valve_target = fxp_neg_sat(st, valve_target, 32);
        }
        rate_target = fxp_mul_requant(st, ka_measured, valve_target, RATE_COMMAND_SHIFT, 32);
    }
    if (mode == ACTIVE) {
        slew_neg = SLEW_ACTIVE_NEG;
        slew = LADDER_SM_SLEW_ACTIVE;
    } else {
        valve_target = 0;
        rate_target = 0;
        slew_neg = STOP_RAMP_NEG;
        slew = LADDER_SM_STOP_RAMP;
    }
    valve = fxp_add_sat(st, s->valve, (int32_t)fxp_clamp(fxp_sub_sat(st, valve_target, s->valve, 32), slew_neg,
                                                         slew), 16);
    s->valve = (int16_t)valve; /* a 16-bit word */

    /* 7b. time update with the applied command: actuator model, observer (mean ddphi_A) */
    rate_command = valve == valve_target ? rate_target
                                         : fxp_mul_requant(st, ka_measured, valve, RATE_COMMAND_SHIFT, 32);
    rate_error = fxp_sub_sat(st, rate_command, dphi_m, 32);
    accel_input = fxp_mul_requant(st, ACCEL_PER_RATE, rate_error, ACCEL_SHIFT, 32);
    s->dphi_m = fxp_dot2_requant(st, dphi_m, DECAY_ONE, ONE_MINUS_DECAY, rate_error, DECAY_Q, 32);
    s->phi_m = fxp_add_sat(st, phi_m, fxp_dot2_requant(st, COUPLING, dphi_m, TS_MINUS_COUPLING, rate_command,
                                                       PHI_STEP_SHIFT, 32), 32);
    ad00 = s->coef[LADDER_COEF_AD00];
    ad01 = s->coef[LADDER_COEF_AD01];
    ad10 = s->coef[LADDER_COEF_AD10];
    ad11 = s->coef[LADDER_COEF_AD11];
    ad22 = s->coef[LADDER_COEF_AD22];
    ad23 = s->coef[LADDER_COEF_AD23];
    ad32 = s->coef[LADDER_COEF_AD32];
    ad33 = s->coef[LADDER_COEF_AD33];
    bd0 = s->coef[LADDER_COEF_BD0];
    bd1 = s->coef[LADDER_COEF_BD1];
    bd2 = s->coef[LADDER_COEF_BD2];
    bd3 = s->coef[LADDER_COEF_BD3];
    s->v0 = fxp_dot3_requant(st, ad00, v0, ad01, dv0, bd0, accel_input, AD0_Q, 32);
    s->dv0 = fxp_dot3_requant(st, ad10, v0, ad11, dv0, bd1, accel_input, AD1_Q, 32);
    s->v1 = fxp_dot3_requant(st, ad22, v1, ad23, dv1, bd2, accel_input, AD2_Q, 32);
    s->dv1 = fxp_dot3_requant(st, ad32, v1, ad33, dv1, bd3, accel_input, AD3_Q, 32);
    s->offset = offset;

    /* 8. state machine */
    causes = fault_causes(st, s);
    advance(s, causes);
    s->prev_angle = angle;
    s->prev_length = length;
    s->prev_load = load;
    out->valve = (int16_t)valve;
    out->mode = s->mode;
    out->fault_code = s->fault_code;
    out->causes = causes;
    out->schedule_clamped = s->schedule_clamped;
    out->saturated = st->saturations != saturations_before ? 1 : 0;
    out->saturations = st->saturations;
    out->div_by_zero = st->div_by_zero;
    out->u_ff = u_ff;
    out->u_fb = u_fb;
    out->z1_ref = z1_ref;
    out->z2_ref = z2_ref;
    out->z3_ref = z3_ref;
    out->z4_ref = z4_ref;
    out->nu_ref = nu_ref;
    out->reference_at_rest = at_rest ? 1 : 0;
    out->v0_hat = v0;
    out->v1_hat = v1;
    out->offset_hat = offset;
    out->strain_deflection = strain_deflection;
}

/* Actuator model at the encoder angle and at rest, observer at zero, jump checks
 * against this cycle's values (power-up state). */
static void restart_estimators(ladder_state_t *s, int32_t angle_q8)
{
    s->phi_m = angle_q8;
    s->dphi_m = 0;
    s->v0 = s->dv0 = s->v1 = s->dv1 = s->offset = 0;
    s->u_off = 0;
    s->prev_angle = s->angle;
    s->prev_length = s->length;
    s->prev_load = s->load;
}

/* Reference at rest (it anchors at the encoder angle in this cycle's step 3). */
static void reset_reference(ladder_state_t *s, int32_t angle_q8)
{
    int16_t *history = s->history;
    int k;
    for (k = 0; k < RING_SIZE; ++k) {
        history[k] = 0;
    }
    s->head = 0;
    s->idle_cycles = AT_REST_CYCLES;
    s->jerk = s->accel = s->vel = 0;
    s->pos = 0;
    s->ref_angle = angle_q8;
}

/* Re-anchor the reference at rest to the encoder angle; committed window
 * ceil((lo - anchor) / step) .. floor((hi - anchor) / step). */
static void anchor(ladder_state_t *s, fxp_counter_t *st, int32_t angle_q8)
{
    int32_t below;
    s->anchor = angle_q8;
    s->pos = 0;
    s->committed = 0;
    below = fxp_sat(st, fxp_shr_floor(fxp_mac(st, 0, fxp_sub_sat(st, angle_q8, WINDOW_LO, 32), STEPS_PER_ANGLE),
                                      STEPS_SHIFT), 32);
    s->committed_lo = fxp_neg_sat(st, below, 32);
    s->committed_hi = fxp_sat(st, fxp_shr_floor(fxp_mac(st, 0, fxp_sub_sat(st, WINDOW_HI, angle_q8, 32),
                                                        STEPS_PER_ANGLE), STEPS_SHIFT), 32);
}
