/*
 * ladder_cycle.c - the fixed-point controller cycle, a line-by-line transcription of
 * firmware_ref/fixed/cycle.py (its step 8, state_machine.py, is ladder_state_machine.c;
 * the constants, cycle.py's and the calibration's, are ladder_cycle_private.h).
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
#include "ladder_cycle_private.h"

/* --- the cycle ----------------------------------------------------------------------- */

static uint8_t stale_cycles(uint8_t fresh, uint8_t stale);
static void estimate_strain_gain(ladder_state_t *s, fxp_counter_t *st, int32_t strain_deflection, int32_t c_sigma,
                                 int32_t c_psi, int32_t gyro_to_rate, int32_t inv_w0_sq);
static int32_t band_filtered(fxp_counter_t *st, int32_t states[BAND_STATES], const int32_t band[N_BAND], int32_t x);
static void restart_estimators(ladder_state_t *s, int32_t angle_q8);
static void reset_reference(ladder_state_t *s, int32_t angle_q8);
static void anchor(ladder_state_t *s, fxp_counter_t *st, int32_t angle_q8);

int ladder_initial_state(ladder_state_t *s, int law, int observer)
{
    /* cycle.State's defaults: the rest all zero */
    static const ladder_state_t power_up = {
        .mode = INIT, .pending = RESTART_ESTIMATORS, .lever_stale = STALE_CAP, .angle_stale = STALE_CAP,
        .strain_stale = STALE_CAP, .gyro_stale = STALE_CAP, .length_load_stale = STALE_CAP,
        .sched_length = -1, .sched_load = -1, .idle_cycles = AT_REST_CYCLES, .strain_gain = STRAIN_GAIN_ONE,
        .inv_strain_gain = STRAIN_GAIN_ONE};
    if (law != LADDER_LAW_OFF && law != LADDER_LAW_FEEDFORWARD && law != LADDER_LAW_FULL) {
        return -1;
    }
    if (observer != LADDER_OBSERVER_MIMO && observer != LADDER_OBSERVER_PAPER) {
        return -1;
    }
    *s = power_up;
    s->law = (uint8_t)law;
    s->observer = (uint8_t)observer;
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
    /* unrolled: no loop counter, table offsets as immediates (about 90 instructions fewer), and
     * gcc -O3 no longer vectorizes it into SSE2 emulations of the 64-bit products (1.7x the instructions) */
    LADDER_UNROLL(N_NODE)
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
    int32_t gain, inv_gain, inv_w0_sq, kappa0, overtone_v1, overtone_dv1;

    /* 1. latch inputs: a fresh frame's values are taken, a stale one's held */
    if (inputs->lever_fresh) {
        s->lever = inputs->lever;
        s->deadman = inputs->deadman;
    }
    if (inputs->angle_fresh) {
        angle = inputs->angle;
        s->angle = angle;
    } else {
        angle = s->angle;
    }
    if (inputs->strain_fresh) {
        s->strain = inputs->strain;
    }
    if (inputs->gyro_fresh) {
        s->gyro = inputs->gyro;
    }
    if (inputs->length_load_fresh) {
        length = inputs->length;
        load = inputs->load;
        s->length = length;
        s->load = load;
    } else {
        length = s->length;
        load = s->load;
    }
    s->lever_stale = stale_cycles(inputs->lever_fresh, s->lever_stale);
    s->angle_stale = stale_cycles(inputs->angle_fresh, s->angle_stale);
    s->strain_stale = stale_cycles(inputs->strain_fresh, s->strain_stale);
    s->gyro_stale = stale_cycles(inputs->gyro_fresh, s->gyro_stale);
    s->length_load_stale = stale_cycles(inputs->length_load_fresh, s->length_load_stale);

    /* 2. schedule, and the restarts the state machine asked for */
    if (length != s->sched_length || load != s->sched_load) {
        ladder_schedule_coefficients(st, length, load, s->observer, s->coef);
        s->schedule_clamped = (length < LENGTH_ORIGIN || length > LENGTH_LAST || load > LOAD_LAST) ? 1 : 0;
        s->sched_length = length;
        s->sched_load = load;
    }
    /* cycle.py unpacks s.coef here; C reads each coefficient in the step that uses it (4b, 4c, 6,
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
    s->head = (uint16_t)head;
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

    /* 4b. observer correction (current estimator): residuals of both sensors, x += M r; the strain
     * gauge divided by the strain-gain estimate g of the previous cycle */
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
    gain = s->strain_gain;
    inv_gain = s->inv_strain_gain;
    strain_deflection = fxp_mul_requant(st, s->strain, strain_to_deflection, SD_SHIFT, 32);
    strain_prediction = fxp_dot2_requant(st, v0, C_SIGMA_ONE, c_sigma, v1, C_SIGMA_Q, 32);
    strain_residual = fxp_sub_sat(st, fxp_mul_requant(st, strain_deflection, inv_gain, STRAIN_GAIN_Q, 32),
                                  strain_prediction, 32);
    gyro_rate = fxp_mul_requant(st, fxp_sub_sat(st, (int32_t)fxp_mac(st, 0, s->gyro, GYRO_ONE), /* int16 x 2^15 */
                                                dphi_m, 32), gyro_to_rate, GYRO_RATE_SHIFT, 32);
    gyro_prediction = fxp_dot3_requant(st, dv0, C_PSI_ONE, c_psi, dv1, offset, C_PSI_ONE, C_PSI_Q, 32);
    gyro_residual = fxp_sub_sat(st, gyro_rate, gyro_prediction, 32);
    v0 = fxp_dot3_requant(st, v0, M0_ONE, m00, strain_residual, m01, gyro_residual, M0_Q, 32);
    dv0 = fxp_dot3_requant(st, dv0, M1_ONE, m10, strain_residual, m11, gyro_residual, M1_Q, 32);
    v1 = fxp_dot3_requant(st, v1, M2_ONE, m20, strain_residual, m21, gyro_residual, M2_Q, 32);
    dv1 = fxp_dot3_requant(st, dv1, M3_ONE, m30, strain_residual, m31, gyro_residual, M3_Q, 32);
    offset = fxp_dot3_requant(st, offset, M4_ONE, m40, strain_residual, m41, gyro_residual, M4_Q, 32);

    /* 4c. strain-gain estimate on the raw sensors (held while one of them is stale or in FAULT), and
     * g taken for the stiffness factor: 1/w0^2 and kappa0 times 1/g, the observer's modes at w^2 g */
    inv_w0_sq = s->coef[LADDER_COEF_INV_W0_SQ];
    kappa0 = s->coef[LADDER_COEF_KAPPA0];
    ad00 = s->coef[LADDER_COEF_AD00];
    ad10 = s->coef[LADDER_COEF_AD10];
    ad22 = s->coef[LADDER_COEF_AD22];
    ad32 = s->coef[LADDER_COEF_AD32];
    if (s->strain_stale || s->gyro_stale || s->angle_stale || mode == FAULT) {
        if (s->adapt_phase == ADAPT_RUNNING) {
            s->adapt_phase = ADAPT_HOLDING;
        }
    } else {
        estimate_strain_gain(s, st, strain_deflection, c_sigma, c_psi, gyro_to_rate, inv_w0_sq);
    }
    inv_w0_sq = fxp_mul_requant(st, inv_w0_sq, inv_gain, STRAIN_GAIN_Q, 32);
    kappa0 = fxp_mul_requant(st, kappa0, inv_gain, STRAIN_GAIN_Q, 32);
    ad00 = fxp_sub_sat(st, AD0_ONE, fxp_mul_requant(st, gain, fxp_sub_sat(st, AD0_ONE, ad00, 32), STRAIN_GAIN_Q, 32),
                       32);
    ad10 = fxp_mul_requant(st, ad10, gain, STRAIN_GAIN_Q, 32);
    ad22 = fxp_sub_sat(st, AD2_ONE, fxp_mul_requant(st, gain, fxp_sub_sat(st, AD2_ONE, ad22, 32), STRAIN_GAIN_Q, 32),
                       32);
    ad32 = fxp_mul_requant(st, ad32, gain, STRAIN_GAIN_Q, 32);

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
        const int32_t ff_damping = s->coef[LADDER_COEF_FF_DAMPING];
        int32_t ff_mid_jerk, ff_damping_accel, ff_rate, z3_mid, phi_ref, ka_reference;
        ff_mid_jerk = fxp_dot2_requant(st, jerk, JERK_SCALE, snap_count, FF_JERK_SNAP, FF_MID_JERK_SHIFT, 32);
        ff_damping_accel = fxp_requant(st, fxp_mac3(st, 0, accel, FF_DAMPING_ACC, jerk, FF_DAMPING_JERK, snap_count,
                                                    FF_DAMPING_SNAP), FF_DAMPING_SHIFT, 32);
        ff_rate = fxp_requant(st, fxp_mac(st, fxp_mac2(st, fxp_mac3(st, 0, vel, FF_VEL, accel, FF_ACC, jerk, FF_JERK),
                                                       snap_count, FF_SNAP, inv_w0_sq, ff_mid_jerk),
                                          ff_damping, ff_damping_accel), FF_SHIFT, 32);
        z3_mid = fxp_mul_requant(st, (int32_t)fxp_mac2(st, snap_count, 4, accel, 4, jerk), /* bounded */
                                 ACC_SCALE, Z3_MID_SHIFT, 32);
        phi_ref = fxp_add_sat(st, z1_ref, fxp_dot2_requant(st, inv_w0_sq, z3_mid, z2_ref, HALF_TS, PHI_REF_SHIFT, 32),
                              32);
        ka_reference = fxp_interp_table(st, KA, ANGLE_POINTS, phi_ref, ANGLE_ORIGIN_Q8, ANGLE_SHIFT_Q8);
        u_ff = fxp_div_trunc(st, fxp_mac(st, 0, ff_rate, RATE_TO_COMMAND), ka_reference, 32);
        if (law == LADDER_LAW_FULL) {
            const int32_t fb_gain = s->coef[LADDER_COEF_FB_GAIN];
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
    ad01 = s->coef[LADDER_COEF_AD01];
    ad11 = s->coef[LADDER_COEF_AD11];
    ad23 = s->coef[LADDER_COEF_AD23];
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
    overtone_v1 = s->overtone_v1; /* the mode-1 model, without correction */
    overtone_dv1 = s->overtone_dv1;
    s->overtone_v1 = fxp_dot3_requant(st, ad22, overtone_v1, ad23, overtone_dv1, bd2, accel_input, AD2_Q, 32);
    s->overtone_dv1 = fxp_dot3_requant(st, ad32, overtone_v1, ad33, overtone_dv1, bd3, accel_input, AD3_Q, 32);

    /* 8. state machine */
    causes = ladder_fault_causes(st, s);
    ladder_advance(s, causes);
    s->prev_angle = angle;
    s->prev_length = length;
    s->prev_load = load;
    *out = (ladder_outputs_t){
        (int16_t)valve, s->mode, s->fault_code, causes, s->schedule_clamped,
        st->saturations != saturations_before ? 1 : 0, st->saturations, st->div_by_zero, u_ff, u_fb,
        z1_ref, z2_ref, z3_ref, z4_ref, nu_ref, at_rest ? 1 : 0, v0, v1, offset, strain_deflection};
}

/* Consecutive cycles without a fresh frame after this one (capped at STALE_CAP). */
static uint8_t stale_cycles(uint8_t fresh, uint8_t stale)
{
    if (fresh) {
        return 0;
    }
    if (stale < STALE_CAP) {
        ++stale;
    }
    return stale;
}

/* One update of the strain-gain estimate (adaptation.StrainGainEstimator.update): a reset on a
 * new 1/w0^2 (Q31 s^2), the samples taken at the first update after a restart or a hold, else a and
 * b (Q26 m/s) through the band filter, the sums (Q20 (m/s)^2) and g = (sum(a b) + w) / (sum(b b) + w)
 * (Q30), clipped, and 1/g (Q30). strain_deflection Q26 m; c_sigma, c_psi, gyro_to_rate: this cycle's
 * coefficients. */
static void estimate_strain_gain(ladder_state_t *s, fxp_counter_t *st, int32_t strain_deflection, int32_t c_sigma,
                                 int32_t c_psi, int32_t gyro_to_rate, int32_t inv_w0_sq)
{
    const int32_t reference = s->reset_inv_w0_sq;
    int32_t strain_input, gyro_input, angle, a_in, angle_rate, b_in, band_a, band_b, sum_bb;
    const int32_t *band;
    if (fxp_mac(st, 0, fxp_abs_sat(st, fxp_sub_sat(st, inv_w0_sq, reference, 32), 32), RESET_FRACTION) > reference) {
        s->reset_inv_w0_sq = inv_w0_sq;
        s->sum_ab = s->sum_bb = 0;
        s->strain_gain = s->inv_strain_gain = STRAIN_GAIN_ONE;
    }
    strain_input = fxp_sub_sat(st, strain_deflection, fxp_mul_requant(st, c_sigma, s->overtone_v1, C_SIGMA_Q, 32), 32);
    gyro_input = fxp_sub_sat(st, fxp_mul_requant(st, s->gyro, gyro_to_rate, GYRO_INPUT_SHIFT, 32),
                             fxp_mul_requant(st, c_psi, s->overtone_dv1, C_PSI_Q, 32), 32);
    angle = s->angle;
    if (s->adapt_phase != ADAPT_RUNNING) {
        if (s->adapt_phase == ADAPT_RESTARTED) {
            s->adapt_gyro_first = gyro_input;
        }
        s->adapt_strain = strain_input;
        s->adapt_gyro = gyro_input;
        s->adapt_angle = angle;
        s->adapt_phase = ADAPT_RUNNING;
        return;
    }
    a_in = fxp_sat(st, fxp_mac(st, 0, fxp_sub_sat(st, strain_input, s->adapt_strain, 32), CYCLES_PER_S), 32);
    angle_rate = fxp_mul_requant(st, fxp_sat(st, fxp_mac(st, 0, fxp_sub_sat(st, angle, s->adapt_angle, 32),
                                                         CYCLES_PER_S), 32), gyro_to_rate, GYRO_INPUT_SHIFT, 32);
    b_in = fxp_requant(st, fxp_mac2(st, fxp_mac(st, gyro_input, s->adapt_gyro, 1), angle_rate, -2,
                                    s->adapt_gyro_first, -2), 1, 32);
    s->adapt_strain = strain_input;
    s->adapt_gyro = gyro_input;
    s->adapt_angle = angle;
    band = &s->coef[I_BAND];
    band_a = band_filtered(st, s->band_a_states, band, a_in);
    band_b = band_filtered(st, s->band_b_states, band, b_in);
    s->sum_ab = fxp_add_sat(st, fxp_mul_requant(st, ADAPT_FORGETTING, s->sum_ab, FORGETTING_Q, 32),
                            fxp_mul_requant(st, band_a, band_b, PRODUCT_SHIFT, 32), 32);
    sum_bb = fxp_add_sat(st, fxp_mul_requant(st, ADAPT_FORGETTING, s->sum_bb, FORGETTING_Q, 32),
                         fxp_mul_requant(st, band_b, band_b, PRODUCT_SHIFT, 32), 32);
    s->sum_bb = sum_bb;
    if (sum_bb >= ADAPT_THRESHOLD) {
        const int32_t prior = ADAPT_PRIOR;
        const int32_t gain = (int32_t)fxp_clamp(fxp_div_trunc(st, fxp_mac(st, 0, fxp_add_sat(st, s->sum_ab, prior, 32),
                                                                          STRAIN_GAIN_ONE),
                                                              fxp_add_sat(st, sum_bb, prior, 32), 32),
                                                STRAIN_GAIN_MIN, STRAIN_GAIN_MAX);
        s->strain_gain = gain;
        s->inv_strain_gain = fxp_div_trunc(st, STRAIN_GAIN_SQ, gain, 32);
    }
}

/* x (Q26 m/s) through the band filter's chain, its section states in states (Q26, two a
 * section, direct form II transposed: y = b0 x + s1, s1 = b1 x + p1 y + s2, s2 = b0 x + p2 y);
 * band: the 12 coefficients (Q29), b0 b1 p1 p2 of the notch, the high-pass, the low-pass. */
static int32_t band_filtered(fxp_counter_t *st, int32_t states[BAND_STATES], const int32_t band[N_BAND], int32_t x)
{
    /* adaptation.CHAIN: the notch, the high-pass, the low-pass twice */
    static const int BAND_CHAIN[BAND_CHAIN_LENGTH] = {0, 1, 2, 2};
    int index;
    for (index = 0; index < BAND_CHAIN_LENGTH; ++index) {
        const int first = 4 * BAND_CHAIN[index];
        const int32_t b0 = band[first], b1 = band[first + 1], p1 = band[first + 2], p2 = band[first + 3];
        const int32_t y = fxp_dot2_requant(st, b0, x, states[2 * index], BAND_ONE, BAND_Q, 32);
        states[2 * index] = fxp_dot3_requant(st, b1, x, p1, y, states[2 * index + 1], BAND_ONE, BAND_Q, 32);
        states[2 * index + 1] = fxp_dot2_requant(st, b0, x, p2, y, BAND_Q, 32);
        x = y;
    }
    return x;
}

/* Actuator model at the encoder angle and at rest, observer and the strain-gain estimate at
 * zero (g = 1), jump checks against this cycle's values (power-up state). */
static void restart_estimators(ladder_state_t *s, int32_t angle_q8)
{
    int k;
    s->phi_m = angle_q8;
    s->dphi_m = 0;
    s->v0 = s->dv0 = s->v1 = s->dv1 = s->offset = 0;
    s->overtone_v1 = s->overtone_dv1 = 0;
    s->adapt_phase = ADAPT_RESTARTED;
    s->adapt_strain = s->adapt_gyro = s->adapt_gyro_first = s->adapt_angle = 0;
    for (k = 0; k < BAND_STATES; ++k) {
        s->band_a_states[k] = s->band_b_states[k] = 0;
    }
    s->sum_ab = s->sum_bb = s->reset_inv_w0_sq = 0;
    s->strain_gain = s->inv_strain_gain = STRAIN_GAIN_ONE;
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
