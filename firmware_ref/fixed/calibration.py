"""The calibration of the fixed-point cycle: every value it takes from generated tables.

Real ECUs keep their calibration data (an A2L map) apart from the code; so does the
cycle: :class:`Calibration` holds the gain-schedule nodes, the k_A and cruise tables, the
axes, the trajectory windows and every scalar constant of a tables module (the names and
order of ``firmware_ref/generated/fixed_schedule.py``, as ``tools/tables/fixed.py``
builds it), plus the values derived from them. A state (``cycle.initial_state``) keeps
the calibration it was started with, and every cycle reads its table values from it.

:data:`DEFAULT` is the committed tables' calibration, used unless told otherwise.
Tables built from another plant parameter file (``tools.tables.fixed.build`` of
``tools.tables.design.build``) give another: ``Calibration.from_tables(module)``.
Shift counts that follow from the Q formats alone stay constants of ``cycle.py``.
Units: the raw bus integers and the Q formats of ``qformats.py`` (angles in mdeg).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Final

from firmware_ref.fixed.ops import INT32_MAX
from firmware_ref.fixed.qformats import ANGLE_Q, COEFFICIENTS, CONSTANTS, NODE_COEFFICIENTS, QFORMATS, RING_SIZE, \
    QFormat, fraction
from firmware_ref.generated import fixed_schedule

__all__ = ["Calibration", "DEFAULT"]

#: the observer variants, in the order of the nodes' first index (cycle.OBSERVER_*)
OBSERVERS: Final = ("mimo", "paper")
_REBUILD: Final = "build the tables again with `ladder tables generate` (tools/tables/fixed.py)"

Nodes = tuple[tuple[tuple[tuple[int, ...], ...], ...], ...]


@dataclass(frozen=True, slots=True)
class Calibration:
    """The cycle's table values (build it with :meth:`from_tables`, which checks them).

    Scalar constants: raw integers in the Q formats of qformats.CONSTANTS, named alike.
    Axes: (origin, shift, points) split into ``*_origin`` (raw bus unit), ``*_shift``
    (log2 of the breakpoint step) and ``*_points``. ``n1``..``n3``: the trajectory
    windows (cycles). ``window_lo``/``window_hi``: the committed angle window (Q8 mdeg).
    """

    source: str  # the tables module's name
    nodes: Nodes = field(repr=False)  # [observer][length index][load index][NODE_COEFFICIENTS]
    ka: tuple[int, ...] = field(repr=False)
    cruise: tuple[int, ...] = field(repr=False)
    length_origin: int
    length_shift: int
    length_points: int
    load_origin: int
    load_shift: int
    load_points: int
    angle_origin: int
    angle_shift: int
    angle_points: int
    n1: int
    n2: int
    n3: int
    lever_full: int
    window_lo: int
    window_hi: int
    # scalar constants (qformats.CONSTANTS)
    gain_phi: int
    gain_dphi: int
    one_minus_decay: int
    accel_per_rate: int
    coupling: int
    ts_minus_coupling: int
    vel_scale: int
    acc_scale: int
    jerk_scale: int
    snap_scale: int
    pos_divisor: int
    steps_per_angle: int
    ff_vel: int
    ff_acc: int
    ff_jerk: int
    ff_snap: int
    ff_jerk_snap: int
    ff_damping_acc: int
    ff_damping_jerk: int
    ff_damping_snap: int
    half_ts: int
    tau_mdeg: int
    max_rate: int
    limit_numerator: int
    off_rate_per_step: int
    off_ramp: int
    cycles_per_s: int
    adapt_forgetting: int
    adapt_prior: int
    adapt_threshold: int
    adapt_reset_fraction: int
    strain_gain_min: int
    strain_gain_max: int
    # derived in from_tables: the grid's last breakpoints (raw), the angle axis in Q8 mdeg,
    # idle commands until the reference is exactly at rest, negated limits
    length_last: int
    load_last: int
    angle_origin_q8: int
    angle_shift_q8: int
    at_rest_cycles: int
    lever_full_neg: int
    max_rate_neg: int
    off_ramp_neg: int

    @classmethod
    def from_tables(cls, tables: ModuleType) -> Calibration:
        """The calibration of a tables module (names of fixed_schedule.py). Raises
        ValueError naming the table when the module does not match qformats.py or does
        not fit the cycle's state words."""
        source = tables.__name__
        _check(source, _value(tables, "COEFFICIENTS") == NODE_COEFFICIENTS
               and _value(tables, "FRACTION_LENGTHS") == tuple(fraction(name) for name in NODE_COEFFICIENTS)
               and _value(tables, "OBSERVERS") == OBSERVERS,
               "COEFFICIENTS, FRACTION_LENGTHS or OBSERVERS differ from firmware_ref/fixed/qformats.py")
        length_origin, length_shift, length_points = _ints(tables, "LENGTH_AXIS", 3)
        load_origin, load_shift, load_points = _ints(tables, "LOAD_AXIS", 3)
        angle_origin, angle_shift, angle_points = _ints(tables, "ANGLE_AXIS", 3)
        n1, n2, n3 = _ints(tables, "WINDOWS", 3)
        (lever_full,) = _ints(tables, "LEVER_FULL", 1)
        constants: dict[str, Any] = {entry.name: _constant(tables, entry) for entry in CONSTANTS}
        window_lo, window_hi = constants.pop("angle_window")
        strain_gain_min, strain_gain_max = constants.pop("strain_gain_range")
        _check(source, len(constants["ka"]) == len(constants["cruise"]) == angle_points,  # interp_table: axis = table
               "KA and CRUISE must have one entry per ANGLE_AXIS point")
        nodes: Nodes = _value(tables, "NODES")
        _check_nodes(source, nodes, length_points, load_points)
        at_rest_cycles = n1 + n2 + n3 + 1
        # the reference's limits (velocity V, acceleration V/T1, jerk 2 V/(T1 T2), snap
        # 4 V/(T1 T2 T3)) as counts must fit the declared state ranges
        _check(source, 6 * lever_full * n1 * n2 * n3 <= QFORMATS["vel"].maximum
               and 2 * lever_full * n2 * n3 <= QFORMATS["accel"].maximum
               and 2 * lever_full * n3 <= QFORMATS["jerk"].maximum
               and at_rest_cycles <= min(QFORMATS["idle_cycles"].maximum, RING_SIZE),
               f"the trajectory windows {(n1, n2, n3)} give reference counts beyond the state words of "
               "qformats.py; choose shorter windows")
        _check(source, lever_full * constants["off_rate_per_step"] <= INT32_MAX,
               "law off: LEVER_FULL times OFF_RATE_PER_STEP leaves int32 (an operand of the next mac)")
        return cls(
            source=source, nodes=nodes, length_origin=length_origin, length_shift=length_shift,
            length_points=length_points, load_origin=load_origin, load_shift=load_shift, load_points=load_points,
            angle_origin=angle_origin, angle_shift=angle_shift, angle_points=angle_points,
            n1=n1, n2=n2, n3=n3, lever_full=lever_full, window_lo=window_lo, window_hi=window_hi,
            strain_gain_min=strain_gain_min, strain_gain_max=strain_gain_max, **constants,
            length_last=length_origin + ((length_points - 1) << length_shift),
            load_last=load_origin + ((load_points - 1) << load_shift),
            angle_origin_q8=angle_origin << ANGLE_Q, angle_shift_q8=angle_shift + ANGLE_Q,
            at_rest_cycles=at_rest_cycles, lever_full_neg=-lever_full,
            max_rate_neg=-constants["max_rate"], off_ramp_neg=-constants["off_ramp"],
        )


