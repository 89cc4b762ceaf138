"""The fixed-point controller cycle: the design controller in integers, one call per 10 ms.

A C-like reference: plain ints, a flat state record, every operation on a signal is
an operator of ``ops.py`` (no float, no other arithmetic; indices and cycle counters
excepted). Q formats and shift counts come from ``qformats.py``; coefficients, tables and
the constants generated from the plant come from the state's calibration
(``calibration.py``: the committed ``firmware_ref/generated/fixed_schedule.py`` unless
another is given to ``initial_state``). The state record, inputs and outputs are
``state.py``. Internal units: angles in mdeg, rates in mdeg/s, deflections in m
(qformats module doc).

Order of one cycle (mirrors firmware_ref/design/controller.py; docs/fixed_point.md):

1. latch inputs: a fresh frame's raw values are taken, a stale one's are held;
2. schedule: every coefficient interpolated bilinearly at the latched (length, load);
   the interpolation is skipped when both raw values equal the last ones (same result);
   pending restarts of the previous cycle's state machine are applied here;
3. trajectory generator: lever (ACTIVE with the deadman pressed, else 0) times the
   cruise fraction -> exact integer reference chain -> z_ref, nu;
4. observer correction: actuator model by the encoder, modal observer by strain and gyro;
5. feedforward on the reference at mid-cycle; 6. feedback on the v0 error;
7. output limits (|u| <= min(1, max rate / k_A), Q15 valve word) and rate limit (slew
   per cycle, ramp to 0 outside ACTIVE), then the estimators' time update with the
   applied command;
8. state machine (``state_machine.py``): its transition acts from the next cycle.

``step`` updates the state in place (C: a pointer) and returns it with the outputs.
"""
from __future__ import annotations

from typing import Final

from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.calibration import Calibration
from firmware_ref.fixed.ops import (INT32_MAX, INT32_MIN, SatCounter, abs_sat, add_sat, clamp, div_trunc, dot2_requant,
                                    dot3_requant, interp2, interp_table, locate_breakpoint, mac, mac2, mac3,
                                    mul_requant, neg_sat, requant, sat, shr_floor, shr_round, sub_sat)
from firmware_ref.fixed.qformats import (ACCEL_Q, ANGLE_Q, BAND_Q, COEFFICIENTS, COMMAND_Q, DEFLECTION_Q, INPUTS,
                                         NODE_COEFFICIENTS, OUTPUTS, RATE_Q, RING_SIZE, STRAIN_GAIN_Q, SUM_Q, VALVE_Q,
                                         fraction)
from firmware_ref.fixed.state import (BAND_STATES, LAW_FEEDFORWARD, LAW_FULL, LAW_OFF, OBSERVER_MIMO, OBSERVER_PAPER,
                                      STRAIN_GAIN_ONE, Inputs, Outputs, State, initial_state, make_inputs,
                                      state_values)

__all__ = ["LAW_OFF", "LAW_FEEDFORWARD", "LAW_FULL", "OBSERVER_MIMO", "OBSERVER_PAPER", "State", "Inputs",
           "Outputs", "initial_state", "make_inputs", "step", "state_values", "schedule_coefficients"]


def _require(condition: bool, problem: str) -> None:
    if not condition:
        raise RuntimeError(f"fixed-point cycle: {problem}")


# --- shift counts from the Q-format table (the table values: the state's calibration) -------
# (module constants: read faster per cycle than the attributes of the modules they come from)
ACTIVE: Final = sm.ACTIVE
FAULT: Final = sm.FAULT
RESTART_ESTIMATORS: Final = sm.RESTART_ESTIMATORS
STALE_CAP: Final = sm.STALE_CAP
N_NODE: Final = len(NODE_COEFFICIENTS)
N_COEF: Final = len(COEFFICIENTS)
I_K3: Final = NODE_COEFFICIENTS.index("k3")
I_INV_L_EFF: Final = NODE_COEFFICIENTS.index("inv_l_eff")
I_FB_GAIN: Final = N_NODE

ANGLE_ONE: Final = 1 << ANGLE_Q
GYRO_ONE: Final = 1 << RATE_Q  # raw mdeg -> Q8, raw mdeg/s -> Q15
GAIN_Q: Final = fraction("gain_phi")
GAIN_ONE: Final = 1 << GAIN_Q
DPHI_SHIFT: Final = fraction("gain_dphi") + ANGLE_Q - RATE_Q  # gain x angle error -> rate
DPHI_ONE: Final = 1 << DPHI_SHIFT
CRUISE_SHIFT: Final = fraction("cruise")

