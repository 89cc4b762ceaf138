"""The record of the fixed-point cycle: its state (C: one struct), inputs and outputs.

``State`` is everything the cycle (``cycle.py``) keeps between calls, with the
calibration it runs (``calibration.py``); ``Inputs`` and ``Outputs`` are one cycle's raw
bus integers and results. Field formats: qformats.STATES, INPUTS and OUTPUTS (raw
integers; angles in mdeg, rates in mdeg/s, deflections in m).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, NamedTuple

from firmware_ref.fixed.calibration import DEFAULT, Calibration
from firmware_ref.fixed.ops import SatCounter
from firmware_ref.fixed.qformats import COEFFICIENTS, INPUTS, QFORMATS, RING_SIZE, STATES, STRAIN_GAIN_Q
from firmware_ref.fixed.state_machine import INIT, RESTART_ESTIMATORS, STALE_CAP

__all__ = ["LAW_OFF", "LAW_FEEDFORWARD", "LAW_FULL", "OBSERVER_MIMO", "OBSERVER_PAPER", "State", "Inputs",
           "Outputs", "initial_state", "make_inputs", "state_values"]

#: control laws (DBC Status_Mode) and observer variants (fixed_schedule.OBSERVERS)
LAW_OFF: Final = 0
LAW_FEEDFORWARD: Final = 1
LAW_FULL: Final = 2
OBSERVER_MIMO: Final = 0
OBSERVER_PAPER: Final = 1
#: the strain-gain estimate: g = 1, and the words of one band-filter chain's states
STRAIN_GAIN_ONE: Final = 1 << STRAIN_GAIN_Q
BAND_STATES: Final = QFORMATS["band_a_states"].count


@dataclass(slots=True)
class State:
    """Everything the cycle keeps between calls (C: one struct). Field formats:
    qformats.STATES; ``coef`` holds the ``sched_*`` entries in COEFFICIENTS order,
    ``counter`` the saturation and division-by-zero counts, ``calibration`` the table
    values the cycle runs on."""

    law: int
    observer: int
    calibration: Calibration = field(repr=False)  # not a state word: state_values leaves it out
    mode: int = INIT
    fault_code: int = 0
    valid_cycles: int = 0
    pending: int = RESTART_ESTIMATORS
    lever: int = 0
    deadman: int = 0
    angle: int = 0
    strain: int = 0
    gyro: int = 0
    length: int = 0
    load: int = 0
    lever_stale: int = STALE_CAP
    angle_stale: int = STALE_CAP
    strain_stale: int = STALE_CAP
    gyro_stale: int = STALE_CAP
    length_load_stale: int = STALE_CAP
    prev_angle: int = 0
    prev_length: int = 0
    prev_load: int = 0
    sched_length: int = -1
    sched_load: int = -1
    schedule_clamped: int = 0
    coef: list[int] = field(default_factory=lambda: [0] * len(COEFFICIENTS))
    phi_m: int = 0
    dphi_m: int = 0
    v0: int = 0
    dv0: int = 0
    v1: int = 0
    dv1: int = 0
    offset: int = 0
    history: list[int] = field(default_factory=lambda: [0] * RING_SIZE)
    head: int = 0
    idle_cycles: int = 0  # initial_state: the calibration's at_rest_cycles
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
    overtone_v1: int = 0
    overtone_dv1: int = 0
    adapt_phase: int = 0
    adapt_strain: int = 0
    adapt_gyro: int = 0
    adapt_gyro_first: int = 0
    adapt_angle: int = 0
    band_a_states: list[int] = field(default_factory=lambda: [0] * BAND_STATES)
    band_b_states: list[int] = field(default_factory=lambda: [0] * BAND_STATES)
    sum_ab: int = 0
    sum_bb: int = 0
    strain_gain: int = STRAIN_GAIN_ONE
    inv_strain_gain: int = STRAIN_GAIN_ONE
    reset_inv_w0_sq: int = 0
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


def initial_state(law: int = LAW_FULL, observer: int = OBSERVER_MIMO, calibration: Calibration = DEFAULT) -> State:
    """The state at power-up (mode INIT). ``law``: LAW_OFF, LAW_FEEDFORWARD or
    LAW_FULL; ``observer``: OBSERVER_MIMO or OBSERVER_PAPER; ``calibration``: the table
    values the cycle runs on (default: the committed tables)."""
    if law not in (LAW_OFF, LAW_FEEDFORWARD, LAW_FULL):
        raise ValueError(f"control law {law!r} is unknown: use LAW_OFF (0), LAW_FEEDFORWARD (1) or LAW_FULL (2)")
    if observer not in (OBSERVER_MIMO, OBSERVER_PAPER):
        raise ValueError(f"observer variant {observer!r} is unknown: use OBSERVER_MIMO (0) or OBSERVER_PAPER (1)")
    return State(law=law, observer=observer, calibration=calibration, idle_cycles=calibration.at_rest_cycles)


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
