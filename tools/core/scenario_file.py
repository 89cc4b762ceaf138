"""Scenario files (TOML) for closed-loop runs: checked against a schema, never half-read.

Keys (all optional except where a built-in default would not do)::

    name = "paper"                  # label used in reports
    length_m = 53.2                 # ladder length, within the parameter file's range
    payload_kg = 300.0              # cage payload, 0 .. the parameter file's maximum
    controller = "fixed"            # fixed | design: the ECU of ladder hil (ladder run runs both)
    mode = "full"                   # off | feedforward | full (ladder run compares all three)
    observer = "mimo"               # mimo | paper
    seed = 0
    stiffness_factor = 1.0          # plant stiffness relative to the controller's tables
    mass_factor = 1.0               # ladder and tip mass relative to the controller's tables
    damping_factor = 1.0            # every modal damping ratio relative to the parameter file's
    noise_factor = 1.0              # the sensors' white noise relative to the parameter file's
    strain_scale = 1.0              # the strain gauge's gain error (1: none)
    gyro_scale = 1.0                # the gyro's gain error (1: none)
    gyro_bias_rad_s = 0.0           # a constant gyro bias (rad/s) on top of the random one
    duration_s = 20.0               # default: the lever profile's
    start_angle_deg = 65.0          # default: the lever profile's
    params = "my_ladder.toml"       # plant parameter file, relative to this file
    tables = "params"               # the controller's tables: generated from params | committed |
                                    # a parameter file (relative to this file), e.g. the identified one
    jitter_us = 2000                # on a bus: every sensor message sent 0..jitter_us after sampling (seeded)
    error_frames_per_s = 10.0       # on a bus: error frames of a third node, a Poisson process (seeded)

    [lever]                         # a built-in profile or scripted breakpoints
    profile = "paper_raise_65_71"   # or: segments = [{t_s = 0.5, position = 1.0}, ...]

    [[tip_force]]                   # any number of tip pushes or gusts
    start_s = 2.0
    duration_s = 0.2
    peak_n = 2000.0
    shape = "rectangle"             # rectangle | one_minus_cosine

    [[load_step]]                   # payload changes (someone steps into the cage)
    at_s = 5.0
    payload_kg = 100.0

    [[telescope]]                   # slow extension or retraction during the run
    start_s = 1.0
    target_length_m = 40.0
    rate_m_s = 0.5

    [[sensor_fault]]                # sensor faults (plant_emulator.sensor_faults)
    sensor = "gyro"                 # angle | strain | gyro | length | load
    kind = "stuck"                  # stuck | drift | bias_step | noise_burst
    start_s = 5.0
    end_s = 8.0                     # default: to the end of the run
    value = 0.0                     # drift: unit/s; bias_step: unit; noise_burst: std (deg, microstrain, deg/s, m, kg)

    [[frame_fault]]                 # frame faults of the sensor nodes (on a bus: ladder run's bus run, ladder hil)
    message = "TipGyro"             # HandLever | AngleEncoder | StrainGauge | TipGyro | LengthLoad
    kind = "silent"                 # crc | dlc | repeat | skip | silent | loss (can_io.nodes.plant.FrameFault)
    start_s = 2.0
    end_s = 2.3                     # default: to the end of the run
    rate = 0.05                     # loss: each frame lost with this probability (default 1)

A mistake (unknown key, wrong type, value out of range) raises ``ConfigError`` naming
the file, the key and the allowed range. :func:`scenario_text` writes a Scenario as such a
file (the campaign report's worst cases: ``ladder run --scenario FILE`` reruns one).
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_ref.design.choices import MODES, OBSERVER_VARIANTS
from plant_emulator.config import ConfigError, Field, file_problem, load_toml, prefixed, validate
from plant_emulator.lever import LEVER_SCHEMA, NAMED_PROFILES, LeverProfile, lever_profile_from_config, named_profile
from plant_emulator.params import PlantParams, load_params
from plant_emulator.plant import Disturbance, LoadStep, Telescope, TipForce
from plant_emulator.sensor_faults import FAULT_KINDS, SensorFault
from plant_emulator.sensors import CHANNELS
from tools.argtypes import MAX_SEED
from tools.core import CONTROLLER_KINDS, MAX_DURATION_S, TABLES, Tables
from tools.core.scenario import FACTOR_RANGES, MAX_ERROR_FRAMES_PER_S, MAX_GYRO_BIAS_RAD_S, Scenario, with_changes
from tools.errors import UserError

if TYPE_CHECKING:  # the loop without a bus imports no bus
    from can_io.nodes.plant import FrameFault


#: the largest jitter of a scenario file (us): below the 10 ms cycle of the sensor messages
#: (can_io.nodes.plant.check_timing), so frames keep their order
MAX_JITTER_US = 9_999


def scenario_schema(params: PlantParams) -> dict[str, Field]:
    """The scenario file's schema; length and payload ranges come from ``params``."""
    from can_io.contract import INPUT_NAMES
    from can_io.nodes.plant import FAULT_KINDS as FRAME_FAULT_KINDS  # the bus's names: only when a file is read

    beam, actuator = params.beam, params.actuator
    length = Field(float, min=beam.length_min_m, max=beam.length_max_m)
    payload = Field(float, min=0.0, max=beam.payload_max_kg)
    time = Field(float, min=0.0, required=True)
    return {
        "name": Field(str),
        "length_m": length,
        "payload_kg": payload,
        "controller": Field(str, choices=CONTROLLER_KINDS),
        "mode": Field(str, choices=MODES),
        "observer": Field(str, choices=OBSERVER_VARIANTS),
        "seed": Field(int, min=0, max=MAX_SEED),
        **{name: Field(float, min=low, max=high) for name, (low, high) in FACTOR_RANGES.items()},
        "gyro_bias_rad_s": Field(float, min=-MAX_GYRO_BIAS_RAD_S, max=MAX_GYRO_BIAS_RAD_S),
        "duration_s": Field(float, min=0.0, max=MAX_DURATION_S, exclusive_min=True),
        "start_angle_deg": Field(float, min=actuator.end_stop_min_deg, max=actuator.end_stop_max_deg),
        "params": Field(str),
        "tables": Field(str),
        "jitter_us": Field(int, min=0, max=MAX_JITTER_US),
        "error_frames_per_s": Field(float, min=0.0, max=MAX_ERROR_FRAMES_PER_S),
        **prefixed("lever", LEVER_SCHEMA),
        "tip_force": Field(list, min=0, max=1000, item={
            "start_s": time,
            "duration_s": Field(float, min=0.0, max=3600.0, exclusive_min=True, required=True),
            "peak_n": Field(float, min=-1e6, max=1e6, required=True),
            "shape": Field(str, choices=("rectangle", "one_minus_cosine"), default="rectangle"),
        }),
        "load_step": Field(list, min=0, max=1000, item={
            "at_s": time,
            "payload_kg": Field(float, min=0.0, max=beam.payload_max_kg, required=True),
        }),
        "sensor_fault": Field(list, min=0, max=1000, item={
            "sensor": Field(str, choices=CHANNELS, required=True),
            "kind": Field(str, choices=FAULT_KINDS, required=True),
            "start_s": time,
            "end_s": Field(float, min=0.0),
            "value": Field(float, min=-1e6, max=1e6, default=0.0),
        }),
        "frame_fault": Field(list, min=0, max=1000, item={
            "message": Field(str, choices=INPUT_NAMES, required=True),
            "kind": Field(str, choices=FRAME_FAULT_KINDS, required=True),
            "start_s": time,
            "end_s": Field(float, min=0.0),
            "rate": Field(float, min=0.0, max=1.0, default=1.0),
        }),
        "telescope": Field(list, min=0, max=1000, item={
            "start_s": time,
            "target_length_m": Field(float, min=beam.length_min_m, max=beam.length_max_m, required=True),
            "rate_m_s": Field(float, min=0.0, max=2.0, exclusive_min=True, default=0.5),
        }),
    }