# trajectory generator (firmware_ref/design/trajectory.py): windows N1, N2, N3 cycles
RING_MASK: Final = RING_SIZE - 1
Z2_SHIFT: Final = fraction("vel_scale") - RATE_Q
Z3_SHIFT: Final = fraction("acc_scale") - ACCEL_Q
Z3_MID_SHIFT: Final = Z3_SHIFT + 2  # (4 A + 4 J + D) / 4
Z4_SHIFT: Final = fraction("jerk_scale") - ACCEL_Q
NU_SHIFT: Final = fraction("snap_scale") - ACCEL_Q
STEPS_SHIFT: Final = fraction("steps_per_angle")

# feedforward (one MAC chain over the reference counts) and the k_A lookup angle
FF_MID_JERK_SHIFT: Final = fraction("ff_jerk_snap") - ACCEL_Q
FF_SHIFT: Final = fraction("ff_vel") - RATE_Q
FF_DAMPING_SHIFT: Final = fraction("ff_damping_acc") - ACCEL_Q
PHI_REF_SHIFT: Final = fraction("inv_w0_sq") + ACCEL_Q - ANGLE_Q
KA_Q: Final = fraction("ka")
RATE_TO_COMMAND: Final = 1 << (COMMAND_Q + KA_Q - RATE_Q)  # rate / k_A -> Q28 command
RATE_TO_VALVE: Final = 1 << (VALVE_Q + KA_Q - RATE_Q)  # rate / k_A -> Q15 valve
COMMAND_TO_VALVE: Final = COMMAND_Q - VALVE_Q

# feedback
V0_REF_SHIFT: Final = fraction("kappa0") + ACCEL_Q - DEFLECTION_Q
FB_SHIFT: Final = fraction("fb_gain") + DEFLECTION_Q - RATE_Q
K3_L_SHIFT: Final = fraction("k3") + fraction("inv_l_eff") - fraction("k3_inv_l_eff")
FB_GAIN_SHIFT: Final = fraction("k3_inv_l_eff") + fraction("tau_mdeg") - fraction("fb_gain")

# output stage
VALVE_MAX: Final = (1 << VALVE_Q) - 1
VALVE_MIN: Final = 1 - (1 << VALVE_Q)  # |u| <= 1 - 2^-15
SLEW_ACTIVE: Final = sm.SLEW_ACTIVE
STOP_RAMP: Final = sm.STOP_RAMP
SLEW_ACTIVE_NEG: Final = -SLEW_ACTIVE
STOP_RAMP_NEG: Final = -STOP_RAMP

# estimators' time update
RATE_COMMAND_SHIFT: Final = KA_Q + VALVE_Q - RATE_Q
ACCEL_SHIFT: Final = fraction("accel_per_rate") + RATE_Q - ACCEL_Q
DECAY_Q: Final = fraction("one_minus_decay")
DECAY_ONE: Final = 1 << DECAY_Q
PHI_STEP_SHIFT: Final = fraction("coupling") + RATE_Q - ANGLE_Q

# observer: residual chains and correction rows (x * 2^q + m0 r1 + m1 r2), prediction rows
SD_SHIFT: Final = fraction("strain_to_deflection") - DEFLECTION_Q
C_SIGMA_Q: Final = fraction("c_sigma")
C_PSI_Q: Final = fraction("c_psi")
C_SIGMA_ONE: Final = 1 << C_SIGMA_Q
C_PSI_ONE: Final = 1 << C_PSI_Q
GYRO_RATE_SHIFT: Final = fraction("gyro_to_rate") + RATE_Q - DEFLECTION_Q
M0_Q: Final = fraction("m00")
M1_Q: Final = fraction("m10")
M2_Q: Final = fraction("m20")
M3_Q: Final = fraction("m30")
M4_Q: Final = fraction("m40")
M0_ONE: Final = 1 << M0_Q
M1_ONE: Final = 1 << M1_Q
M2_ONE: Final = 1 << M2_Q
M3_ONE: Final = 1 << M3_Q
M4_ONE: Final = 1 << M4_Q
AD0_Q: Final = fraction("ad00")
AD1_Q: Final = fraction("ad10")
AD2_Q: Final = fraction("ad22")
AD3_Q: Final = fraction("ad32")
AD0_ONE: Final = 1 << AD0_Q
AD2_ONE: Final = 1 << AD2_Q