def _check(source: str, condition: bool, problem: str) -> None:
    if not condition:
        raise ValueError(f"fixed-point calibration from {source}: {problem}; {_REBUILD}")


def _value(tables: ModuleType, name: str) -> Any:
    """The table ``name`` of ``tables``; ValueError when it is missing."""
    value = getattr(tables, name, None)
    _check(tables.__name__, value is not None, f"the table {name} is missing")
    return value


def _ints(tables: ModuleType, name: str, count: int) -> tuple[int, ...]:
    """The table ``name``: a tuple of ``count`` ints (``count`` 1: an int, as a 1-tuple)."""
    value = _value(tables, name)
    items = value if isinstance(value, tuple) else (value,)
    _check(tables.__name__, len(items) == count and all(isinstance(item, int) for item in items),
           f"{name} must be {count} integer(s)")
    return tuple(items)


def _fits(entry: QFormat, value: object) -> bool:
    """Whether ``value`` is an int inside the word of ``entry``."""
    low, high = entry.word_range
    return isinstance(value, int) and low <= value <= high


def _constant(tables: ModuleType, entry: QFormat) -> int | tuple[int, ...]:
    """The constant ``entry`` (upper-case name) of ``tables``: an int, or a tuple of
    ``entry.count`` ints, each inside its word; ValueError otherwise."""
    name = entry.name.upper()
    value = _value(tables, name)
    items = value if entry.count > 1 and isinstance(value, tuple) else (value,)
    _check(tables.__name__, len(items) == entry.count and all(_fits(entry, item) for item in items),
           f"{name} must be {entry.count} {entry.type_name} integer(s) (qformats.CONSTANTS)")
    return value


def _check_nodes(source: str, nodes: Nodes, length_points: int, load_points: int) -> None:
    """NODES: one table per observer of length_points x load_points cells, each holding
    the NODE_COEFFICIENTS inside their words."""
    words = COEFFICIENTS[:len(NODE_COEFFICIENTS)]
    _check(source, len(nodes) == len(OBSERVERS)
           and all(len(table) == length_points and all(len(row) == load_points for row in table) for table in nodes)
           and all(len(cell) == len(words) and all(_fits(entry, value) for entry, value in zip(words, cell))
                   for table in nodes for row in table for cell in row),
           f"NODES must hold {len(OBSERVERS)} x LENGTH_AXIS x LOAD_AXIS points of the {len(words)} "
           "NODE_COEFFICIENTS inside their words")


#: the committed tables (firmware_ref/generated/fixed_schedule.py)
DEFAULT: Final = Calibration.from_tables(fixed_schedule)