#: the scenario keys whose allowed range comes from the parameter file
_RANGED_BY_PARAMS = ("length_m", "payload_kg", "start_angle_deg")


def with_options(scenario: Scenario, options: Mapping[str, tuple[str, Any]], params: Path | None = None,
                 tables: str | Path | None = None) -> Scenario:
    """``scenario`` with the command-line values that override it: ``options`` maps an
    option (``--length``) to (scenario key, value; None: not given), ``params`` is
    ``--params FILE`` and ``tables`` ``--tables`` (``params``, ``committed`` or a parameter
    file's Path, ``tools.argtypes.tables_choice``). A length, payload or start angle
    outside the range a scenario file allows (that of the parameter file in force) is a
    ConfigError naming the option."""
    given = {option: (key, value) for option, (key, value) in options.items() if value is not None}
    changes: dict[str, Any] = {key: value for key, value in given.values()}
    if params is not None:
        changes["params_path"] = params.resolve()
    if tables is not None:
        changes["tables"] = tables.resolve() if isinstance(tables, Path) else tables
    schema = _schema(changes.get("params_path", scenario.params_path))
    for option, (key, value) in given.items():
        if key in _RANGED_BY_PARAMS:
            validate({key: value}, schema, option, partial=True)
    return with_changes(scenario, **changes)