# strain-gain estimate (firmware_ref/design/adaptation.py): phases, band filter, sums
ADAPT_RESTARTED: Final = 0
ADAPT_HOLDING: Final = 1
ADAPT_RUNNING: Final = 2
I_BAND: Final = NODE_COEFFICIENTS.index("band_notch_b0")
N_BAND: Final = sum(1 for name in NODE_COEFFICIENTS if name.startswith("band_"))
BAND_CHAIN: Final = (0, 1, 2, 2)  # adaptation.CHAIN: the notch, the high-pass, the low-pass twice
BAND_ONE: Final = 1 << BAND_Q
GYRO_INPUT_SHIFT: Final = fraction("gyro_to_rate") - DEFLECTION_Q  # raw mdeg/s -> Q26 m/s
PRODUCT_SHIFT: Final = 2 * DEFLECTION_Q - SUM_Q
FORGETTING_Q: Final = fraction("adapt_forgetting")
STRAIN_GAIN_SQ: Final = STRAIN_GAIN_ONE << STRAIN_GAIN_Q  # 1 in Q60: its quotient by g is 1/g in Q30

_require(all(fraction(f"m{row}0") == fraction(f"m{row}1") for row in range(5))
         and all(fraction(a) == fraction(b) == fraction(c) + ACCEL_Q - DEFLECTION_Q
                 for a, b, c in (("ad00", "ad01", "bd0"), ("ad10", "ad11", "bd1"),
                                 ("ad22", "ad23", "bd2"), ("ad32", "ad33", "bd3")))
         and all(fraction(name) == fraction("ff_vel") for name in ("ff_acc", "ff_jerk", "ff_snap"))
         and fraction("inv_w0_sq") + ACCEL_Q == fraction("ff_damping") + ACCEL_Q == fraction("ff_vel")
         and fraction("ff_damping_acc") == fraction("ff_damping_jerk") == fraction("ff_damping_snap")
         and fraction("jerk_scale") == fraction("ff_jerk_snap")
         and fraction("half_ts") + RATE_Q == fraction("inv_w0_sq") + ACCEL_Q
         and fraction("ts_minus_coupling") == fraction("coupling")
         and fraction("limit_numerator") - KA_Q == VALVE_Q and fraction("max_rate") == RATE_Q
         and fraction("cruise") == fraction("cruise_fraction")
         and all(fraction(name) == BAND_Q for name in NODE_COEFFICIENTS[I_BAND:I_BAND + N_BAND])
         and all(name.startswith("band_") for name in NODE_COEFFICIENTS[I_BAND:I_BAND + N_BAND])
         and len(BAND_CHAIN) * 2 == BAND_STATES
         and fraction("sum_ab") == fraction("sum_bb") == fraction("adapt_prior") == fraction("adapt_threshold")
         and fraction("strain_gain") == fraction("strain_gain_range") == STRAIN_GAIN_Q
         and RING_SIZE & RING_MASK == 0,
         "the Q formats of qformats.py do not line up for the cycle's MAC chains")
_require(Inputs._fields == tuple(entry.name for entry in INPUTS)
         and Outputs._fields == tuple(entry.name for entry in OUTPUTS),
         "Inputs/Outputs fields differ from qformats.INPUTS/OUTPUTS")


def schedule_coefficients(st: SatCounter, length: int, load: int, observer: int,
                          calibration: Calibration) -> list[int]:
    """The scheduled coefficients (qformats.COEFFICIENTS order) at raw ``length`` (mm)
    and ``load`` (0.1 kg): bilinear ``interp2`` on the calibration's nodes, clamped at
    the grid's edges, then the products computed from them."""
    length_shift, load_shift = calibration.length_shift, calibration.load_shift
    i, fi = locate_breakpoint(sub_sat(st, length, calibration.length_origin, 32), length_shift,
                              calibration.length_points)
    j, fj = locate_breakpoint(sub_sat(st, load, calibration.load_origin, 32), load_shift, calibration.load_points)
    nodes = calibration.nodes[observer]
    n00, n01, n10, n11 = nodes[i][j], nodes[i][j + 1], nodes[i + 1][j], nodes[i + 1][j + 1]
    coef = [0] * N_COEF
    for k in range(N_NODE):
        coef[k] = interp2(n00[k], n01[k], n10[k], n11[k], fi, length_shift, fj, load_shift)
    k3_inv_l_eff = mul_requant(st, coef[I_K3], coef[I_INV_L_EFF], K3_L_SHIFT, 32)
    coef[I_FB_GAIN] = mul_requant(st, k3_inv_l_eff, calibration.tau_mdeg, FB_GAIN_SHIFT, 32)
    return coef


