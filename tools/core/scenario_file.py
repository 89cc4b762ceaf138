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
    duration_s = 20.0               # default: the lever profile's
    start_angle_deg = 65.0          # default: the lever profile's
    params = "my_ladder.toml"       # plant parameter file, relative to this file
    tables = "params"               # the controller's tables: generated from params | committed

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

A mistake (unknown key, wrong type, value out of range) raises ``ConfigError`` naming
the file, the key and the allowed range.
"""
from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from firmware_ref.design.choices import MODES, OBSERVER_VARIANTS
from plant_emulator.config import ConfigError, Field, file_problem, load_toml, prefixed, validate
from plant_emulator.lever import LEVER_SCHEMA, lever_profile_from_config
from plant_emulator.params import PlantParams, load_params
from plant_emulator.plant import Disturbance, LoadStep, Telescope, TipForce
from tools.argtypes import MAX_SEED
from tools.core import CONTROLLER_KINDS, MAX_DURATION_S, TABLES
from tools.core.scenario import Scenario, with_changes



def scenario_schema(params: PlantParams) -> dict[str, Field]:
    """The scenario file's schema; length and payload ranges come from ``params``."""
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
        "stiffness_factor": Field(float, min=0.5, max=2.0),
        "mass_factor": Field(float, min=0.5, max=2.0),
        "duration_s": Field(float, min=0.0, max=MAX_DURATION_S, exclusive_min=True),
        "start_angle_deg": Field(float, min=actuator.end_stop_min_deg, max=actuator.end_stop_max_deg),
        "params": Field(str),
        "tables": Field(str, choices=TABLES),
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
        "telescope": Field(list, min=0, max=1000, item={
            "start_s": time,
            "target_length_m": Field(float, min=beam.length_min_m, max=beam.length_max_m, required=True),
            "rate_m_s": Field(float, min=0.0, max=2.0, exclusive_min=True, default=0.5),
        }),
    }


#: the scenario keys whose allowed range comes from the parameter file
_RANGED_BY_PARAMS = ("length_m", "payload_kg", "start_angle_deg")


def with_options(scenario: Scenario, options: Mapping[str, tuple[str, Any]], params: Path | None = None,
                 tables: str | None = None) -> Scenario:
    """``scenario`` with the command-line values that override it: ``options`` maps an
    option (``--length``) to (scenario key, value; None: not given), ``params`` is
    ``--params FILE`` and ``tables`` ``--tables``. A length, payload or start angle
    outside the range a scenario file allows (that of the parameter file in force) is a
    ConfigError naming the option."""
    given = {option: (key, value) for option, (key, value) in options.items() if value is not None}
    changes: dict[str, Any] = {key: value for key, value in given.values()}
    if params is not None:
        changes["params_path"] = params.resolve()
    if tables is not None:
        changes["tables"] = tables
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
    params_path = None
    if isinstance(named, str):
        params_path = (path.parent / named).resolve()
        problem = file_problem(params_path)
        if problem is not None:
            raise ConfigError(f"{path}: params = {named!r} ({params_path}): {problem}")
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
        duration_s=values.get("duration_s"),
        start_angle_deg=values.get("start_angle_deg"),
        params_path=params_path,
        tables=_given(values, "tables", defaults.tables),
    )
    return _given(values, "name", path.stem), scenario


def _given(values: dict, key: str, default):
    value = values.get(key)
    return default if value is None else value