def _schema(params_path: Path | None) -> dict[str, Field]:
    """The scenario schema with the ranges of the parameter file ``params_path`` (None: the default)."""
    return scenario_schema(load_params(params_path))


def _us(seconds: float) -> int:
    return int(round(seconds * 1e6))


def load_scenario(path: str | Path) -> tuple[str, Scenario]:
    """(name, Scenario) read from a scenario file; ConfigError on any mistake."""
    path = Path(path)
    # The parameter file named inside sets the allowed ranges, so find it first; every
    # other mistake (syntax, types, unknown keys) is reported by the full check below.
    try:
        named = tomllib.loads(path.read_text(encoding="utf-8")).get("params")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        named = None
    params_path = None if not isinstance(named, str) else _named_file(path, "params", named)
    values = load_toml(path, _schema(params_path))
    lever = lever_profile_from_config(values, str(path)) if (
        values.get("lever.profile") is not None or values.get("lever.segments") is not None) else None
    disturbances: list[Disturbance] = []
    for push in values.get("tip_force") or ():
        disturbances.append(TipForce(_us(push["start_s"]), _us(push["duration_s"]), push["peak_n"], push["shape"]))
    for step in values.get("load_step") or ():
        disturbances.append(LoadStep(_us(step["at_s"]), step["payload_kg"]))
    for move in values.get("telescope") or ():
        disturbances.append(Telescope(_us(move["start_s"]), move["target_length_m"], move["rate_m_s"]))
    faults = []
    for index, fault in enumerate(values.get("sensor_fault") or ()):
        try:
            faults.append(SensorFault(fault["sensor"], fault["kind"], fault["start_s"],
                                      math.inf if fault["end_s"] is None else fault["end_s"], fault["value"]))
        except ValueError as error:
            raise ConfigError(f"{path}: sensor_fault[{index}]: {error}") from None
    frame_faults = _frame_faults(values.get("frame_fault") or (), path)
    defaults = Scenario()
    scenario = Scenario(
        length_m=_given(values, "length_m", defaults.length_m),
        payload_kg=_given(values, "payload_kg", defaults.payload_kg),
        lever=lever if lever is not None else defaults.lever,
        controller=_given(values, "controller", defaults.controller),
        mode=_given(values, "mode", defaults.mode),
        observer=_given(values, "observer", defaults.observer),
        seed=_given(values, "seed", defaults.seed),
        disturbances=tuple(disturbances),
        stiffness_factor=_given(values, "stiffness_factor", defaults.stiffness_factor),
        mass_factor=_given(values, "mass_factor", defaults.mass_factor),
        damping_factor=_given(values, "damping_factor", defaults.damping_factor),
        noise_factor=_given(values, "noise_factor", defaults.noise_factor),
        strain_scale=_given(values, "strain_scale", defaults.strain_scale),
        gyro_scale=_given(values, "gyro_scale", defaults.gyro_scale),
        gyro_bias_rad_s=_given(values, "gyro_bias_rad_s", defaults.gyro_bias_rad_s),
        sensor_faults=tuple(faults),
        faults=frame_faults,
        jitter_us=values.get("jitter_us"),
        error_frames_per_s=_given(values, "error_frames_per_s", defaults.error_frames_per_s),
        duration_s=values.get("duration_s"),
        start_angle_deg=values.get("start_angle_deg"),
        params_path=params_path,
        tables=_tables(path, values.get("tables"), defaults.tables),
    )
    return _given(values, "name", path.stem), scenario


def _named_file(path: Path, key: str, named: str) -> Path:
    """The file ``key = named`` of the scenario file at ``path`` names (relative to it); ConfigError
    when it is no file."""
    resolved = (path.parent / named).resolve()
    problem = file_problem(resolved)
    if problem is not None:
        raise ConfigError(f"{path}: {key} = {named!r} ({resolved}): {problem}")
    return resolved


def _tables(path: Path, named: str | None, default: Tables | Path) -> Tables | Path:
    """``tables``: one of TABLES as it is, else the parameter file it names (relative to the scenario file)."""
    if named is None:
        return default
    if named in TABLES:
        return TABLES[TABLES.index(named)]  # type: the Literal
    try:
        return _named_file(path, "tables", named)
    except ConfigError as error:
        raise ConfigError(f"{error}; give {' or '.join(TABLES)}, or a plant parameter file (TOML)") from None