def step(s: State, inputs: Inputs) -> tuple[State, Outputs]:
    """One control cycle (see the module doc for the order)."""
    st, c = s.counter, s.calibration
    saturations_before = st.saturations
    (lever, deadman, angle, strain, gyro, length, load,
     lever_fresh, angle_fresh, strain_fresh, gyro_fresh, length_load_fresh) = inputs

    # 1. latch inputs: a fresh frame's values are taken, a stale one's held
    if lever_fresh:
        s.lever, s.deadman = lever, deadman
    if angle_fresh:
        s.angle = angle
    else:
        angle = s.angle
    if strain_fresh:
        s.strain = strain
    if gyro_fresh:
        s.gyro = gyro
    if length_load_fresh:
        s.length, s.load = length, load
    else:
        length, load = s.length, s.load
    s.lever_stale = _stale_cycles(lever_fresh, s.lever_stale)
    s.angle_stale = _stale_cycles(angle_fresh, s.angle_stale)
    s.strain_stale = _stale_cycles(strain_fresh, s.strain_stale)
    s.gyro_stale = _stale_cycles(gyro_fresh, s.gyro_stale)
    s.length_load_stale = _stale_cycles(length_load_fresh, s.length_load_stale)

    # 2. schedule, and the restarts the state machine asked for
    if length != s.sched_length or load != s.sched_load:
        s.coef = schedule_coefficients(st, length, load, s.observer, c)
        s.schedule_clamped = 1 if length < c.length_origin or length > c.length_last or load > c.load_last else 0
        s.sched_length, s.sched_load = length, load
    coef = s.coef
    (inv_w0_sq, kappa0, _inv_l_eff, _k3, strain_to_deflection, gyro_to_rate, ff_damping,
     ad00, ad01, ad10, ad11, ad22, ad23, ad32, ad33, bd0, bd1, bd2, bd3) = coef[:I_BAND]
    (c_sigma, c_psi, m00, m01, m10, m11, m20, m21, m30, m31, m40, m41, fb_gain) = coef[I_BAND + N_BAND:]
    angle_q8 = mac(0, angle, ANGLE_ONE)  # |angle| < 2^19: fits int32
    if s.pending:
        if s.pending & RESTART_ESTIMATORS:
            _restart_estimators(s, angle_q8)
        _reset_reference(s, angle_q8)
        s.pending = 0
    mode, law = s.mode, s.law

    # 4a. actuator model corrected by the encoder (the design does this first)
    phi_m, dphi_m = s.phi_m, s.dphi_m
    angle_error = sub_sat(st, angle_q8, phi_m, 32)
    phi_m = dot2_requant(st, phi_m, GAIN_ONE, c.gain_phi, angle_error, GAIN_Q, 32)
    dphi_m = dot2_requant(st, dphi_m, DPHI_ONE, c.gain_dphi, angle_error, DPHI_SHIFT, 32)

    # 3. trajectory generator: command -> limits -> history -> exact integer reference
    cruise_fraction = interp_table(st, c.cruise, s.ref_angle, c.angle_origin_q8, c.angle_shift_q8)
    command = mul_requant(st, s.lever if mode == ACTIVE and s.deadman else 0, cruise_fraction, CRUISE_SHIFT, 32)
    at_rest_cycles, lever_full, lever_full_neg, n1, n2, n3 = (c.at_rest_cycles, c.lever_full, c.lever_full_neg,
                                                              c.n1, c.n2, c.n3)
    if s.idle_cycles >= at_rest_cycles:
        _anchor(s, st, angle_q8)
    history, head, committed = s.history, s.head, s.committed
    head += 1
    head &= RING_MASK
    window_ago = history[(head - n1) & RING_MASK]
    command_clipped = clamp(command, lever_full_neg, lever_full)  # full scale
    w = command_clipped
    change = sub_sat(st, w, window_ago, 32)  # acceleration limit: one full lever per N1 cycles
    if change > lever_full:
        w = add_sat(st, window_ago, lever_full, 32)
    elif change < lever_full_neg:
        w = add_sat(st, window_ago, lever_full_neg, 32)
    committed_next = add_sat(st, committed, w, 32)  # the rest position stays in the window
    if w > 0 and committed_next > s.committed_hi:
        w = clamp(sub_sat(st, s.committed_hi, committed, 32), 0, INT32_MAX)
        committed_next = add_sat(st, committed, w, 32)
    elif w < 0 and committed_next < s.committed_lo:
        w = clamp(sub_sat(st, s.committed_lo, committed, 32), INT32_MIN, 0)
        committed_next = add_sat(st, committed, w, 32)
    s.committed = committed_next
    if w != 0:
        s.idle_cycles = 0
    elif s.idle_cycles < at_rest_cycles:
        s.idle_cycles += 1
    history[head] = w
    s.head = head
    # the three box derivatives, D = w - w[N3] - w[N2] + w[N2+N3] - w[N1] + w[N1+N3] + w[N1+N2]
    # - w[N1+N2+N3] (w[n]: n cycles ago); |D| <= 8 full levers, exact
    snap_count = mac(mac3(mac3(w, history[(head - n3) & RING_MASK], -1, history[(head - n2) & RING_MASK], -1,
                               history[(head - n2 - n3) & RING_MASK], 1),
                          window_ago, -1, history[(head - n1 - n3) & RING_MASK], 1,
                          history[(head - n1 - n2) & RING_MASK], 1),
                     history[(head - n1 - n2 - n3) & RING_MASK], -1)
    jerk, accel, vel, pos = s.jerk, s.accel, s.vel, s.pos
    at_rest = snap_count == 0 and vel == 0 and accel == 0 and jerk == 0
    z1_ref = add_sat(st, s.anchor, div_trunc(st, pos, c.pos_divisor, 32), 32)
    z2_ref = mul_requant(st, vel, c.vel_scale, Z2_SHIFT, 32)
    z3_ref = mul_requant(st, accel, c.acc_scale, Z3_SHIFT, 32)
    z4_ref = mul_requant(st, jerk, c.jerk_scale, Z4_SHIFT, 32)
    nu_ref = mul_requant(st, snap_count, c.snap_scale, NU_SHIFT, 32)
    s.pos = mac(mac3(pos, 4, vel, 6, accel, 4, jerk), 1, snap_count)  # int64, exact
    s.vel = sat(st, mac3(vel, 3, accel, 3, jerk, 1, snap_count), 32)
    s.accel = sat(st, mac2(accel, 2, jerk, 1, snap_count), 32)
    s.jerk = add_sat(st, jerk, snap_count, 32)
    s.ref_angle = z1_ref

    # 4b. observer correction (current estimator): residuals of both sensors, x += M r; the strain
    # gauge divided by the strain-gain estimate g of the previous cycle
    v0, dv0, v1, dv1, offset = s.v0, s.dv0, s.v1, s.dv1, s.offset
    gain, inv_gain = s.strain_gain, s.inv_strain_gain
    strain_deflection = mul_requant(st, s.strain, strain_to_deflection, SD_SHIFT, 32)
    strain_prediction = dot2_requant(st, v0, C_SIGMA_ONE, c_sigma, v1, C_SIGMA_Q, 32)
    strain_residual = sub_sat(st, mul_requant(st, strain_deflection, inv_gain, STRAIN_GAIN_Q, 32), strain_prediction,
                              32)
    gyro_rate = mul_requant(st, sub_sat(st, mac(0, s.gyro, GYRO_ONE), dphi_m, 32), gyro_to_rate,
                            GYRO_RATE_SHIFT, 32)
    gyro_prediction = dot3_requant(st, dv0, C_PSI_ONE, c_psi, dv1, offset, C_PSI_ONE, C_PSI_Q, 32)
    gyro_residual = sub_sat(st, gyro_rate, gyro_prediction, 32)
    v0 = dot3_requant(st, v0, M0_ONE, m00, strain_residual, m01, gyro_residual, M0_Q, 32)
    dv0 = dot3_requant(st, dv0, M1_ONE, m10, strain_residual, m11, gyro_residual, M1_Q, 32)
    v1 = dot3_requant(st, v1, M2_ONE, m20, strain_residual, m21, gyro_residual, M2_Q, 32)
    dv1 = dot3_requant(st, dv1, M3_ONE, m30, strain_residual, m31, gyro_residual, M3_Q, 32)
    offset = dot3_requant(st, offset, M4_ONE, m40, strain_residual, m41, gyro_residual, M4_Q, 32)

    # 4c. strain-gain estimate on the raw sensors (held while one of them is stale or in FAULT), and
    # g taken for the stiffness factor: 1/w0^2 and kappa0 times 1/g, the observer's modes at w^2 g
    if s.strain_stale or s.gyro_stale or s.angle_stale or mode == FAULT:
        if s.adapt_phase == ADAPT_RUNNING:
            s.adapt_phase = ADAPT_HOLDING
    else:
        _estimate_strain_gain(s, st, strain_deflection, c_sigma, c_psi, gyro_to_rate, inv_w0_sq)
    inv_w0_sq = mul_requant(st, inv_w0_sq, inv_gain, STRAIN_GAIN_Q, 32)
    kappa0 = mul_requant(st, kappa0, inv_gain, STRAIN_GAIN_Q, 32)
    ad00 = sub_sat(st, AD0_ONE, mul_requant(st, gain, sub_sat(st, AD0_ONE, ad00, 32), STRAIN_GAIN_Q, 32), 32)
    ad10 = mul_requant(st, ad10, gain, STRAIN_GAIN_Q, 32)
    ad22 = sub_sat(st, AD2_ONE, mul_requant(st, gain, sub_sat(st, AD2_ONE, ad22, 32), STRAIN_GAIN_Q, 32), 32)
    ad32 = mul_requant(st, ad32, gain, STRAIN_GAIN_Q, 32)

    # 5. feedforward and 6. feedback: rates at mid-cycle / on the v0 error, divided by k_A
    ka_measured = interp_table(st, c.ka, angle, c.angle_origin, c.angle_shift)
    u_ff = u_fb = 0
    if law == LAW_OFF:  # the lever's command (full scale), stopped at the window's edge
        if (command_clipped > 0 and angle_q8 >= c.window_hi) or (command_clipped < 0 and angle_q8 <= c.window_lo):
            command_clipped = 0
        # |command_clipped| <= lever_full, so the inner mac's result is an int32 operand
        off_target = div_trunc(st, mac(0, mac(0, command_clipped, c.off_rate_per_step), RATE_TO_VALVE), ka_measured,
                               32)
        u_off = add_sat(st, s.u_off, clamp(sub_sat(st, off_target, s.u_off, 32), c.off_ramp_neg, c.off_ramp), 32)
        s.u_off = u_off
        valve_target = clamp(u_off, VALVE_MIN, VALVE_MAX)
    else:
        ff_mid_jerk = dot2_requant(st, jerk, c.jerk_scale, snap_count, c.ff_jerk_snap, FF_MID_JERK_SHIFT, 32)
        ff_damping_accel = requant(st, mac3(0, accel, c.ff_damping_acc, jerk, c.ff_damping_jerk, snap_count,
                                            c.ff_damping_snap), FF_DAMPING_SHIFT, 32)
        ff_rate = requant(st, mac(mac2(mac3(0, vel, c.ff_vel, accel, c.ff_acc, jerk, c.ff_jerk),
                                       snap_count, c.ff_snap, inv_w0_sq, ff_mid_jerk), ff_damping, ff_damping_accel),
                          FF_SHIFT, 32)
        z3_mid = mul_requant(st, mac2(snap_count, 4, accel, 4, jerk), c.acc_scale, Z3_MID_SHIFT, 32)
        phi_ref = add_sat(st, z1_ref, dot2_requant(st, inv_w0_sq, z3_mid, z2_ref, c.half_ts, PHI_REF_SHIFT, 32), 32)
        ka_reference = interp_table(st, c.ka, phi_ref, c.angle_origin_q8, c.angle_shift_q8)
        u_ff = div_trunc(st, mac(0, ff_rate, RATE_TO_COMMAND), ka_reference, 32)
        if law == LAW_FULL:
            v0_ref = mul_requant(st, kappa0, z3_ref, V0_REF_SHIFT, 32)
            fb_rate = mul_requant(st, fb_gain, sub_sat(st, v0, v0_ref, 32), FB_SHIFT, 32)
            u_fb = div_trunc(st, mac(0, fb_rate, RATE_TO_COMMAND), ka_reference, 32)
        valve_target = clamp(shr_round(add_sat(st, u_ff, u_fb, 32), COMMAND_TO_VALVE), VALVE_MIN, VALVE_MAX)

    # 7. output limits: |u| <= 1 (above) and |k_A u| <= max rate; rate limit: the law's
    # command in ACTIVE, a ramp to 0 otherwise
    rate_target = mul_requant(st, ka_measured, valve_target, RATE_COMMAND_SHIFT, 32)
    if rate_target > c.max_rate or rate_target < c.max_rate_neg:
        valve_target = div_trunc(st, c.limit_numerator, ka_measured, 32)
        if rate_target < 0:
            valve_target = neg_sat(st, valve_target, 32)
        rate_target = mul_requant(st, ka_measured, valve_target, RATE_COMMAND_SHIFT, 32)
    if mode == ACTIVE:
        slew_neg, slew = SLEW_ACTIVE_NEG, SLEW_ACTIVE
    else:
        valve_target, rate_target, slew_neg, slew = 0, 0, STOP_RAMP_NEG, STOP_RAMP
    valve = add_sat(st, s.valve, clamp(sub_sat(st, valve_target, s.valve, 32), slew_neg, slew), 16)
    s.valve = valve

    # 7b. time update with the applied command: actuator model, observer (mean ddphi_A)
    rate_command = rate_target if valve == valve_target else mul_requant(st, ka_measured, valve,
                                                                         RATE_COMMAND_SHIFT, 32)
    rate_error = sub_sat(st, rate_command, dphi_m, 32)
    accel_input = mul_requant(st, c.accel_per_rate, rate_error, ACCEL_SHIFT, 32)
    s.dphi_m = dot2_requant(st, dphi_m, DECAY_ONE, c.one_minus_decay, rate_error, DECAY_Q, 32)
    s.phi_m = add_sat(st, phi_m, dot2_requant(st, c.coupling, dphi_m, c.ts_minus_coupling, rate_command,
                                              PHI_STEP_SHIFT, 32), 32)
    s.v0 = dot3_requant(st, ad00, v0, ad01, dv0, bd0, accel_input, AD0_Q, 32)
    s.dv0 = dot3_requant(st, ad10, v0, ad11, dv0, bd1, accel_input, AD1_Q, 32)
    s.v1 = dot3_requant(st, ad22, v1, ad23, dv1, bd2, accel_input, AD2_Q, 32)
    s.dv1 = dot3_requant(st, ad32, v1, ad33, dv1, bd3, accel_input, AD3_Q, 32)
    s.offset = offset
    overtone_v1, overtone_dv1 = s.overtone_v1, s.overtone_dv1  # the mode-1 model, without correction
    s.overtone_v1 = dot3_requant(st, ad22, overtone_v1, ad23, overtone_dv1, bd2, accel_input, AD2_Q, 32)
    s.overtone_dv1 = dot3_requant(st, ad32, overtone_v1, ad33, overtone_dv1, bd3, accel_input, AD3_Q, 32)

    # 8. state machine
    causes = sm.fault_causes(st, s)
    sm.advance(s, causes)
    s.prev_angle, s.prev_length, s.prev_load = angle, length, load
    return s, Outputs(
        valve, s.mode, s.fault_code, causes, s.schedule_clamped, 1 if st.saturations != saturations_before else 0,
        st.saturations, st.div_by_zero, u_ff, u_fb, z1_ref, z2_ref, z3_ref, z4_ref, nu_ref, 1 if at_rest else 0,
        v0, v1, offset, strain_deflection,
    )


