"""Quantize the design controller's tables for the fixed-point cycle.

:func:`build` converts every coefficient of the design tables (the committed
firmware_ref/generated/design_schedule.py, or tables built from another plant parameter
file) to the fixed-point units (angles in mdeg, raw strain LSB) and quantizes it *once*
to its Q format of firmware_ref/fixed/qformats.py, rounding to nearest with ties toward
+inf (exact rational arithmetic, never Python's round): a module object of integers on
the same power-of-two breakpoint grid as the design schedule. :func:`render` writes it as
firmware_ref/generated/fixed_schedule.py (integer data only, deterministic text).

Every number written is *derived* (from the plant model through the design tables).
"""
from __future__ import annotations

import math
import types
from fractions import Fraction

from firmware_ref.design import adaptation
from firmware_ref.design.controller import OFF_RAMP_PER_S
from firmware_ref.design.observer import OBSERVER_VARIANTS
from firmware_ref.design.trajectory import LEVER_FULL_RAW, TS_S, WINDOWS
from firmware_ref.fixed import qformats
from firmware_ref.fixed.qformats import NODE_COEFFICIENTS, QFormat
from tools.errors import UserError
from tools.tables.files import GENERATED_DIR, REGENERATE, marked

OUTPUT_PATH = GENERATED_DIR / "fixed_schedule.py"
DEFAULT_SOURCE = "firmware_ref/generated/design_schedule.py"
MDEG_PER_RAD = 180_000.0 / math.pi
#: bus steps (docs/architecture.md): the design takes the strain in microstrain
STRAIN_LSB_MICROSTRAIN = 0.01

#: design value -> fixed-point unit, per node coefficient (others are unit-free or SI)
NODE_UNIT_FACTORS = {
    "kappa0": 1.0 / MDEG_PER_RAD,           # m s^2/rad -> m s^2/mdeg
    "gyro_to_rate": 1.0 / MDEG_PER_RAD,     # m/rad -> m/mdeg
    "bd0": 1.0 / MDEG_PER_RAD, "bd1": 1.0 / MDEG_PER_RAD,
    "bd2": 1.0 / MDEG_PER_RAD, "bd3": 1.0 / MDEG_PER_RAD,
    "strain_to_deflection": STRAIN_LSB_MICROSTRAIN,  # m/microstrain -> m/LSB
}


def quantize(value: float, entry: QFormat, where: str) -> int:
    """``value`` (in ``entry.unit``) as the nearest integer of ``entry``'s Q format, ties
    toward +inf, computed exactly; UserError if it does not fit the word."""
    if not math.isfinite(value):
        raise UserError(f"{where}: {entry.name} = {value!r} is not a finite number; check the design tables")
    raw = math.floor(Fraction(value) * (1 << entry.fraction_length) + Fraction(1, 2))
    if not entry.minimum <= raw <= entry.maximum:
        raise UserError(
            f"{where}: {entry.name} = {value:.6g} {entry.unit} does not fit its Q format "
            f"({entry.type_name} Q{entry.fraction_length}, at most "
            f"{entry.maximum / (1 << entry.fraction_length):.6g}); lower its fraction length in "
            "firmware_ref/fixed/qformats.py and regenerate")
    return raw


