"""The design controller's coefficient tables, from the plant model.

:func:`build` evaluates the beam model (plant_emulator) at every breakpoint of the gain
schedule and runs the pure design functions of firmware_ref.design on the modal numbers:
a module object holding the tables, each float rounded to 12 significant digits;
:func:`render` writes it as firmware_ref/generated/design_schedule.py (deterministic
text, committed). The floats of a regeneration differ between machines in their last
digits (LAPACK), so the design file is compared numerically (:func:`compare`): same
names, shapes, axes and header, floats within RELATIVE_TOLERANCE. Within it,
:func:`write_or_keep` keeps the committed file for `generate` and passes `check`
(exit 0); beyond it `generate` writes the file and `check` fails (exit 1). Every number
in the tables is *derived* from the plant parameter file.
"""
from __future__ import annotations

import math
import types
from collections.abc import Iterable, Iterator
from pathlib import Path

from firmware_ref.design import schedule as design
from firmware_ref.design.observer import OBSERVER_VARIANTS, actuator_model_gains
from firmware_ref.design.trajectory import TS_S
from plant_emulator.beam import modal_set
from plant_emulator.params import PlantParams
from tools.tables.files import GENERATED_DIR, REGENERATE, marked, read_committed, write
from tools.tables.loader import NotAModule, load

OUTPUT_PATH = GENERATED_DIR / "design_schedule.py"
_DIGITS = 12  # significant digits written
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


def build(params: PlantParams, params_label: str) -> types.ModuleType:
    """The design tables of ``params`` (read from the file named ``params_label``) as a
    module object, the one firmware_ref.design.schedule.Schedule takes."""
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
            shared_rows.append(_rounded(values[name] for name in design.SHARED_COEFFICIENTS))
            for variant in OBSERVER_VARIANTS:
                variant_rows[variant].append(_rounded(values[f"{variant}.{name}"]
                                                      for name in design.VARIANT_COEFFICIENTS))
    angles = [math.radians(angle_axis.node_raw(k) / 1000.0) for k in range(angle_axis.count)]
    ka = [actuator.gain_rad_s(angle) for angle in angles]
    module = types.ModuleType(f"design_schedule_from_{params_label}", "\n".join([
        "Design controller coefficient tables (tools/tables/design.py): regenerate them with",
        f"`{REGENERATE}` after changing the plant parameters.",
        "",
        "Provenance: every value is *derived* from the plant model (beam model, actuator",
        f"kinematics) of {params_label}, not measured.",
        "Axes: (origin_raw, shift, count); nodes ``origin + i * 2**shift``. Rows: length-major,",
        "payload-minor; columns in the order of the *_COEFFICIENTS names (see",
        "firmware_ref/design/schedule.py for their units).",
    ]))
    vars(module).update(
        TS_S=_number(TS_S), TAU_S=_number(tau), MAX_RATE_RAD_S=_number(actuator.max_rate_rad_s),
        ANGLE_WINDOW_RAD=_rounded(design.angle_window_rad(actuator.end_stop_min_deg, actuator.end_stop_max_deg)),
        ACTUATOR_MODEL_GAINS=_rounded(actuator_model_gains(tau, TS_S, design.ACTUATOR_MODEL_POLES_RAD_S)),
        LENGTH_AXIS=_axis(length_axis), PAYLOAD_AXIS=_axis(payload_axis), ANGLE_AXIS=_axis(angle_axis),
        SHARED_COEFFICIENTS=tuple(design.SHARED_COEFFICIENTS), VARIANT_COEFFICIENTS=tuple(design.VARIANT_COEFFICIENTS),
        KA_RAD_S=_rounded(ka),
        CRUISE_FRACTION=_rounded(design.cruise_fraction(gain, actuator.max_rate_rad_s) for gain in ka),
        NODES_SHARED=tuple(shared_rows),
        NODES_VARIANT={variant: tuple(rows) for variant, rows in variant_rows.items()},
    )
    return module


def render(tables: types.ModuleType) -> str:
    """The text of firmware_ref/generated/design_schedule.py holding the design ``tables``."""
    lines = [
        marked("#"),
        f'"""{tables.__doc__}"""',
        "",
        *(f"{name} = {value!r}" for name, value in (
            ("TS_S", tables.TS_S), ("TAU_S", tables.TAU_S), ("MAX_RATE_RAD_S", tables.MAX_RATE_RAD_S),
            ("ANGLE_WINDOW_RAD", tables.ANGLE_WINDOW_RAD), ("ACTUATOR_MODEL_GAINS", tables.ACTUATOR_MODEL_GAINS))),
        f"LENGTH_AXIS = {tables.LENGTH_AXIS!r}  # raw mm",
        f"PAYLOAD_AXIS = {tables.PAYLOAD_AXIS!r}  # raw 0.1 kg",
        f"ANGLE_AXIS = {tables.ANGLE_AXIS!r}  # raw 0.001 deg",
        *(f"{name} = {getattr(tables, name)!r}" for name in (
            "SHARED_COEFFICIENTS", "VARIANT_COEFFICIENTS", "KA_RAD_S", "CRUISE_FRACTION")),
        "NODES_SHARED = (",
        *(f"    {row!r}," for row in tables.NODES_SHARED),
        ")",
        "NODES_VARIANT = {",
    ]
    for variant, rows in tables.NODES_VARIANT.items():
        lines += [f"    {variant!r}: (", *(f"        {row!r}," for row in rows), "    ),"]
    lines += ["}", ""]
    return "\n".join(lines)


def _number(value: float) -> float:
    """``value`` as the file holds it: 12 significant digits, no negative zero."""
    return float(f"{value:.{_DIGITS}g}") + 0.0


def _rounded(values: Iterable[float]) -> tuple[float, ...]:
    return tuple(_number(value) for value in values)


def _axis(axis: design.Axis) -> tuple[int, int, int]:
    return axis.origin_raw, axis.shift, axis.count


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


def write_or_keep(output: Path, fresh: types.ModuleType, action: str) -> tuple[int, types.ModuleType]:
    """Check or generate the design file ``output`` against the regenerated tables
    ``fresh``: (exit code, the design tables the file holds after `generate`)."""
    committed, relative, detail = _committed_and_difference(output, fresh, action)
    if committed is not None and relative <= RELATIVE_TOLERANCE:
        print(f"{output}: up to date ({detail})" if action == "check"
              else f"{output}: kept, the regenerated values match it ({detail})")
        return 0, committed
    if action == "check":
        print(f"{output}: stale ({detail}); run `{REGENERATE}`")
        return 1, fresh
    write(output, render(fresh))
    print(f"wrote {output} ({detail})")
    return 0, fresh


def _committed_and_difference(output: Path, fresh: types.ModuleType,
                              action: str) -> tuple[types.ModuleType | None, float, str]:
    """(the committed tables or None, largest relative difference, a description of it)."""
    if read_committed(output, action) is None:
        return None, math.inf, "no readable file"
    try:
        committed = load(output, "committed_design_schedule")
    except NotAModule as error:
        return None, math.inf, f"not a table module: {error}"
    relative, where = compare(committed, fresh)
    if relative == math.inf:
        return committed, relative, f"{where} differs"
    return committed, relative, (f"largest relative difference {relative:.1e} at {where}, "
                                 f"tolerance {RELATIVE_TOLERANCE:.0e}")
