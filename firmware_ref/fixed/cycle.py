"""The fixed-point controller cycle: the design controller in integers, one call per 10 ms.

A C-like reference: plain ints, a flat state record, every operation on a signal is
an operator of ``ops.py`` (no float, no other arithmetic; indices and cycle counters
excepted). Q formats and shift counts come from ``qformats.py``, coefficients from
``firmware_ref/generated/fixed_schedule.py``. Internal units: angles in mdeg, rates in
mdeg/s, deflections in m (qformats module doc).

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

from dataclasses import dataclass, field
from typing import Final, NamedTuple

from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.ops import (INT32_MAX, INT32_MIN, SatCounter, add_sat, clamp, div_trunc, dot2_requant,
                                    dot3_requant, interp2, interp_table, locate_breakpoint, mac, mac2, mac3,
                                    mul_requant, neg_sat, requant, sat, shr_floor, shr_round, sub_sat)
from firmware_ref.fixed.qformats import (ACCEL_Q, ANGLE_Q, COEFFICIENTS, COMMAND_Q, DEFLECTION_Q, INPUTS,
                                         NODE_COEFFICIENTS, OUTPUTS, QFORMATS, RATE_Q, RING_SIZE, STATES, VALVE_Q,
                                         fraction)
from firmware_ref.generated import fixed_schedule as tables

__all__ = ["LAW_OFF", "LAW_FEEDFORWARD", "LAW_FULL", "OBSERVER_MIMO", "OBSERVER_PAPER", "State", "Inputs",
           "Outputs", "initial_state", "make_inputs", "step", "state_values", "schedule_coefficients"]

#: control laws (DBC Status_Mode) and observer variants (fixed_schedule.OBSERVERS)
LAW_OFF: Final = 0
LAW_FEEDFORWARD: Final = 1
LAW_FULL: Final = 2
OBSERVER_MIMO: Final = 0
OBSERVER_PAPER: Final = 1


def _require(condition: bool, problem: str) -> None:
    if not condition:
        raise RuntimeError(f"fixed-point cycle: {problem}")


_require(tables.COEFFICIENTS == NODE_COEFFICIENTS
         and tables.FRACTION_LENGTHS == tuple(fraction(name) for name in NODE_COEFFICIENTS)
         and tables.OBSERVERS == ("mimo", "paper"),
         "firmware_ref/generated/fixed_schedule.py does not match firmware_ref/fixed/qformats.py; "
         "regenerate it with `ladder tables generate`")

# --- constants: generated coefficients, and shift counts from the Q-format table ------------
# (module constants: read faster per cycle than the attributes of the modules they come from)
ACTIVE: Final = sm.ACTIVE
RESTART_ESTIMATORS: Final = sm.RESTART_ESTIMATORS
STALE_CAP: Final = sm.STALE_CAP
LENGTH_ORIGIN: Final = tables.LENGTH_AXIS[0]
LENGTH_SHIFT: Final = tables.LENGTH_AXIS[1]
LENGTH_POINTS: Final = tables.LENGTH_AXIS[2]
LOAD_ORIGIN: Final = tables.LOAD_AXIS[0]
LOAD_SHIFT: Final = tables.LOAD_AXIS[1]
LOAD_POINTS: Final = tables.LOAD_AXIS[2]
ANGLE_ORIGIN: Final = tables.ANGLE_AXIS[0]
ANGLE_SHIFT: Final = tables.ANGLE_AXIS[1]
ANGLE_POINTS: Final = tables.ANGLE_AXIS[2]
LENGTH_LAST: Final = LENGTH_ORIGIN + ((LENGTH_POINTS - 1) << LENGTH_SHIFT)
LOAD_LAST: Final = LOAD_ORIGIN + ((LOAD_POINTS - 1) << LOAD_SHIFT)
ANGLE_ORIGIN_Q8: Final = ANGLE_ORIGIN << ANGLE_Q
ANGLE_SHIFT_Q8: Final = ANGLE_SHIFT + ANGLE_Q
NODES: Final = tables.NODES
KA: Final = tables.KA
CRUISE: Final = tables.CRUISE
_require(len(KA) == len(CRUISE) == ANGLE_POINTS,  # interp_table takes the axis length from the table
         "firmware_ref/generated/fixed_schedule.py: KA and CRUISE must have one entry per ANGLE_AXIS point")
N_NODE: Final = len(NODE_COEFFICIENTS)
N_COEF: Final = len(COEFFICIENTS)
I_K3: Final = NODE_COEFFICIENTS.index("k3")
I_INV_L_EFF: Final = NODE_COEFFICIENTS.index("inv_l_eff")
I_FB_GAIN: Final = N_NODE

ANGLE_ONE: Final = 1 << ANGLE_Q
GYRO_ONE: Final = 1 << RATE_Q  # raw mdeg -> Q8, raw mdeg/s -> Q15
GAIN_PHI: Final = tables.GAIN_PHI
GAIN_DPHI: Final = tables.GAIN_DPHI
GAIN_Q: Final = fraction("gain_phi")
GAIN_ONE: Final = 1 << GAIN_Q
DPHI_SHIFT: Final = fraction("gain_dphi") + ANGLE_Q - RATE_Q  # gain x angle error -> rate
DPHI_ONE: Final = 1 << DPHI_SHIFT
CRUISE_SHIFT: Final = fraction("cruise")

# trajectory generator (firmware_ref/design/trajectory.py): windows N1, N2, N3 cycles
N1: Final = tables.WINDOWS[0]
N2: Final = tables.WINDOWS[1]
N3: Final = tables.WINDOWS[2]
AT_REST_CYCLES: Final = N1 + N2 + N3 + 1  # idle commands until the reference is exactly at rest
RING_MASK: Final = RING_SIZE - 1
LEVER_FULL: Final = tables.LEVER_FULL
LEVER_FULL_NEG: Final = -tables.LEVER_FULL
VEL_SCALE: Final = tables.VEL_SCALE
ACC_SCALE: Final = tables.ACC_SCALE
JERK_SCALE: Final = tables.JERK_SCALE
SNAP_SCALE: Final = tables.SNAP_SCALE
Z2_SHIFT: Final = fraction("vel_scale") - RATE_Q
Z3_SHIFT: Final = fraction("acc_scale") - ACCEL_Q
Z3_MID_SHIFT: Final = Z3_SHIFT + 2  # (4 A + 4 J + D) / 4
Z4_SHIFT: Final = fraction("jerk_scale") - ACCEL_Q
NU_SHIFT: Final = fraction("snap_scale") - ACCEL_Q
POS_DIVISOR: Final = tables.POS_DIVISOR
STEPS_PER_ANGLE: Final = tables.STEPS_PER_ANGLE
STEPS_SHIFT: Final = fraction("steps_per_angle")
WINDOW_LO: Final = tables.ANGLE_WINDOW[0]
WINDOW_HI: Final = tables.ANGLE_WINDOW[1]

# feedforward (one MAC chain over the reference counts) and the k_A lookup angle
FF_VEL: Final = tables.FF_VEL
FF_ACC: Final = tables.FF_ACC
FF_JERK: Final = tables.FF_JERK
FF_SNAP: Final = tables.FF_SNAP
FF_JERK_SNAP: Final = tables.FF_JERK_SNAP
FF_MID_JERK_SHIFT: Final = fraction("ff_jerk_snap") - ACCEL_Q
FF_SHIFT: Final = fraction("ff_vel") - RATE_Q
HALF_TS: Final = tables.HALF_TS
PHI_REF_SHIFT: Final = fraction("inv_w0_sq") + ACCEL_Q - ANGLE_Q
KA_Q: Final = fraction("ka")
RATE_TO_COMMAND: Final = 1 << (COMMAND_Q + KA_Q - RATE_Q)  # rate / k_A -> Q28 command
RATE_TO_VALVE: Final = 1 << (VALVE_Q + KA_Q - RATE_Q)  # rate / k_A -> Q15 valve
COMMAND_TO_VALVE: Final = COMMAND_Q - VALVE_Q

# feedback
V0_REF_SHIFT: Final = fraction("kappa0") + ACCEL_Q - DEFLECTION_Q
FB_SHIFT: Final = fraction("fb_gain") + DEFLECTION_Q - RATE_Q
TAU_MDEG: Final = tables.TAU_MDEG
K3_L_SHIFT: Final = fraction("k3") + fraction("inv_l_eff") - fraction("k3_inv_l_eff")
FB_GAIN_SHIFT: Final = fraction("k3_inv_l_eff") + fraction("tau_mdeg") - fraction("fb_gain")

# output stage
MAX_RATE: Final = tables.MAX_RATE
MAX_RATE_NEG: Final = -tables.MAX_RATE
LIMIT_NUMERATOR: Final = tables.LIMIT_NUMERATOR
VALVE_MAX: Final = (1 << VALVE_Q) - 1
VALVE_MIN: Final = 1 - (1 << VALVE_Q)  # |u| <= 1 - 2^-15
OFF_RATE_PER_STEP: Final = tables.OFF_RATE_PER_STEP
OFF_RAMP: Final = tables.OFF_RAMP
OFF_RAMP_NEG: Final = -tables.OFF_RAMP
SLEW_ACTIVE: Final = sm.SLEW_ACTIVE
STOP_RAMP: Final = sm.STOP_RAMP
SLEW_ACTIVE_NEG: Final = -SLEW_ACTIVE
STOP_RAMP_NEG: Final = -STOP_RAMP

# estimators' time update
RATE_COMMAND_SHIFT: Final = KA_Q + VALVE_Q - RATE_Q
ACCEL_PER_RATE: Final = tables.ACCEL_PER_RATE
ACCEL_SHIFT: Final = fraction("accel_per_rate") + RATE_Q - ACCEL_Q
ONE_MINUS_DECAY: Final = tables.ONE_MINUS_DECAY
DECAY_Q: Final = fraction("one_minus_decay")
DECAY_ONE: Final = 1 << DECAY_Q
COUPLING: Final = tables.COUPLING
TS_MINUS_COUPLING: Final = tables.TS_MINUS_COUPLING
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

_require(all(fraction(f"m{row}0") == fraction(f"m{row}1") for row in range(5))
         and all(fraction(a) == fraction(b) == fraction(c) + ACCEL_Q - DEFLECTION_Q
                 for a, b, c in (("ad00", "ad01", "bd0"), ("ad10", "ad11", "bd1"),
                                 ("ad22", "ad23", "bd2"), ("ad32", "ad33", "bd3")))
         and all(fraction(name) == fraction("ff_vel") for name in ("ff_acc", "ff_jerk", "ff_snap"))
         and fraction("inv_w0_sq") + ACCEL_Q == fraction("ff_vel")
         and fraction("jerk_scale") == fraction("ff_jerk_snap")
         and fraction("half_ts") + RATE_Q == fraction("inv_w0_sq") + ACCEL_Q
         and fraction("ts_minus_coupling") == fraction("coupling")
         and fraction("limit_numerator") - KA_Q == VALVE_Q and fraction("max_rate") == RATE_Q
         and fraction("cruise") == fraction("cruise_fraction")
         and AT_REST_CYCLES <= RING_SIZE and RING_SIZE & RING_MASK == 0,
         "the Q formats of qformats.py do not line up for the cycle's MAC chains")
# the reference's limits (velocity V, acceleration V/T1, jerk 2 V/(T1 T2), snap 4 V/(T1 T2 T3))
# as counts must fit the declared state ranges
_require(6 * LEVER_FULL * N1 * N2 * N3 <= QFORMATS["vel"].maximum
         and 2 * LEVER_FULL * N2 * N3 <= QFORMATS["accel"].maximum
         and 2 * LEVER_FULL * N3 <= QFORMATS["jerk"].maximum
         and AT_REST_CYCLES <= QFORMATS["idle_cycles"].maximum,
         f"the trajectory windows {tables.WINDOWS} give reference counts beyond the state words of qformats.py")
_require(LEVER_FULL * OFF_RATE_PER_STEP <= INT32_MAX,
         "law off: a full-scale command times off_rate_per_step leaves int32 (an operand of the next mac)")


@dataclass(slots=True)
class State:
    """Everything the cycle keeps between calls (C: one struct). Field formats:
    qformats.STATES; ``coef`` holds the ``sched_*`` entries in COEFFICIENTS order,
    ``counter`` the saturation and division-by-zero counts."""

    law: int
    observer: int
    mode: int = sm.INIT
    fault_code: int = 0
    valid_cycles: int = 0
    pending: int = sm.RESTART_ESTIMATORS
    lever: int = 0
    deadman: int = 0
    angle: int = 0
    strain: int = 0
    gyro: int = 0
    length: int = 0
    load: int = 0
    lever_stale: int = sm.STALE_CAP
    angle_stale: int = sm.STALE_CAP
    strain_stale: int = sm.STALE_CAP
    gyro_stale: int = sm.STALE_CAP
    length_load_stale: int = sm.STALE_CAP
    prev_angle: int = 0
    prev_length: int = 0
    prev_load: int = 0
    sched_length: int = -1
    sched_load: int = -1
    schedule_clamped: int = 0
    coef: list[int] = field(default_factory=lambda: [0] * N_COEF)
    phi_m: int = 0
    dphi_m: int = 0
    v0: int = 0
    dv0: int = 0
    v1: int = 0
    dv1: int = 0
    offset: int = 0
    history: list[int] = field(default_factory=lambda: [0] * RING_SIZE)
    head: int = 0
    idle_cycles: int = AT_REST_CYCLES
    jerk: int = 0
    accel: int = 0
    vel: int = 0
    pos: int = 0
    committed: int = 0
    committed_lo: int = 0
    committed_hi: int = 0
    anchor: int = 0
    ref_angle: int = 0
    valve: int = 0
    u_off: int = 0
    counter: SatCounter = field(default_factory=SatCounter)


class Inputs(NamedTuple):
    """One cycle's raw bus integers and freshness flags (qformats.INPUTS); build with
    :func:`make_inputs`."""

    lever: int
    deadman: int
    angle: int
    strain: int
    gyro: int
    length: int
    load: int
    lever_fresh: int
    angle_fresh: int
    strain_fresh: int
    gyro_fresh: int
    length_load_fresh: int


class Outputs(NamedTuple):
    """One cycle's results (qformats.OUTPUTS): the valve word, status and diagnostics.
    ``mode`` and ``fault_code`` are after this cycle's transition."""

    valve: int
    mode: int
    fault_code: int
    causes: int
    schedule_clamped: int
    saturated: int
    saturations: int
    div_by_zero: int
    u_ff: int
    u_fb: int
    z1_ref: int
    z2_ref: int
    z3_ref: int
    z4_ref: int
    nu_ref: int
    reference_at_rest: int
    v0_hat: int
    v1_hat: int
    offset_hat: int
    strain_deflection: int