def constants(design: types.ModuleType) -> dict[str, float | tuple[float, ...]]:
    """The fixed-point cycle's scalar constants and angle tables in their Q-format units."""
    ts, tau = TS_S, design.TAU_S
    if design.TS_S != ts:
        raise UserError(f"design tables were made for Ts = {design.TS_S} s, the trajectory runs at {ts} s; "
                        "regenerate the design tables")
    max_rate = design.MAX_RATE_RAD_S * MDEG_PER_RAD  # mdeg/s
    t1, t2, t3 = (n * ts for n in WINDOWS)
    snap = max_rate / (LEVER_FULL_RAW * t1 * t2 * t3)  # mdeg/s^4 per snap count
    vel, acc, jerk, pos = snap * ts**3 / 6.0, snap * ts**2 / 2.0, snap * ts, snap * ts**4 / 24.0
    step = max_rate * ts / LEVER_FULL_RAW  # mdeg per committed step
    angle_lsb = 2.0 ** -qformats.ANGLE_Q
    decay = math.exp(-ts / tau)
    coupling = tau * (1.0 - decay)
    gain_phi, gain_dphi = design.ACTUATOR_MODEL_GAINS
    return {
        "ka": tuple(k * MDEG_PER_RAD for k in design.KA_RAD_S),
        "cruise": tuple(design.CRUISE_FRACTION),
        "gain_phi": gain_phi, "gain_dphi": gain_dphi,
        "one_minus_decay": 1.0 - decay, "accel_per_rate": (1.0 - decay) / ts,
        "coupling": coupling, "ts_minus_coupling": ts - coupling,
        "vel_scale": vel, "acc_scale": acc, "jerk_scale": jerk, "snap_scale": snap,
        "pos_divisor": angle_lsb / pos,
        "steps_per_angle": angle_lsb / step,
        "angle_window": tuple(angle * MDEG_PER_RAD for angle in design.ANGLE_WINDOW_RAD),
        "ff_vel": vel, "ff_acc": 1.5 * vel + tau * acc, "ff_jerk": 0.75 * vel + tau * acc,
        "ff_snap": vel / 8.0 + tau * acc / 4.0, "ff_jerk_snap": jerk / 2.0 + tau * snap,
        "ff_damping_acc": acc, "ff_damping_jerk": acc + tau * jerk, "ff_damping_snap": acc / 4.0 + tau * jerk / 2.0,
        "half_ts": ts / 2.0, "tau_mdeg": tau * MDEG_PER_RAD,
        "max_rate": max_rate, "limit_numerator": max_rate,
        "off_rate_per_step": max_rate / LEVER_FULL_RAW, "off_ramp": OFF_RAMP_PER_S * ts,
        "cycles_per_s": 1.0 / ts, "adapt_forgetting": adaptation.forgetting_factor(ts), "adapt_prior": adaptation.prior_weight(ts),
        "adapt_threshold": adaptation.excitation_threshold(ts), "strain_gain_range": adaptation.GAIN_RANGE,
        "adapt_reset_fraction": 1.0 / adaptation.RESET_INV_W0_SQ,
    }


def node_tables(design: types.ModuleType) -> list[list[list[list[int]]]]:
    """[observer][length index][load index] -> quantized NODE_COEFFICIENTS."""
    names = tuple(design.SHARED_COEFFICIENTS) + tuple(design.VARIANT_COEFFICIENTS)
    if set(names) != set(NODE_COEFFICIENTS) or len(names) != len(NODE_COEFFICIENTS):
        raise UserError("the design tables and firmware_ref/fixed/qformats.py name different coefficients: "
                        f"{sorted(set(names) ^ set(NODE_COEFFICIENTS))}; update the Q-format table")
    order = [names.index(name) for name in NODE_COEFFICIENTS]
    origin, shift, n_length = design.LENGTH_AXIS
    n_load = design.PAYLOAD_AXIS[2]
    tables = []
    for variant in OBSERVER_VARIANTS:
        rows = [tuple(shared) + tuple(own) for shared, own in zip(design.NODES_SHARED, design.NODES_VARIANT[variant])]
        table = []
        for i in range(n_length):
            cells = []
            for j in range(n_load):
                values = rows[i * n_load + j]
                where = f"{variant} node L = {origin + (i << shift)} mm, load index {j}"
                cells.append([quantize(values[k] * NODE_UNIT_FACTORS.get(name, 1.0), qformats.QFORMATS[name], where)
                              for name, k in zip(NODE_COEFFICIENTS, order)])
            table.append(cells)
        tables.append(table)
    return tables


