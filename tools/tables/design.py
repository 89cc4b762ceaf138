"""Generate the design controller's coefficient tables from the plant model.

`ladder tables generate` evaluates the beam model (plant_emulator) at every
breakpoint of the gain schedule, runs the pure design functions of
firmware_ref.design on the modal numbers and writes
firmware_ref/generated/design_schedule.py (deterministic text, committed). The floats
of a regeneration differ between machines in their last digits (LAPACK), so the
design file is compared numerically (:func:`compare`): same names, shapes, axes and
header, floats within RELATIVE_TOLERANCE. Within it, `generate` keeps the committed
file and `check` passes (exit 0); beyond it `generate` writes the file and `check`
fails (exit 1). With the default output, the fixed-point tables
(firmware_ref/generated/fixed_schedule.py, tools/fixed_tables.py) and the C twin's
header (firmware_ref/c/ladder_tables.h, tools/fixed_tables_c.py) follow in the same
call, quantized from the design file as `generate` leaves it (the committed one when
kept), and are compared exactly: their integers never depend on the machine. Every
number in the tables is *derived* from the plant parameter file.
"""
from __future__ import annotations

import argparse
import ast
import math
import types
from collections.abc import Iterator
from pathlib import Path

from can_io.files import check_output_location
from firmware_ref.design import schedule as design
from firmware_ref.design.observer import OBSERVER_VARIANTS, actuator_model_gains
from firmware_ref.design.trajectory import TS_S
from plant_emulator.beam import modal_set
from plant_emulator.config import ConfigError
from plant_emulator.params import DEFAULT_PARAMS_PATH, PlantParams, load_params
from tools.argtypes import existing_file
from tools.errors import UserError
from tools.generated import read_committed, write, write_or_check

OUTPUT_PATH = Path(__file__).resolve().parent.parent / "firmware_ref" / "generated" / "design_schedule.py"
_DIGITS = 12  # significant digits written
_REGENERATE = "ladder tables generate"
#: design floats of a regeneration that match the committed file (derived): the values
#: move between machines by up to 4e-8 (the committed k3 came from a bounded optimizer,
#: now a closed form; LAPACK eigenvalues; a flipped 12th digit); 1e-6 of a coefficient
#: is far below the model's accuracy, and a real model change moves them far more
RELATIVE_TOLERANCE = 1e-6
#: floor of the magnitude a difference is relative to (derived): entries that are zero
#: in exact arithmetic hold rounding noise of 1e-16 (paper m01, m11); the smallest real
#: value is 3e-7 (bd2)
MAGNITUDE_FLOOR = 1e-8


def schedule_axes(params: PlantParams) -> tuple[design.Axis, design.Axis, design.Axis]:
    """(length in mm, payload in 0.1 kg, angle in 0.001 deg) axes covering the plant's ranges."""
    beam, actuator = params.beam, params.actuator

    def covering(low_raw: float, high_raw: float, shift: int, snap_origin: bool) -> design.Axis:
        spacing = 1 << shift
        origin = math.floor(low_raw / spacing) * spacing if snap_origin else math.floor(low_raw)
        return design.Axis(origin, shift, math.ceil((high_raw - origin) / spacing) + 1)

    return (
        covering(beam.length_min_m * 1000.0, beam.length_max_m * 1000.0, design.LENGTH_SHIFT, False),
        covering(0.0, beam.payload_max_kg * 10.0, design.PAYLOAD_SHIFT, True),
        covering(actuator.end_stop_min_deg * 1000.0, actuator.end_stop_max_deg * 1000.0, design.ANGLE_SHIFT, True),
    )


def node_inputs(params: PlantParams, length_m: float, payload_kg: float) -> design.NodeInputs:
    """The beam model's two modes at one node, as the design functions take them."""
    modes = modal_set(params.beam, length_m, params.beam.cage_mass_kg + payload_kg, 2)

    def pair(array) -> tuple[float, float]:
        return float(array[0]), float(array[1])

    return design.NodeInputs(
        omega=pair(modes.omega), damping=pair(params.damping.ratios), kappa=pair(modes.kappa),
        psi=pair(modes.psi), sigma=pair(modes.sigma),
    )