_require(Inputs._fields == tuple(entry.name for entry in INPUTS)
         and Outputs._fields == tuple(entry.name for entry in OUTPUTS),
         "Inputs/Outputs fields differ from qformats.INPUTS/OUTPUTS")


def initial_state(law: int = LAW_FULL, observer: int = OBSERVER_MIMO) -> State:
    """The state at power-up (mode INIT). ``law``: LAW_OFF, LAW_FEEDFORWARD or
    LAW_FULL; ``observer``: OBSERVER_MIMO or OBSERVER_PAPER."""
    if law not in (LAW_OFF, LAW_FEEDFORWARD, LAW_FULL):
        raise ValueError(f"control law {law!r} is unknown: use LAW_OFF (0), LAW_FEEDFORWARD (1) or LAW_FULL (2)")
    if observer not in (OBSERVER_MIMO, OBSERVER_PAPER):
        raise ValueError(f"observer variant {observer!r} is unknown: use OBSERVER_MIMO (0) or OBSERVER_PAPER (1)")
    return State(law=law, observer=observer)


def make_inputs(lever: object, deadman: object, angle: object, strain: object, gyro: object, length: object,
                load: object, lever_fresh: object = 1, angle_fresh: object = 1, strain_fresh: object = 1,
                gyro_fresh: object = 1, length_load_fresh: object = 1) -> Inputs:
    """Inputs from raw bus integers (docs/architecture.md); flags 0/1 (bools accepted).

    Any integer type is taken (numpy's too). Raises ValueError naming the input when a
    value is not an integer of its raw word; values outside the *plausible* range are
    accepted (the cycle flags them as faults).
    """
    given = (lever, deadman, angle, strain, gyro, length, load,
             lever_fresh, angle_fresh, strain_fresh, gyro_fresh, length_load_fresh)
    values: list[int] = []
    for entry, value in zip(INPUTS, given):
        low, high = entry.word_range
        raw = getattr(value, "__index__")() if hasattr(value, "__index__") else None
        if raw is None or not low <= raw <= high:
            raise ValueError(f"fixed-point input {entry.name} = {value!r} is not a raw {entry.type_name} "
                             f"integer ({low}..{high}, {entry.unit}): pass the bus value unscaled")
        values.append(raw)
    return Inputs(*values)