def _stale_cycles(fresh: int, stale: int) -> int:
    """Consecutive cycles without a fresh frame after this one (capped at STALE_CAP)."""
    if fresh:
        return 0
    if stale < STALE_CAP:
        stale += 1
    return stale


def _estimate_strain_gain(s: State, st: SatCounter, strain_deflection: int, c_sigma: int, c_psi: int,
                          gyro_to_rate: int, inv_w0_sq: int) -> None:
    """One update of the strain-gain estimate (adaptation.StrainGainEstimator.update): a reset on a
    new 1/w0^2, the samples taken at the first update after a restart or a hold, else a and b through
    the band filter, the sums and g = (sum(a b) + w) / (sum(b b) + w), clipped, and 1/g."""
    c = s.calibration
    reference = s.reset_inv_w0_sq
    if mac(0, abs_sat(st, sub_sat(st, inv_w0_sq, reference, 32), 32), c.adapt_reset_fraction) > reference:
        s.reset_inv_w0_sq = inv_w0_sq
        s.sum_ab = s.sum_bb = 0
        s.strain_gain = s.inv_strain_gain = STRAIN_GAIN_ONE
    strain_input = sub_sat(st, strain_deflection, mul_requant(st, c_sigma, s.overtone_v1, C_SIGMA_Q, 32), 32)
    gyro_input = sub_sat(st, mul_requant(st, s.gyro, gyro_to_rate, GYRO_INPUT_SHIFT, 32),
                         mul_requant(st, c_psi, s.overtone_dv1, C_PSI_Q, 32), 32)
    angle = s.angle
    if s.adapt_phase != ADAPT_RUNNING:
        if s.adapt_phase == ADAPT_RESTARTED:
            s.adapt_gyro_first = gyro_input
        s.adapt_strain, s.adapt_gyro, s.adapt_angle = strain_input, gyro_input, angle
        s.adapt_phase = ADAPT_RUNNING
        return
    a_in = sat(st, mac(0, sub_sat(st, strain_input, s.adapt_strain, 32), c.cycles_per_s), 32)
    angle_rate = mul_requant(st, sat(st, mac(0, sub_sat(st, angle, s.adapt_angle, 32), c.cycles_per_s), 32),
                             gyro_to_rate, GYRO_INPUT_SHIFT, 32)
    b_in = requant(st, mac2(mac(gyro_input, s.adapt_gyro, 1), angle_rate, -2, s.adapt_gyro_first, -2), 1, 32)
    s.adapt_strain, s.adapt_gyro, s.adapt_angle = strain_input, gyro_input, angle
    band = s.coef[I_BAND:I_BAND + N_BAND]
    band_a = _band_filtered(st, s.band_a_states, band, a_in)
    band_b = _band_filtered(st, s.band_b_states, band, b_in)
    forgetting = c.adapt_forgetting
    s.sum_ab = add_sat(st, mul_requant(st, forgetting, s.sum_ab, FORGETTING_Q, 32),
                       mul_requant(st, band_a, band_b, PRODUCT_SHIFT, 32), 32)
    sum_bb = add_sat(st, mul_requant(st, forgetting, s.sum_bb, FORGETTING_Q, 32),
                     mul_requant(st, band_b, band_b, PRODUCT_SHIFT, 32), 32)
    s.sum_bb = sum_bb
    if sum_bb >= c.adapt_threshold:
        prior = c.adapt_prior
        gain = clamp(div_trunc(st, mac(0, add_sat(st, s.sum_ab, prior, 32), STRAIN_GAIN_ONE),
                               add_sat(st, sum_bb, prior, 32), 32), c.strain_gain_min, c.strain_gain_max)
        s.strain_gain = gain
        s.inv_strain_gain = div_trunc(st, STRAIN_GAIN_SQ, gain, 32)


