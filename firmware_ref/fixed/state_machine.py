"""Mode logic of the fixed-point cycle: INIT -> STANDBY -> ACTIVE, FAULT (step 8).

Runs last in every cycle, on the latched inputs; its transitions govern the *next*
cycle (docs/fixed_point.md, "State machine"):

- INIT: until every input has been fresh and plausible for ``INIT_CYCLES`` cycles in a
  row. The estimators restart in the cycle after any fault cause.
- STANDBY: deadman released; the valve ramps to 0 by ``STOP_RAMP`` per cycle.
- ACTIVE: deadman pressed; entering it resets the reference to rest at the current
  angle. The valve follows the control law, at most ``SLEW_ACTIVE`` per cycle.
- FAULT: any fault cause in STANDBY or ACTIVE. The valve ramps to 0 by ``STOP_RAMP``
  per cycle; ``fault_code`` collects the causes; the estimators restart after every
  cycle with a cause. Recovery to STANDBY: no cause for ``RECOVERY_CYCLES`` cycles,
  the deadman released and the valve at 0.

Fault causes (one bit each, ``FAULT_BITS``): an input frame not fresh for more than
``STALE_LIMIT_CYCLES`` cycles (the latch holds the last value meanwhile), a latched
value outside its plausible range (qformats.INPUTS), or the angle, length or load
moving more than ``*_JUMP`` in one cycle. All thresholds are *derived* (our choice).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Final

from firmware_ref.fixed.ops import SatCounter, sub_sat
from firmware_ref.fixed.qformats import QFORMATS

if TYPE_CHECKING:
    from firmware_ref.fixed.state import State

INIT: Final = 0
STANDBY: Final = 1
ACTIVE: Final = 2
FAULT: Final = 3
MODE_NAMES: Final = ("INIT", "STANDBY", "ACTIVE", "FAULT")

#: fault bits (``causes`` of a cycle, ``fault_code`` latched in FAULT); stale bits in
#: the order of the DBC's Status_*Timeout signals
FAULT_BITS: Final = {
    "lever_stale": 1 << 0, "angle_stale": 1 << 1, "strain_stale": 1 << 2, "gyro_stale": 1 << 3,
    "length_load_stale": 1 << 4,
    "lever_range": 1 << 5, "angle_range": 1 << 6, "strain_range": 1 << 7, "gyro_range": 1 << 8,
    "length_range": 1 << 9, "load_range": 1 << 10,
    "angle_jump": 1 << 11, "length_jump": 1 << 12, "load_jump": 1 << 13,
}
LEVER_STALE: Final = FAULT_BITS["lever_stale"]
ANGLE_STALE: Final = FAULT_BITS["angle_stale"]
STRAIN_STALE: Final = FAULT_BITS["strain_stale"]
GYRO_STALE: Final = FAULT_BITS["gyro_stale"]
LENGTH_LOAD_STALE: Final = FAULT_BITS["length_load_stale"]
LEVER_RANGE: Final = FAULT_BITS["lever_range"]
ANGLE_RANGE: Final = FAULT_BITS["angle_range"]
STRAIN_RANGE: Final = FAULT_BITS["strain_range"]
GYRO_RANGE: Final = FAULT_BITS["gyro_range"]
LENGTH_RANGE: Final = FAULT_BITS["length_range"]
LOAD_RANGE: Final = FAULT_BITS["load_range"]
ANGLE_JUMP: Final = FAULT_BITS["angle_jump"]
LENGTH_JUMP: Final = FAULT_BITS["length_jump"]
LOAD_JUMP: Final = FAULT_BITS["load_jump"]

#: a frame's fresh flag may be false this many cycles in a row before it is a fault (derived)
STALE_LIMIT_CYCLES: Final = 3
#: consecutive cause-free cycles: INIT -> STANDBY, and FAULT -> STANDBY (derived)
INIT_CYCLES: Final = 10
RECOVERY_CYCLES: Final = 100
#: largest plausible change of a latched value in one cycle (derived): 50 deg/s, 25 m/s,
#: 400 kg (more than the rated payload stepping in at once)
ANGLE_JUMP_MDEG: Final = 500
LENGTH_JUMP_MM: Final = 250
LOAD_JUMP_RAW: Final = 4000
#: valve slew per cycle (Q15, derived): ACTIVE 0.25 (never reached by the design law,
#: guards against a jump), ramp to 0 in STANDBY, INIT and FAULT 0.02 (full valve in 0.5 s)
SLEW_ACTIVE: Final = 8192
STOP_RAMP: Final = 655

#: ``State.pending`` bits, set here, acted on at the start of the next cycle
RESTART_ESTIMATORS: Final = 1  # actuator model, observer and reference back to their start
RESET_REFERENCE: Final = 2  # reference back to rest at the current angle

STALE_CAP: Final = STALE_LIMIT_CYCLES + 1
_VALID_CAP: Final = RECOVERY_CYCLES if RECOVERY_CYCLES > INIT_CYCLES else INIT_CYCLES
#: per fault bit: the range (low, high) its checked value must stay in. Stale counts at
#: most STALE_LIMIT_CYCLES, the latched inputs in their plausible ranges (qformats.INPUTS),
#: the changes of angle, length and load since the previous cycle at most their *_JUMP
_ALLOWED: Final = {
    **{f"{frame}_stale": (0, STALE_LIMIT_CYCLES) for frame in ("lever", "angle", "strain", "gyro", "length_load")},
    **{f"{name}_range": (QFORMATS[name].minimum, QFORMATS[name].maximum)
       for name in ("lever", "angle", "strain", "gyro", "length", "load")},
    "angle_jump": (-ANGLE_JUMP_MDEG, ANGLE_JUMP_MDEG), "length_jump": (-LENGTH_JUMP_MM, LENGTH_JUMP_MM),
    "load_jump": (-LOAD_JUMP_RAW, LOAD_JUMP_RAW),
}
#: (low, high, bit) in FAULT_BITS order (as scalars: compared faster than a dict look-up)
_LIMITS: Final[tuple[tuple[int, int, int], ...]] = tuple((_ALLOWED[name][0], _ALLOWED[name][1], bit)
                                                         for name, bit in FAULT_BITS.items())
_N_FAULT_BITS: Final = len(_LIMITS)


def fault_causes(st: SatCounter, s: State) -> int:
    """Fault bits of this cycle's latched inputs (stale, out of range, jumping): the
    bit of each checked value outside its range (``_LIMITS``, FAULT_BITS order)."""
    checked = (s.lever_stale, s.angle_stale, s.strain_stale, s.gyro_stale, s.length_load_stale,
               s.lever, s.angle, s.strain, s.gyro, s.length, s.load,
               sub_sat(st, s.angle, s.prev_angle, 32), sub_sat(st, s.length, s.prev_length, 32),
               sub_sat(st, s.load, s.prev_load, 32))
    causes = 0
    for k in range(_N_FAULT_BITS):
        low, high, bit = _LIMITS[k]
        value = checked[k]
        if value < low or value > high:
            causes |= bit
    return causes


def advance(s: State, causes: int) -> None:
    """Transition of ``s.mode`` at the end of a cycle; sets ``fault_code``,
    ``valid_cycles`` and the ``pending`` restarts of the next cycle."""
    if causes:
        s.valid_cycles = 0
    elif s.valid_cycles < _VALID_CAP:
        s.valid_cycles += 1
    mode = s.mode
    if mode == INIT:
        if causes:
            s.pending = RESTART_ESTIMATORS
        elif s.valid_cycles >= INIT_CYCLES:
            s.mode = STANDBY
    elif mode == FAULT:
        s.fault_code |= causes
        if causes:
            s.pending = RESTART_ESTIMATORS
        elif s.valid_cycles >= RECOVERY_CYCLES and not s.deadman and s.valve == 0:
            s.mode = STANDBY
            s.fault_code = 0
    elif causes:
        s.mode = FAULT
        s.fault_code = causes
        s.pending = RESTART_ESTIMATORS
    elif mode == STANDBY:
        if s.deadman:
            s.mode = ACTIVE
            s.pending = RESET_REFERENCE
    elif not s.deadman:
        s.mode = STANDBY