def render(params: PlantParams, params_label: str) -> str:
    """The generated module's text."""
    length_axis, payload_axis, angle_axis = schedule_axes(params)
    actuator = params.actuator
    tau = actuator.tau_s
    strain_per_moment = params.sensors.strain_per_moment_microstrain_per_Nm
    shared_rows, variant_rows = [], {variant: [] for variant in OBSERVER_VARIANTS}
    for i in range(length_axis.count):
        for j in range(payload_axis.count):
            values = design.design_node(
                node_inputs(params, length_axis.node_raw(i) / 1000.0, payload_axis.node_raw(j) / 10.0),
                tau, strain_per_moment, TS_S,
            )
            shared_rows.append([values[name] for name in design.SHARED_COEFFICIENTS])
            for variant in OBSERVER_VARIANTS:
                variant_rows[variant].append([values[f"{variant}.{name}"] for name in design.VARIANT_COEFFICIENTS])
    angles = [math.radians(angle_axis.node_raw(k) / 1000.0) for k in range(angle_axis.count)]
    ka = [actuator.gain_rad_s(angle) for angle in angles]
    cruise = [design.cruise_fraction(gain, actuator.max_rate_rad_s) for gain in ka]
    window = design.angle_window_rad(actuator.end_stop_min_deg, actuator.end_stop_max_deg)

    lines = [
        '"""Design controller coefficient tables. GENERATED by `ladder tables generate`',
        "(tools/tables.py): do not edit; regenerate after changing the plant parameters.",
        "",
        "Provenance: every value is *derived* from the plant model (beam model, actuator",
        f"kinematics) of {params_label}, not measured.",
        "Axes: (origin_raw, shift, count); nodes ``origin + i * 2**shift``. Rows: length-major,",
        "payload-minor; columns in the order of the *_COEFFICIENTS names (see",
        'firmware_ref/design/schedule.py for their units)."""',
        "",
        f"TS_S = {_number(TS_S)}",
        f"TAU_S = {_number(tau)}",
        f"MAX_RATE_RAD_S = {_number(actuator.max_rate_rad_s)}",
        f"ANGLE_WINDOW_RAD = {_row(window)}",
        f"ACTUATOR_MODEL_GAINS = {_row(actuator_model_gains(tau, TS_S, design.ACTUATOR_MODEL_POLES_RAD_S))}",
        f"LENGTH_AXIS = {_axis(length_axis)}  # raw mm",
        f"PAYLOAD_AXIS = {_axis(payload_axis)}  # raw 0.1 kg",
        f"ANGLE_AXIS = {_axis(angle_axis)}  # raw 0.001 deg",
        f"SHARED_COEFFICIENTS = {design.SHARED_COEFFICIENTS!r}",
        f"VARIANT_COEFFICIENTS = {design.VARIANT_COEFFICIENTS!r}",
        f"KA_RAD_S = {_row(ka)}",
        f"CRUISE_FRACTION = {_row(cruise)}",
        "NODES_SHARED = (",
        *(f"    {_row(row)}," for row in shared_rows),
        ")",
        "NODES_VARIANT = {",
    ]
    for variant in OBSERVER_VARIANTS:
        lines += [f"    {variant!r}: (", *(f"        {_row(row)}," for row in variant_rows[variant]), "    ),"]
    lines += ["}", ""]
    return "\n".join(lines)


def _number(value: float) -> str:
    text = repr(float(f"{value:.{_DIGITS}g}"))
    return "0.0" if text == "-0.0" else text


def _row(values) -> str:
    return "(" + ", ".join(_number(v) for v in values) + ("," if len(values) == 1 else "") + ")"


def _axis(axis: design.Axis) -> str:
    return f"({axis.origin_raw}, {axis.shift}, {axis.count})"