def _band_filtered(st: SatCounter, states: list[int], band: list[int], x: int) -> int:
    """x (Q26 m/s) through the band filter's chain, its section states in ``states`` (Q26, two a
    section, direct form II transposed: y = b0 x + s1, s1 = b1 x + p1 y + s2, s2 = b0 x + p2 y)."""
    for index in range(len(BAND_CHAIN)):
        first = 4 * BAND_CHAIN[index]
        b0, b1, p1, p2 = band[first], band[first + 1], band[first + 2], band[first + 3]
        y = dot2_requant(st, b0, x, states[2 * index], BAND_ONE, BAND_Q, 32)
        states[2 * index] = dot3_requant(st, b1, x, p1, y, states[2 * index + 1], BAND_ONE, BAND_Q, 32)
        states[2 * index + 1] = dot2_requant(st, b0, x, p2, y, BAND_Q, 32)
        x = y
    return x


def _restart_estimators(s: State, angle_q8: int) -> None:
    """Actuator model at the encoder angle and at rest, observer and the strain-gain estimate at
    zero (g = 1), jump checks against this cycle's values (power-up state)."""
    s.phi_m, s.dphi_m = angle_q8, 0
    s.v0 = s.dv0 = s.v1 = s.dv1 = s.offset = 0
    s.overtone_v1 = s.overtone_dv1 = 0
    s.adapt_phase = ADAPT_RESTARTED
    s.adapt_strain = s.adapt_gyro = s.adapt_gyro_first = s.adapt_angle = 0
    for k in range(BAND_STATES):
        s.band_a_states[k] = s.band_b_states[k] = 0
    s.sum_ab = s.sum_bb = s.reset_inv_w0_sq = 0
    s.strain_gain = s.inv_strain_gain = STRAIN_GAIN_ONE
    s.u_off = 0
    s.prev_angle, s.prev_length, s.prev_load = s.angle, s.length, s.load


def _reset_reference(s: State, angle_q8: int) -> None:
    """Reference at rest (it anchors at the encoder angle in this cycle's step 3)."""
    history = s.history
    for k in range(RING_SIZE):
        history[k] = 0
    s.head, s.idle_cycles = 0, s.calibration.at_rest_cycles
    s.jerk = s.accel = s.vel = s.pos = 0
    s.ref_angle = angle_q8


def _anchor(s: State, st: SatCounter, angle_q8: int) -> None:
    """Re-anchor the reference at rest to the encoder angle; committed window
    ceil((lo - anchor) / step) .. floor((hi - anchor) / step)."""
    c = s.calibration
    s.anchor, s.pos, s.committed = angle_q8, 0, 0
    below = sat(st, shr_floor(mac(0, sub_sat(st, angle_q8, c.window_lo, 32), c.steps_per_angle), STEPS_SHIFT), 32)
    s.committed_lo = neg_sat(st, below, 32)
    s.committed_hi = sat(st, shr_floor(mac(0, sub_sat(st, c.window_hi, angle_q8, 32), c.steps_per_angle),
                                       STEPS_SHIFT), 32)