#: the names the module starts with, and the comment their line carries
_HEAD_COMMENTS = {
    "LENGTH_AXIS": "", "LOAD_AXIS": "", "ANGLE_AXIS": "", "OBSERVERS": "",
    "WINDOWS": "trajectory moving averages, cycles", "LEVER_FULL": "raw command steps per full lever",
    "COEFFICIENTS": "", "FRACTION_LENGTHS": "",
}


def build(design: types.ModuleType, source_label: str) -> types.ModuleType:
    """The fixed-point tables of the design tables ``design`` (read from ``source_label``)
    as a module object: the names and order of firmware_ref/generated/fixed_schedule.py."""
    module = types.ModuleType("fixed_schedule", "\n".join([
        f"Fixed-point coefficient tables (tools/tables/fixed.py): regenerate them with `{REGENERATE}`",
        "after the design tables change.",
        "",
        f"Source: the design schedule ({source_label}), quantized once to the Q formats of",
        "firmware_ref/fixed/qformats.py (nearest, ties toward +inf). Provenance: every value",
        "is *derived* from the plant model, not measured. Axes: (origin_raw, shift, count) on",
        "the raw bus integers (length mm, load 0.1 kg, angle mdeg). NODES[observer][length",
        "index][load index] holds the COEFFICIENTS in order.",
    ]))
    vars(module).update(
        LENGTH_AXIS=tuple(design.LENGTH_AXIS), LOAD_AXIS=tuple(design.PAYLOAD_AXIS),
        ANGLE_AXIS=tuple(design.ANGLE_AXIS), OBSERVERS=tuple(OBSERVER_VARIANTS), WINDOWS=tuple(WINDOWS),
        LEVER_FULL=LEVER_FULL_RAW, COEFFICIENTS=tuple(NODE_COEFFICIENTS),
        FRACTION_LENGTHS=tuple(qformats.fraction(name) for name in NODE_COEFFICIENTS),
    )
    for name, value in constants(design).items():
        entry = qformats.QFORMATS[name]
        if isinstance(value, tuple):
            if len(value) != entry.count:
                raise UserError(f"design tables: {name} has {len(value)} entries, the Q-format table "
                                f"declares {entry.count}; update firmware_ref/fixed/qformats.py")
            setattr(module, name.upper(), tuple(quantize(v, entry, "constants") for v in value))
        else:
            setattr(module, name.upper(), quantize(value, entry, "constants"))
    module.NODES = tuple(tuple(tuple(tuple(cell) for cell in cells) for cells in table)
                         for table in node_tables(design))
    return module


def render(tables: types.ModuleType) -> str:
    """The text of firmware_ref/generated/fixed_schedule.py holding the fixed-point ``tables``."""
    lines = [marked("#"), f'"""{tables.__doc__}"""', ""]
    for name, comment in _HEAD_COMMENTS.items():
        lines.append(f"{name} = {getattr(tables, name)!r}" + (f"  # {comment}" if comment else ""))
    for name, value in vars(tables).items():
        if name.isupper() and name not in _HEAD_COMMENTS and name != "NODES":
            entry = qformats.QFORMATS[name.lower()]
            annotation = ": tuple[int, ...]" if isinstance(value, tuple) else ""  # not the literal's type (mypyc)
            lines.append(f"{name}{annotation} = {value!r}  # {entry.type_name} Q{entry.fraction_length} {entry.unit}")
    lines.append("NODES: tuple[tuple[tuple[tuple[int, ...], ...], ...], ...] = (  # [observer][length][load][coefficient]")
    origin, shift, _ = tables.LENGTH_AXIS
    for variant, table in zip(tables.OBSERVERS, tables.NODES):
        lines.append(f"    (  # {variant}")
        for i, cells in enumerate(table):
            lines.append(f"        (  # L = {origin + (i << shift)} mm")
            lines += [f"            {cell!r}," for cell in cells]
            lines.append("        ),")
        lines.append("    ),")
    lines += [")", ""]
    return "\n".join(lines)