def state_values(state: State) -> tuple[int, ...]:
    """The state as integers in qformats.STATES order (arrays expanded)."""
    values: list[int] = []
    for entry in STATES:
        if entry.name in _COEF_INDEX:
            values.append(state.coef[_COEF_INDEX[entry.name]])
        elif entry.name in ("saturations", "div_by_zero"):
            values.append(getattr(state.counter, entry.name))
        elif entry.count > 1:
            values.extend(getattr(state, entry.name))
        else:
            values.append(getattr(state, entry.name))
    return tuple(values)


_COEF_INDEX: Final = {f"sched_{entry.name}": index for index, entry in enumerate(COEFFICIENTS)}


def schedule_coefficients(st: SatCounter, length: int, load: int, observer: int) -> list[int]:
    """The scheduled coefficients (qformats.COEFFICIENTS order) at raw ``length`` (mm)
    and ``load`` (0.1 kg): bilinear ``interp2`` on the generated nodes, clamped at the
    grid's edges, then the products computed from them."""
    i, fi = locate_breakpoint(sub_sat(st, length, LENGTH_ORIGIN, 32), LENGTH_SHIFT, LENGTH_POINTS)
    j, fj = locate_breakpoint(sub_sat(st, load, LOAD_ORIGIN, 32), LOAD_SHIFT, LOAD_POINTS)
    nodes = NODES[observer]
    n00, n01, n10, n11 = nodes[i][j], nodes[i][j + 1], nodes[i + 1][j], nodes[i + 1][j + 1]
    coef = [0] * N_COEF
    for k in range(N_NODE):
        coef[k] = interp2(n00[k], n01[k], n10[k], n11[k], fi, LENGTH_SHIFT, fj, LOAD_SHIFT)
    k3_inv_l_eff = mul_requant(st, coef[I_K3], coef[I_INV_L_EFF], K3_L_SHIFT, 32)
    coef[I_FB_GAIN] = mul_requant(st, k3_inv_l_eff, TAU_MDEG, FB_GAIN_SHIFT, 32)
    return coef