def relative_difference(a: float, b: float) -> float:
    """|a - b| over the larger magnitude, floored at MAGNITUDE_FLOOR; inf if either is not finite."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b), MAGNITUDE_FLOOR)


def compare(committed: types.ModuleType, fresh: types.ModuleType) -> tuple[float, str]:
    """(largest relative difference of the floats, where) between two design table
    modules; inf where the names, a shape, an axis, another non-float value or the
    header (provenance) differ."""
    tables = [{name: value for name, value in vars(module).items() if name.isupper() or name == "__doc__"}
              for module in (committed, fresh)]
    if tables[0].keys() != tables[1].keys():
        return math.inf, "the names " + ", ".join(sorted(tables[0].keys() ^ tables[1].keys()))
    return max((item for name, value in tables[1].items() for item in _differences(tables[0][name], value, name)),
               key=lambda item: item[0])


def _differences(committed: object, fresh: object, where: str) -> Iterator[tuple[float, str]]:
    """(relative difference, where) of every float in ``fresh``; inf where the structure
    or a non-float value differs."""
    if isinstance(committed, float) and isinstance(fresh, float):
        yield relative_difference(committed, fresh), where
    elif isinstance(committed, tuple) and isinstance(fresh, tuple) and len(committed) == len(fresh):
        for index, (old, new) in enumerate(zip(committed, fresh)):
            yield from _differences(old, new, f"{where}[{index}]")
    elif isinstance(committed, dict) and isinstance(fresh, dict) and committed.keys() == fresh.keys():
        for key, new in fresh.items():
            yield from _differences(committed[key], new, f"{where}[{key!r}]")
    elif type(committed) is not type(fresh) or committed != fresh:
        yield math.inf, where


def load(source: str, name: str) -> types.ModuleType:
    """A generated table module built from its text (a docstring, then assignments of
    literals); SyntaxError, ValueError or TypeError if the text is not one."""
    tree = ast.parse(source)
    module = types.ModuleType(name, ast.get_docstring(tree, clean=False))
    for statement in tree.body[module.__doc__ is not None:]:
        if isinstance(statement, ast.Assign) and len(statement.targets) == 1:
            target, value = statement.targets[0], statement.value
        elif isinstance(statement, ast.AnnAssign) and statement.value is not None:
            target, value = statement.target, statement.value
        else:
            raise ValueError(f"line {statement.lineno} is not an assignment")
        if not isinstance(target, ast.Name):
            raise ValueError(f"line {statement.lineno} does not assign a name")
        setattr(module, target.id, ast.literal_eval(value))
    return module


def _design_file(output: Path, text: str, action: str) -> tuple[int, str]:
    """Check or generate the design file ``output`` against the regenerated ``text``
    (module doc): (exit code, the design text the file holds after `generate`)."""
    committed = read_committed(output, action, _REGENERATE)
    relative, detail = _difference(committed, text)
    if committed is not None and relative <= RELATIVE_TOLERANCE:
        print(f"{output}: up to date ({detail})" if action == "check"
              else f"{output}: kept, the regenerated values match it ({detail})")
        return 0, committed
    if action == "check":
        print(f"{output}: stale ({detail}); run `{_REGENERATE}`")
        return 1, text
    write(output, text)
    print(f"wrote {output} ({detail})")
    return 0, text


def _difference(committed: str | None, text: str) -> tuple[float, str]:
    """(largest relative difference, a description of it) of the regenerated design text
    ``text`` against the committed one."""
    if committed is None:
        return math.inf, "no readable file"
    try:
        relative, where = compare(load(committed, "committed"), load(text, "regenerated"))
    except (SyntaxError, ValueError, TypeError) as error:
        return math.inf, f"not a table module: {error}"
    if relative == math.inf:
        return relative, f"{where} differs"
    return relative, f"largest relative difference {relative:.1e} at {where}, tolerance {RELATIVE_TOLERANCE:.0e}"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("generate", "check"),
                        help="generate: write the tables; check: fail if the committed tables are stale")
    parser.add_argument("--params", type=existing_file, default=None,
                        help=f"plant parameter file (default: {DEFAULT_PARAMS_PATH.name})")
    parser.add_argument("--output", type=Path, default=OUTPUT_PATH, help="generated module to write or check")


def main(args: argparse.Namespace) -> int:
    if args.action == "generate":
        check_output_location(args.output, "--output")
    try:
        params = load_params(args.params)
    except ConfigError as error:
        raise UserError(str(error)) from None
    result, design_text = _design_file(args.output, render(params, (args.params or DEFAULT_PARAMS_PATH).name),
                                       args.action)
    results = [result]
    if args.output == OUTPUT_PATH:  # the committed tables: the fixed-point ones and the C header follow them
        from tools import fixed_tables, fixed_tables_c

        fixed_text = fixed_tables.render(load(design_text, "design_schedule"), fixed_tables.DEFAULT_SOURCE)
        results.append(write_or_check(fixed_tables.OUTPUT_PATH, fixed_text, args.action, _REGENERATE))
        results.append(write_or_check(fixed_tables_c.OUTPUT_PATH,
                                      fixed_tables_c.render(load(fixed_text, "fixed_schedule")), args.action,
                                      _REGENERATE, encoding="ascii"))
    return max(results)
