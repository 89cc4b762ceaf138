"""Quantize the design controller's tables for the fixed-point cycle.

`python -m tools.fixed_tables generate` reads the design schedule
(firmware_ref/generated/design_schedule.py, or one generated in memory from another
plant parameter file with ``--params``), converts every coefficient to the fixed-point
units (angles in mdeg, raw strain LSB) and quantizes it *once* to its Q format of
firmware_ref/fixed/qformats.py, rounding to nearest with ties toward +inf (exact
rational arithmetic, never Python's round). It writes
firmware_ref/generated/fixed_schedule.py: integer data only, deterministic text, on
the same power-of-two breakpoint grid as the design schedule. ``check`` fails (exit
1) when the committed file differs from a regeneration; ``doc`` prints the Q-format
table of docs/fixed_point.md.

Every number written is *derived* (from the plant model through the design tables).
"""
from __future__ import annotations

import argparse
import math
import sys
import types
from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path

from firmware_ref.design.controller import OFF_RAMP_PER_S
from firmware_ref.design.observer import OBSERVER_VARIANTS
from firmware_ref.design.trajectory import LEVER_FULL_RAW, TS_S, WINDOWS
from firmware_ref.fixed import qformats
from firmware_ref.fixed.qformats import NODE_COEFFICIENTS, QFormat
from tools.errors import UserError, user_facing
from tools.generated import write_or_check

OUTPUT_PATH = Path(__file__).resolve().parent.parent / "firmware_ref" / "generated" / "fixed_schedule.py"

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


def design_module(params_path: Path | None) -> types.ModuleType:
    """The design schedule module: the committed one, or one rendered from ``params_path``."""
    if params_path is None:
        from firmware_ref.generated import design_schedule
        return design_schedule
    from plant_emulator.config import ConfigError
    from plant_emulator.params import load_params
    from tools import tables

    try:
        params = load_params(params_path)
    except ConfigError as error:
        raise UserError(str(error)) from None
    return tables.load(tables.render(params, params_path.name), f"design_schedule_from_{params_path.stem}")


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
        "half_ts": ts / 2.0, "tau_mdeg": tau * MDEG_PER_RAD,
        "max_rate": max_rate, "limit_numerator": max_rate,
        "off_rate_per_step": max_rate / LEVER_FULL_RAW, "off_ramp": OFF_RAMP_PER_S * ts,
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


def render(design: types.ModuleType, source_label: str) -> str:
    """The text of firmware_ref/generated/fixed_schedule.py."""
    values = constants(design)
    scalars = []
    for name, value in values.items():
        entry = qformats.QFORMATS[name]
        if isinstance(value, tuple):
            if len(value) != entry.count:
                raise UserError(f"design tables: {name} has {len(value)} entries, the Q-format table "
                                f"declares {entry.count}; update firmware_ref/fixed/qformats.py")
            text = _ints(quantize(v, entry, "constants") for v in value)
        else:
            text = str(quantize(value, entry, "constants"))
        annotation = ": tuple[int, ...]" if isinstance(value, tuple) else ""  # not the literal's type (mypyc)
        scalars.append(f"{name.upper()}{annotation} = {text}  # {entry.type_name} Q{entry.fraction_length} {entry.unit}")
    lines = [
        '"""Fixed-point coefficient tables. GENERATED by `python -m tools.fixed_tables generate`:',
        "do not edit; regenerate after the design tables change.",
        "",
        f"Source: the design schedule ({source_label}), quantized once to the Q formats of",
        "firmware_ref/fixed/qformats.py (nearest, ties toward +inf). Provenance: every value",
        "is *derived* from the plant model, not measured. Axes: (origin_raw, shift, count) on",
        "the raw bus integers (length mm, load 0.1 kg, angle mdeg). NODES[observer][length",
        'index][load index] holds the COEFFICIENTS in order."""',
        "",
        f"LENGTH_AXIS = {tuple(design.LENGTH_AXIS)!r}",
        f"LOAD_AXIS = {tuple(design.PAYLOAD_AXIS)!r}",
        f"ANGLE_AXIS = {tuple(design.ANGLE_AXIS)!r}",
        f"OBSERVERS = {OBSERVER_VARIANTS!r}",
        f"WINDOWS = {tuple(WINDOWS)!r}  # trajectory moving averages, cycles",
        f"LEVER_FULL = {LEVER_FULL_RAW}  # raw command steps per full lever",
        f"COEFFICIENTS = {NODE_COEFFICIENTS!r}",
        f"FRACTION_LENGTHS = {_ints(qformats.fraction(name) for name in NODE_COEFFICIENTS)}",
        *scalars,
        "NODES: tuple[tuple[tuple[tuple[int, ...], ...], ...], ...] = (  # [observer][length][load][coefficient]",
    ]
    origin, shift, _ = design.LENGTH_AXIS
    for variant, table in zip(OBSERVER_VARIANTS, node_tables(design)):
        lines.append(f"    (  # {variant}")
        for i, cells in enumerate(table):
            lines.append(f"        (  # L = {origin + (i << shift)} mm")
            lines += [f"            {_ints(cell)}," for cell in cells]
            lines.append("        ),")
        lines.append("    ),")
    lines += [")", ""]
    return "\n".join(lines)