def step(s: State, inputs: Inputs) -> tuple[State, Outputs]:
    """One control cycle (see the module doc for the order)."""
    st = s.counter
    saturations_before = st.saturations
    (lever, deadman, angle, strain, gyro, length, load,
     lever_fresh, angle_fresh, strain_fresh, gyro_fresh, length_load_fresh) = inputs

    # 1. latch inputs
    if lever_fresh:
        s.lever, s.deadman, s.lever_stale = lever, deadman, 0
    elif s.lever_stale < STALE_CAP:
        s.lever_stale += 1
    if angle_fresh:
        s.angle, s.angle_stale = angle, 0
    else:
        angle = s.angle
        if s.angle_stale < STALE_CAP:
            s.angle_stale += 1
    if strain_fresh:
        s.strain, s.strain_stale = strain, 0
    elif s.strain_stale < STALE_CAP:
        s.strain_stale += 1
    if gyro_fresh:
        s.gyro, s.gyro_stale = gyro, 0
    elif s.gyro_stale < STALE_CAP:
        s.gyro_stale += 1
    if length_load_fresh:
        s.length, s.load, s.length_load_stale = length, load, 0
    else:
        length, load = s.length, s.load
        if s.length_load_stale < STALE_CAP:
            s.length_load_stale += 1

    # 2. schedule, and the restarts the state machine asked for
    if length != s.sched_length or load != s.sched_load:
        s.coef = schedule_coefficients(st, length, load, s.observer)
        s.schedule_clamped = 1 if length < LENGTH_ORIGIN or length > LENGTH_LAST or load > LOAD_LAST else 0
        s.sched_length, s.sched_load = length, load
    (inv_w0_sq, kappa0, _inv_l_eff, _k3, strain_to_deflection, gyro_to_rate,
     ad00, ad01, ad10, ad11, ad22, ad23, ad32, ad33, bd0, bd1, bd2, bd3,
     c_sigma, c_psi, m00, m01, m10, m11, m20, m21, m30, m31, m40, m41, fb_gain) = s.coef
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
    phi_m = dot2_requant(st, phi_m, GAIN_ONE, GAIN_PHI, angle_error, GAIN_Q, 32)
    dphi_m = dot2_requant(st, dphi_m, DPHI_ONE, GAIN_DPHI, angle_error, DPHI_SHIFT, 32)

    # 3. trajectory generator: command -> limits -> history -> exact integer reference
    cruise_fraction = interp_table(st, CRUISE, s.ref_angle, ANGLE_ORIGIN_Q8, ANGLE_SHIFT_Q8)
    command = mul_requant(st, s.lever if mode == ACTIVE and s.deadman else 0, cruise_fraction, CRUISE_SHIFT, 32)
    if s.idle_cycles >= AT_REST_CYCLES:
        _anchor(s, st, angle_q8)
    history, head, committed = s.history, s.head, s.committed
    head += 1
    head &= RING_MASK
    window_ago = history[(head - N1) & RING_MASK]
    command_clipped = clamp(command, LEVER_FULL_NEG, LEVER_FULL)  # full scale
    w = command_clipped
    change = sub_sat(st, w, window_ago, 32)  # acceleration limit: one full lever per N1 cycles
    if change > LEVER_FULL:
        w = add_sat(st, window_ago, LEVER_FULL, 32)
    elif change < LEVER_FULL_NEG:
        w = add_sat(st, window_ago, LEVER_FULL_NEG, 32)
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
    elif s.idle_cycles < AT_REST_CYCLES:
        s.idle_cycles += 1
    history[head] = w
    s.head = head
    # the three box derivatives, D = w - w[N3] - w[N2] + w[N2+N3] - w[N1] + w[N1+N3] + w[N1+N2]
    # - w[N1+N2+N3] (w[n]: n cycles ago); |D| <= 8 full levers, exact
    snap_count = mac(mac3(mac3(w, history[(head - N3) & RING_MASK], -1, history[(head - N2) & RING_MASK], -1,
                               history[(head - N2 - N3) & RING_MASK], 1),
                          window_ago, -1, history[(head - N1 - N3) & RING_MASK], 1,
                          history[(head - N1 - N2) & RING_MASK], 1),
                     history[(head - N1 - N2 - N3) & RING_MASK], -1)
    jerk, accel, vel, pos = s.jerk, s.accel, s.vel, s.pos
    at_rest = snap_count == 0 and vel == 0 and accel == 0 and jerk == 0
    z1_ref = add_sat(st, s.anchor, div_trunc(st, pos, POS_DIVISOR, 32), 32)
    z2_ref = mul_requant(st, vel, VEL_SCALE, Z2_SHIFT, 32)
    z3_ref = mul_requant(st, accel, ACC_SCALE, Z3_SHIFT, 32)
    z4_ref = mul_requant(st, jerk, JERK_SCALE, Z4_SHIFT, 32)
    nu_ref = mul_requant(st, snap_count, SNAP_SCALE, NU_SHIFT, 32)
    s.pos = mac(mac3(pos, 4, vel, 6, accel, 4, jerk), 1, snap_count)  # int64, exact
    s.vel = sat(st, mac3(vel, 3, accel, 3, jerk, 1, snap_count), 32)
    s.accel = sat(st, mac2(accel, 2, jerk, 1, snap_count), 32)
    s.jerk = add_sat(st, jerk, snap_count, 32)
    s.ref_angle = z1_ref

    # 4b. observer correction (current estimator): residuals of both sensors, x += M r
    v0, dv0, v1, dv1, offset = s.v0, s.dv0, s.v1, s.dv1, s.offset
    strain_deflection = mul_requant(st, s.strain, strain_to_deflection, SD_SHIFT, 32)
    strain_prediction = dot2_requant(st, v0, C_SIGMA_ONE, c_sigma, v1, C_SIGMA_Q, 32)
    strain_residual = sub_sat(st, strain_deflection, strain_prediction, 32)
    gyro_rate = mul_requant(st, sub_sat(st, mac(0, s.gyro, GYRO_ONE), dphi_m, 32), gyro_to_rate,
                            GYRO_RATE_SHIFT, 32)
    gyro_prediction = dot3_requant(st, dv0, C_PSI_ONE, c_psi, dv1, offset, C_PSI_ONE, C_PSI_Q, 32)
    gyro_residual = sub_sat(st, gyro_rate, gyro_prediction, 32)
    v0 = dot3_requant(st, v0, M0_ONE, m00, strain_residual, m01, gyro_residual, M0_Q, 32)
    dv0 = dot3_requant(st, dv0, M1_ONE, m10, strain_residual, m11, gyro_residual, M1_Q, 32)
    v1 = dot3_requant(st, v1, M2_ONE, m20, strain_residual, m21, gyro_residual, M2_Q, 32)
    dv1 = dot3_requant(st, dv1, M3_ONE, m30, strain_residual, m31, gyro_residual, M3_Q, 32)
    offset = dot3_requant(st, offset, M4_ONE, m40, strain_residual, m41, gyro_residual, M4_Q, 32)

    # 5. feedforward and 6. feedback: rates at mid-cycle / on the v0 error, divided by k_A
    ka_measured = interp_table(st, KA, angle, ANGLE_ORIGIN, ANGLE_SHIFT)
    u_ff = u_fb = 0
    if law == LAW_OFF:  # the lever's command (full scale), stopped at the window's edge
        if (command_clipped > 0 and angle_q8 >= WINDOW_HI) or (command_clipped < 0 and angle_q8 <= WINDOW_LO):
            command_clipped = 0
        # |command_clipped| <= LEVER_FULL, so the inner mac's result is an int32 operand
        off_target = div_trunc(st, mac(0, mac(0, command_clipped, OFF_RATE_PER_STEP), RATE_TO_VALVE), ka_measured, 32)
        u_off = add_sat(st, s.u_off, clamp(sub_sat(st, off_target, s.u_off, 32), OFF_RAMP_NEG, OFF_RAMP), 32)
        s.u_off = u_off
        valve_target = clamp(u_off, VALVE_MIN, VALVE_MAX)
    else:
        ff_mid_jerk = dot2_requant(st, jerk, JERK_SCALE, snap_count, FF_JERK_SNAP, FF_MID_JERK_SHIFT, 32)
        ff_rate = requant(st, mac2(mac3(0, vel, FF_VEL, accel, FF_ACC, jerk, FF_JERK),
                                   snap_count, FF_SNAP, inv_w0_sq, ff_mid_jerk), FF_SHIFT, 32)
        z3_mid = mul_requant(st, mac2(snap_count, 4, accel, 4, jerk), ACC_SCALE, Z3_MID_SHIFT, 32)
        phi_ref = add_sat(st, z1_ref, dot2_requant(st, inv_w0_sq, z3_mid, z2_ref, HALF_TS, PHI_REF_SHIFT, 32), 32)
        ka_reference = interp_table(st, KA, phi_ref, ANGLE_ORIGIN_Q8, ANGLE_SHIFT_Q8)
        u_ff = div_trunc(st, mac(0, ff_rate, RATE_TO_COMMAND), ka_reference, 32)
        if law == LAW_FULL:
            v0_ref = mul_requant(st, kappa0, z3_ref, V0_REF_SHIFT, 32)
            fb_rate = mul_requant(st, fb_gain, sub_sat(st, v0, v0_ref, 32), FB_SHIFT, 32)
            u_fb = div_trunc(st, mac(0, fb_rate, RATE_TO_COMMAND), ka_reference, 32)
        valve_target = clamp(shr_round(add_sat(st, u_ff, u_fb, 32), COMMAND_TO_VALVE), VALVE_MIN, VALVE_MAX)

    # 7. output limits: |u| <= 1 (above) and |k_A u| <= max rate; rate limit: the law's
    # command in ACTIVE, a ramp to 0 otherwise
    rate_target = mul_requant(st, ka_measured, valve_target, RATE_COMMAND_SHIFT, 32)
    if rate_target > MAX_RATE or rate_target < MAX_RATE_NEG:
        valve_target = div_trunc(st, LIMIT_NUMERATOR, ka_measured, 32)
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
    accel_input = mul_requant(st, ACCEL_PER_RATE, rate_error, ACCEL_SHIFT, 32)
    s.dphi_m = dot2_requant(st, dphi_m, DECAY_ONE, ONE_MINUS_DECAY, rate_error, DECAY_Q, 32)
    s.phi_m = add_sat(st, phi_m, dot2_requant(st, COUPLING, dphi_m, TS_MINUS_COUPLING, rate_command, PHI_STEP_SHIFT,
                                              32), 32)
    s.v0 = dot3_requant(st, ad00, v0, ad01, dv0, bd0, accel_input, AD0_Q, 32)
    s.dv0 = dot3_requant(st, ad10, v0, ad11, dv0, bd1, accel_input, AD1_Q, 32)
    s.v1 = dot3_requant(st, ad22, v1, ad23, dv1, bd2, accel_input, AD2_Q, 32)
    s.dv1 = dot3_requant(st, ad32, v1, ad33, dv1, bd3, accel_input, AD3_Q, 32)
    s.offset = offset

    # 8. state machine
    causes = sm.fault_causes(st, s)
    sm.advance(s, causes)
    s.prev_angle, s.prev_length, s.prev_load = angle, length, load
    return s, Outputs(
        valve, s.mode, s.fault_code, causes, s.schedule_clamped, 1 if st.saturations != saturations_before else 0,
        st.saturations, st.div_by_zero, u_ff, u_fb, z1_ref, z2_ref, z3_ref, z4_ref, nu_ref, 1 if at_rest else 0,
        v0, v1, offset, strain_deflection,
    )