def _frame_faults(items, path: Path) -> tuple:
    """The FrameFaults of the checked ``[[frame_fault]]`` tables; ConfigError for an end before the start."""
    from can_io.nodes.plant import FrameFault

    faults = []
    for index, item in enumerate(items):
        end = item["end_s"]
        if end is not None and end <= item["start_s"]:
            raise ConfigError(f"{path}: frame_fault[{index}].end_s = {end:g} must be after start_s = "
                              f"{item['start_s']:g}")
        if item["kind"] != "loss" and item["rate"] != 1.0:
            raise ConfigError(f"{path}: frame_fault[{index}].rate = {item['rate']:g} applies to kind 'loss' only, "
                              f"not {item['kind']!r}; remove it or set kind = \"loss\"")
        faults.append(FrameFault(item["message"], item["kind"], _us(item["start_s"]), None if end is None else _us(end),
                                 item["rate"]))
    return tuple(faults)


def _given(values: dict, key: str, default):
    value = values.get(key)
    return default if value is None else value


def _toml_value(value: object) -> str:
    """A TOML scalar: bool, int, finite float (``repr``: read back bit for bit) or string."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{value!r} has no TOML form in a scenario file")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # JSON's escapes are TOML basic-string escapes
    raise TypeError(f"{value!r} is not a scenario-file scalar")


def _seconds(t_us: int) -> float:
    """Whole microseconds as seconds (``_us`` reads them back exactly)."""
    return t_us / 1e6


def _scalar(key: str, kind: type) -> Callable[[Any], list[str]]:
    """The writer of a top-level key (None: left out, the default applies)."""
    def write(value: Any) -> list[str]:
        return [] if value is None else [f"{key} = {_toml_value(kind(value))}"]
    return write


def _lever_lines(lever: LeverProfile | str) -> list[str]:
    """The ``[lever]`` table: a named profile by name (with its duration or start angle where
    they differ from the named one's), any other profile by its breakpoints."""
    if isinstance(lever, str):
        return ["[lever]", f"profile = {_toml_value(lever)}"]
    named = named_profile(lever.name) if lever.name in NAMED_PROFILES else None
    if named is not None and named.points == lever.points:
        lines = ["[lever]", f"profile = {_toml_value(lever.name)}"]
        if lever.duration_us != named.duration_us:
            lines.append(f"duration_s = {_toml_value(_seconds(lever.duration_us))}")
        if lever.start_angle_deg != named.start_angle_deg and lever.start_angle_deg is not None:
            lines.append(f"start_angle_deg = {_toml_value(float(lever.start_angle_deg))}")
        return lines
    segments = ", ".join(f"{{t_s = {_toml_value(_seconds(point.t_us))}, position = {_toml_value(float(point.position))}, "
                         f"deadman = {_toml_value(point.deadman)}}}" for point in lever.points)
    lines = ["[lever]", f"segments = [{segments}]", f"duration_s = {_toml_value(_seconds(lever.duration_us))}"]
    if lever.start_angle_deg is not None:
        lines.append(f"start_angle_deg = {_toml_value(float(lever.start_angle_deg))}")
    return lines


#: each disturbance as an array of tables: (its name, (key, value of the disturbance) for each key)
_DISTURBANCE_TABLES: dict[type, tuple[str, tuple[tuple[str, Callable[[Any], Any]], ...]]] = {
    TipForce: ("tip_force", (("start_s", lambda d: _seconds(d.start_us)), ("duration_s", lambda d: _seconds(d.duration_us)),
                             ("peak_n", lambda d: float(d.peak_n)), ("shape", lambda d: d.shape))),
    LoadStep: ("load_step", (("at_s", lambda d: _seconds(d.at_us)), ("payload_kg", lambda d: float(d.payload_kg)))),
    Telescope: ("telescope", (("start_s", lambda d: _seconds(d.start_us)),
                              ("target_length_m", lambda d: float(d.target_length_m)),
                              ("rate_m_s", lambda d: float(d.rate_m_s)))),
}


def _disturbance_lines(disturbances: tuple[Disturbance, ...]) -> list[str]:
    """One ``[[tip_force]]``, ``[[load_step]]`` or ``[[telescope]]`` table a disturbance, grouped
    by kind in that order (as :func:`load_scenario` reads them back), each kind in its order."""
    lines: list[str] = []
    for kind, (table, keys) in _DISTURBANCE_TABLES.items():
        for disturbance in disturbances:
            if type(disturbance) is kind:
                lines += [f"[[{table}]]", *(f"{key} = {_toml_value(value(disturbance))}" for key, value in keys)]
    return lines


def _frame_fault_lines(faults: tuple[FrameFault, ...]) -> list[str]:
    """One ``[[frame_fault]]`` table a frame fault of the sensor nodes, in order."""
    lines: list[str] = []
    for fault in faults:
        lines += ["[[frame_fault]]", f"message = {_toml_value(fault.message)}", f"kind = {_toml_value(fault.kind)}",
                  f"start_s = {_toml_value(_seconds(fault.start_us))}"]
        if fault.end_us is not None:
            lines.append(f"end_s = {_toml_value(_seconds(fault.end_us))}")
        if fault.kind == "loss":
            lines.append(f"rate = {_toml_value(float(fault.rate))}")
    return lines


def _sensor_fault_lines(faults: tuple[SensorFault, ...]) -> list[str]:
    """One ``[[sensor_fault]]`` table a sensor fault, in order (end_s left out: to the end)."""
    lines: list[str] = []
    for fault in faults:
        lines += ["[[sensor_fault]]", f"sensor = {_toml_value(fault.sensor)}", f"kind = {_toml_value(fault.kind)}",
                  f"start_s = {_toml_value(float(fault.start_s))}", f"value = {_toml_value(float(fault.value))}"]
        if math.isfinite(fault.end_s):
            lines.append(f"end_s = {_toml_value(float(fault.end_s))}")
    return lines


#: how each Scenario field is written, in the file's order (top-level keys before tables);
#: a new scenario-file key is one line here
_WRITERS: dict[str, Callable[[Any], list[str]]] = {
    "length_m": _scalar("length_m", float),
    "payload_kg": _scalar("payload_kg", float),
    "controller": _scalar("controller", str),
    "mode": _scalar("mode", str),
    "observer": _scalar("observer", str),
    "seed": _scalar("seed", int),
    "stiffness_factor": _scalar("stiffness_factor", float),
    "mass_factor": _scalar("mass_factor", float),
    "damping_factor": _scalar("damping_factor", float),
    "noise_factor": _scalar("noise_factor", float),
    "strain_scale": _scalar("strain_scale", float),
    "gyro_scale": _scalar("gyro_scale", float),
    "gyro_bias_rad_s": _scalar("gyro_bias_rad_s", float),
    "duration_s": _scalar("duration_s", float),
    "start_angle_deg": _scalar("start_angle_deg", float),
    "params_path": _scalar("params", str),  # absolute: the file reruns from any folder
    "tables": _scalar("tables", str),
    "jitter_us": _scalar("jitter_us", int),
    "error_frames_per_s": _scalar("error_frames_per_s", float),
    "lever": _lever_lines,
    "disturbances": _disturbance_lines,
    "faults": _frame_fault_lines,
    "sensor_faults": _sensor_fault_lines,
}
#: the Scenario fields no scenario file sets (design-study and bus options): written only at their defaults
NOT_IN_FILES = frozenset({"fixed_k3", "latency_us", "timing", "injected",
                          "ecu_output_delay_us", "bit_timing"})


def scenario_text(scenario: Scenario, name: str) -> str:
    """``scenario`` as a scenario file named ``name``: :func:`load_scenario` reads it back to
    an equal Scenario (the lever as its profile, the disturbances grouped by kind, the
    parameter file by its absolute path). UserError when the scenario sets a field that a
    scenario file cannot (:data:`NOT_IN_FILES`)."""
    defaults = Scenario()
    lines = [f"name = {_toml_value(name)}"]
    for key, write in _WRITERS.items():
        lines += write(getattr(scenario, key))
    for field in dataclasses.fields(Scenario):
        if field.name in _WRITERS:
            continue
        if field.name not in NOT_IN_FILES:
            raise TypeError(f"Scenario.{field.name} has no scenario-file writer: add it to _WRITERS or NOT_IN_FILES")
        value = getattr(scenario, field.name)
        if value != getattr(defaults, field.name):
            raise UserError(f"scenario: {field.name} = {value!r} cannot be written to a scenario file "
                            f"(no scenario file sets it); rerun it from the command line or a study script")
    return "".join(f"\n{line}\n" if line.startswith("[") else f"{line}\n" for line in lines)