def render_doc_table() -> str:
    """The Markdown Q-format table of docs/fixed_point.md: every entry once, in group
    order; the states holding the interpolated coefficients in one row."""
    lines = ["| name | group | word | Q | range | unit | meaning |", "|---|---|---|---|---|---|---|"]
    shown, cached = set(), {f"sched_{entry.name}" for entry in qformats.COEFFICIENTS}
    for table in qformats.TABLES:
        for entry in table:
            if entry.name in shown or entry.name in cached:
                continue
            shown.add(entry.name)
            word = entry.type_name + (f"[{entry.count}]" if entry.count > 1 else "")
            lines.append(f"| `{entry.name}` | {entry.group} | {word} | {entry.fraction_length} | "
                         f"{_physical(entry.minimum, entry)} .. {_physical(entry.maximum, entry)} | "
                         f"{entry.unit} | {entry.description} |")
        if table is qformats.STATES:
            lines.append("| `sched_<coefficient>` | state | as the coefficient | | | | the interpolated "
                         "coefficients of the last schedule update (cycle.State.coef) |")
    return "\n".join(lines)


def _physical(raw: int, entry: QFormat) -> str:
    value = Fraction(raw, 1 << entry.fraction_length)
    if value.denominator == 1:
        return str(value.numerator)
    return f"{float(value):.6f}" if abs(value) >= 1000 else f"{float(value):.6g}"


def _ints(values: Iterable[int]) -> str:
    items = [str(v) for v in values]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("generate", "check", "doc"),
                        help="generate: write the tables; check: fail if the committed tables are stale; "
                             "doc: print the Q-format table (Markdown)")
    parser.add_argument("--params", type=Path, default=None,
                        help="plant parameter file to build the design tables from (default: the committed "
                             "design tables)")
    parser.add_argument("--output", type=Path, default=OUTPUT_PATH, help="generated module to write or check")


def main(args: argparse.Namespace) -> int:
    if args.action == "doc":
        print(render_doc_table())
        return 0
    label = args.params.name if args.params else DEFAULT_SOURCE
    return write_or_check(args.output, render(design_module(args.params), label), args.action,
                          "python -m tools.fixed_tables generate")


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(prog="python -m tools.fixed_tables", description=__doc__)
    add_arguments(_parser)
    try:
        sys.exit(main(_parser.parse_args()))
    except Exception as _error:  # noqa: BLE001 - only user-facing errors are caught
        _reported = user_facing(_error)
        if _reported is None:
            raise
        print(f"fixed_tables: error: {_reported[0]}", file=sys.stderr)
        sys.exit(_reported[1])