def _restart_estimators(s: State, angle_q8: int) -> None:
    """Actuator model at the encoder angle and at rest, observer at zero, jump checks
    against this cycle's values (power-up state)."""
    s.phi_m, s.dphi_m = angle_q8, 0
    s.v0 = s.dv0 = s.v1 = s.dv1 = s.offset = 0
    s.u_off = 0
    s.prev_angle, s.prev_length, s.prev_load = s.angle, s.length, s.load


def _reset_reference(s: State, angle_q8: int) -> None:
    """Reference at rest (it anchors at the encoder angle in this cycle's step 3)."""
    history = s.history
    for k in range(RING_SIZE):
        history[k] = 0
    s.head, s.idle_cycles = 0, AT_REST_CYCLES
    s.jerk = s.accel = s.vel = s.pos = 0
    s.ref_angle = angle_q8


def _anchor(s: State, st: SatCounter, angle_q8: int) -> None:
    """Re-anchor the reference at rest to the encoder angle; committed window
    ceil((lo - anchor) / step) .. floor((hi - anchor) / step)."""
    s.anchor, s.pos, s.committed = angle_q8, 0, 0
    below = sat(st, shr_floor(mac(0, sub_sat(st, angle_q8, WINDOW_LO, 32), STEPS_PER_ANGLE), STEPS_SHIFT), 32)
    s.committed_lo = neg_sat(st, below, 32)
    s.committed_hi = sat(st, shr_floor(mac(0, sub_sat(st, WINDOW_HI, angle_q8, 32), STEPS_PER_ANGLE), STEPS_SHIFT), 32)
