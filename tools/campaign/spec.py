"""The campaign file (TOML) and its expansion into runs (docs/campaign.md).

A campaign file names the axes of a grid (``[grid]``: a list of values an axis, the cartesian
product) and/or of a Monte Carlo (``[monte_carlo]``: ``runs`` draws, each axis a distribution), the
faults the ``fault`` axis chooses among (``[faults.NAME]``), the experiments every run does and the
axes the report's pass maps are grouped by. Every run gets every axis (AXES; one not given keeps its
default, the paper's scenario), so the inputs of every run have the same names; see :func:`load_spec`.

A grid may also pair axes (``[[grid.cases]]``: each case a table of axis values given together, e.g.
a stiffness with the tables identified on that stiffness's ladder): the cases are one dimension of the
product, placed at their first axis. The ``tables`` axis names the controller's tables: ``committed``
or a parameter file relative to the campaign file (the tables generated from it); a run's inputs carry
that file's path (relative to the project when inside it) and its sha256, so its key changes with the
file's content.

The expansion's order: the grid's points with the axes in AXES order, the first axis slowest and the
last fastest; each grid point takes the Monte Carlo draws 0..runs-1 in turn (run index = point * runs
+ draw). Draw i's values derive from (the campaign's seed, i) only (numpy PCG64 seeded by
``[seed, i]``, the drawn axes in AXES order), so every grid point sees the same draws (common random
numbers) and a draw does not depend on how many there are.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from can_io.files import sha256_of
from firmware_ref.design.choices import OBSERVER_VARIANTS
from plant_emulator.config import ConfigError, Field, flatten, validate
from plant_emulator.params import load_params
from tools.argtypes import MAX_SEED
from tools.campaign.runs import Campaign, Run, Scalar
from tools.core import LOOP_CONTROLLERS, MAX_DURATION_S, Tables
from tools.core.scenario import FACTOR_RANGES, MAX_ERROR_FRAMES_PER_S, MAX_GYRO_BIAS_RAD_S, Scenario
from tools.core.scenario_file import MAX_JITTER_US, scenario_schema

#: the most runs one campaign may have
MAX_RUNS = 1_000_000
#: the experiments of ``ladder run`` a campaign may do (tools.run.experiments), and its default
EXPERIMENTS = ("move", "push", "observer", "spectrum")
DEFAULT_EXPERIMENTS = ("move", "push", "observer")
#: the lever moves a campaign may run (each with a stop, after which the residual is taken)
LEVERS = ("paper_raise_65_71", "paper_lower_71_65", "raise_full", "lower_full")
#: the fault of a run without one
NO_FAULT = "none"
#: a fault's end when it lasts to the end of the run (s): the longest run a scenario may have
FAULT_TO_THE_END_S = MAX_DURATION_S
#: the axes that place a run in the report's pass maps, not in its uncertainty label
MAP_AXES = ("length_m", "payload_kg")
DISTRIBUTIONS = ("uniform", "normal", "choice")
#: the grid's array of tables of axes given together
CASES = "cases"
#: the ``tables`` value of the committed tables (any other value names a parameter file)
COMMITTED_TABLES: Tables = "committed"
#: the project's folder: a tables file inside it is named relative to it in a run's inputs
PROJECT_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Axis:
    """One input a campaign may vary: its check (a Field with the default), and its part of an
    uncertainty label for a value (e.g. ``stiffness x0.90``)."""

    field: Field
    label: Callable[[Scalar], str]


def _factor(short: str) -> Callable[[Scalar], str]:
    return lambda value: f"{short} x{value:.2f}"


def _named(short: str) -> Callable[[Scalar], str]:
    return lambda value: f"{short} {value}"


def axes() -> dict[str, Axis]:
    """Every axis in the expansion's order, with its range (length and payload: the default
    parameter file's) and default (the paper's scenario, ``tools.core.scenario.Scenario``)."""
    beam = load_params().beam
    paper = Scenario()
    factors = {name: Axis(Field(float, min=low, max=high, default=float(getattr(paper, name))),
                          _factor(name.replace("_factor", "").replace("_", " ")))
               for name, (low, high) in FACTOR_RANGES.items()}
    return {
        "length_m": Axis(Field(float, min=beam.length_min_m, max=beam.length_max_m, default=paper.length_m),
                         lambda value: f"L {value:g} m"),
        "payload_kg": Axis(Field(float, min=0.0, max=beam.payload_max_kg, default=paper.payload_kg),
                           lambda value: f"payload {value:g} kg"),
        **factors,
        "gyro_bias_rad_s": Axis(Field(float, min=-MAX_GYRO_BIAS_RAD_S, max=MAX_GYRO_BIAS_RAD_S,
                                      default=paper.gyro_bias_rad_s), lambda value: f"gyro bias {value:+g} rad/s"),
        "gust_n": Axis(Field(float, min=-1e5, max=1e5, default=0.0), lambda value: f"gust {value:g} N"),
        "load_step_kg": Axis(Field(float, min=-beam.payload_max_kg, max=beam.payload_max_kg, default=0.0),
                             lambda value: f"load step {value:+g} kg"),
        "lever": Axis(Field(str, choices=LEVERS, default=paper.lever), _named("lever")),
        "observer": Axis(Field(str, choices=OBSERVER_VARIANTS, default=paper.observer), _named("observer")),
        "controller": Axis(Field(str, choices=LOOP_CONTROLLERS, default=paper.controller), _named("controller")),
        "tables": Axis(Field(str, default=COMMITTED_TABLES), _named("tables")),
        "fault": Axis(Field(str, default=NO_FAULT), _named("fault")),
        "bus_fault": Axis(Field(str, default=NO_FAULT), _named("bus fault")),
        "jitter_us": Axis(Field(int, min=0, max=MAX_JITTER_US, default=0), lambda value: f"jitter {value} us"),
        "error_frames_per_s": Axis(Field(float, min=0.0, max=MAX_ERROR_FRAMES_PER_S, default=0.0),
                                   lambda value: f"error frames {value:g}/s"),
    }


def _file_fault_schema(table: str) -> dict[str, Field]:
    """The keys of a scenario file's ``[[TABLE]]`` item (``sensor_fault``, ``frame_fault``): a named
    fault's, so that a spec and a scenario file say a fault alike."""
    item = scenario_schema(load_params())[table].item
    assert isinstance(item, Mapping)
    return dict(item)


def _bus_fault_schema() -> dict[str, Field]:
    """A named bus fault's keys: the frames of a sensor message sent wrong, not at all or lost at a rate
    (kind loss only) over [start_s, end_s); those of ``[[frame_fault]]``, its rate without a default
    (kind loss must give one)."""
    return {**_file_fault_schema("frame_fault"), "rate": Field(float, min=0.0, max=1.0)}


def _named_tables(document: dict[str, Any], table: str, schema: Mapping[str, Field], source: str,
                  keys: str) -> dict[str, dict[str, Any]]:
    """The checked ``[TABLE.NAME]`` tables of the document (removed from it), by name."""
    tables = document.pop(table, {})
    if not isinstance(tables, dict) or not all(isinstance(item, dict) for item in tables.values()):
        raise ConfigError(f"{source}: {table} must be tables [{table}.NAME] of {keys}")
    if NO_FAULT in tables:
        raise ConfigError(f"{source}: [{table}.{NO_FAULT}]: {NO_FAULT!r} is the name of no fault; choose another")
    named = {name: validate(item, schema, source, key_prefix=f"{table}.{name}.") for name, item in tables.items()}
    for name, item in named.items():
        if item["end_s"] is not None and not item["start_s"] < item["end_s"]:
            raise ConfigError(f"{source}: {table}.{name}.end_s = {item['end_s']:g} must be after start_s = "
                              f"{item['start_s']:g}")
    return named


def _check_rates(bus_faults: Mapping[str, Mapping[str, Any]], source: str) -> None:
    """A bus fault of kind loss needs its rate; no other kind takes one."""
    for name, item in bus_faults.items():
        if (item["rate"] is not None) != (item["kind"] == "loss"):
            raise ConfigError(f"{source}: bus_faults.{name}: kind {item['kind']!r} " + (
                "needs rate (each frame's probability of loss, 0..1)" if item["kind"] == "loss"
                else "takes no rate (rate is the loss probability of kind 'loss')"))


_DISTRIBUTION_SCHEMA = {
    "distribution": Field(str, choices=DISTRIBUTIONS, required=True),
    "low": Field(float), "high": Field(float), "mean": Field(float), "std": Field(float, min=0.0),
    "values": Field(list, min=1, max=10_000),
}
#: the keys each distribution needs (the others it refuses)
_DISTRIBUTION_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "std", "low", "high"), "choice": ("values",)}


def _spec_schema(axis_fields: Mapping[str, Field]) -> dict[str, Field]:
    schema = {
        "name": Field(str, required=True),
        "description": Field(str, default=""),
        "experiments": Field(list, min=1, max=len(EXPERIMENTS), item=Field(str, choices=EXPERIMENTS),
                             default=list(DEFAULT_EXPERIMENTS)),
        "uncertainty_axes": Field(list, min=0, max=len(axis_fields),
                                  item=Field(str, choices=tuple(name for name in axis_fields if name not in MAP_AXES))),
        "monte_carlo.runs": Field(int, min=1, max=MAX_RUNS),
        "monte_carlo.seed": Field(int, min=0, max=MAX_SEED, default=0),
    }
    for name, field in axis_fields.items():
        schema[f"grid.{name}"] = Field(list, min=1, max=MAX_RUNS, item=field)
        schema[f"monte_carlo.{name}"] = Field(dict)
    schema[f"grid.{CASES}"] = Field(list, min=1, max=MAX_RUNS, item={
        name: dataclasses.replace(field, default=None) for name, field in axis_fields.items()})
    return schema


def _cases(source: str, items: list[dict[str, Any]] | None) -> list[dict[str, Scalar]]:
    """The checked ``[[grid.cases]]``: the axes each case gives (every case the same ones)."""
    cases = [{name: value for name, value in item.items() if value is not None} for item in items or ()]
    for index, case in enumerate(cases):
        if not case:
            raise ConfigError(f"{source}: grid.{CASES}[{index}] gives no axis; give the axis values of the case")
        if case.keys() != cases[0].keys():
            raise ConfigError(f"{source}: grid.{CASES}[{index}] gives {', '.join(case)} but grid.{CASES}[0] gives "
                              f"{', '.join(cases[0])}; every case must give the same axes")
    return cases


def _tables_inputs(source: str, named: str, digests: dict[str, tuple[str, str]]) -> dict[str, Scalar]:
    """The ``tables`` of a run as its inputs: ``tables`` (COMMITTED_TABLES, or the parameter file named
    relative to the campaign file: its path relative to the project when inside it, else absolute) and
    ``tables_sha256`` (the file's; "" for the committed tables). ``digests`` caches them by name."""
    if named == COMMITTED_TABLES:
        return {"tables": COMMITTED_TABLES, "tables_sha256": ""}
    if named not in digests:
        path = (Path(source).parent / named).resolve()
        try:
            digest = sha256_of(path)
        except OSError as error:
            raise ConfigError(f"{source}: tables = {named!r} ({path}): cannot read it ({error.strerror or error}); "
                              f"give {COMMITTED_TABLES!r} or a plant parameter file relative to the campaign file") from None
        portable = path.relative_to(PROJECT_ROOT) if path.is_relative_to(PROJECT_ROOT) else path
        digests[named] = (portable.as_posix(), digest)
    portable_name, digest = digests[named]
    return {"tables": portable_name, "tables_sha256": digest}


def tables_of(inputs: Mapping[str, Scalar]) -> Tables | Path:
    """A run's ``tables`` as a Scenario takes them: COMMITTED_TABLES, or the parameter file's Path."""
    named = str(inputs["tables"])
    return COMMITTED_TABLES if named == COMMITTED_TABLES else PROJECT_ROOT / named


@dataclass(frozen=True)
class _Distribution:
    kind: str
    low: float = 0.0
    high: float = 0.0
    mean: float = 0.0
    std: float = 0.0
    values: tuple[Scalar, ...] = ()

    def draw(self, generator: Any) -> Scalar:
        if self.kind == "uniform":
            return float(generator.uniform(self.low, self.high))
        if self.kind == "normal":
            return float(min(self.high, max(self.low, generator.normal(self.mean, self.std))))
        return self.values[int(generator.integers(len(self.values)))]


def _distribution(source: str, axis: str, table: Mapping[str, Any], field: Field) -> _Distribution:
    where = f"monte_carlo.{axis}"
    values = validate(dict(table), _DISTRIBUTION_SCHEMA, source, key_prefix=where + ".")
    kind = values["distribution"]
    needed = _DISTRIBUTION_KEYS[kind]
    for key in _DISTRIBUTION_SCHEMA:
        if key == "distribution":
            continue
        if key in needed and values[key] is None:
            raise ConfigError(f"{source}: {where}: distribution {kind!r} needs {', '.join(needed)} (missing {key})")
        if key not in needed and values[key] is not None:
            raise ConfigError(f"{source}: {where}: distribution {kind!r} takes {', '.join(needed)}, not {key}")
    if field.type is not float and kind != "choice":
        raise ConfigError(f"{source}: {where}: {axis} takes {'names' if field.type is str else 'whole numbers'}; "
                          f"its distribution must be 'choice', not {kind!r}")
    checked = {key: validate({f"{where}.{key}": values[key]}, {f"{where}.{key}": field}, source,
                             partial=True)[f"{where}.{key}"]
               for key in ("low", "high", "mean") if key in needed}
    if kind == "choice":
        return _Distribution(kind, values=tuple(validate(
            {f"{where}.values": values["values"]}, {f"{where}.values": Field(list, item=field)}, source,
            partial=True)[f"{where}.values"]))
    if not checked["low"] < checked["high"]:
        raise ConfigError(f"{source}: {where}: low = {checked['low']:g} must be below high = {checked['high']:g}")
    return _Distribution(kind, checked["low"], checked["high"], checked.get("mean", 0.0), values["std"] or 0.0)


def load_spec(path: Path) -> Campaign:
    """The campaign of the file at ``path``: its runs in the expansion's order (the module doc).

    ConfigError naming the file and the key for every mistake: TOML syntax, an unknown key or axis,
    a wrong type, a value out of its axis's range, an empty axis, an axis both in the grid and the
    Monte Carlo, a distribution without its parameters, a fault the ``fault`` axis names but
    ``[faults]`` does not define, a payload that a load step takes out of range, more than MAX_RUNS
    runs."""
    source = str(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ConfigError(f"{source}: cannot read the campaign file ({error.strerror or error}); check the path") from None
    try:
        document = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{source}: not UTF-8 text; save the campaign file as UTF-8") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: TOML syntax error: {error}") from None
    return expand(document, source, hashlib.sha256(data).hexdigest())


def expand(document: Mapping[str, Any], source: str, source_sha256: str) -> Campaign:
    """The campaign of a parsed campaign file (``source``: its name in messages); see :func:`load_spec`."""
    document = dict(document)
    faults = _named_tables(document, "faults", _file_fault_schema("sensor_fault"), source, "sensor, kind, start_s, end_s, value")
    bus_faults = _named_tables(document, "bus_faults", _bus_fault_schema(), source, "message, kind, start_s, end_s, rate")
    _check_rates(bus_faults, source)
    all_axes = axes()
    fields = {name: axis.field for name, axis in all_axes.items()}
    fields["fault"] = Field(str, choices=(NO_FAULT, *faults), default=NO_FAULT)
    fields["bus_fault"] = Field(str, choices=(NO_FAULT, *bus_faults), default=NO_FAULT)
    schema = _spec_schema(fields)
    values = validate(flatten(document, schema), schema, source)
    grid = {name: values[f"grid.{name}"] for name in fields if values[f"grid.{name}"] is not None}
    cases = _cases(source, values[f"grid.{CASES}"])
    drawn = {name: _distribution(source, name, values[f"monte_carlo.{name}"], fields[name])
             for name in fields if values[f"monte_carlo.{name}"] is not None}
    for name in set(grid) & set(drawn):
        raise ConfigError(f"{source}: {name} is both a grid axis and a monte_carlo axis; give it in one of them")
    case_axes = [name for name in fields if cases and name in cases[0]]
    for name in case_axes:
        if name in grid or name in drawn:
            raise ConfigError(f"{source}: {name} is given by grid.{CASES} and as a "
                              f"{'grid' if name in grid else 'monte_carlo'} axis; give it in one of them")
    # the product's dimensions in AXES order: a grid axis's values, the cases at their first axis
    dimensions = [[{name: value} for value in grid[name]] if name in grid else cases for name in fields
                  if name in grid or (case_axes and name == case_axes[0])]
    draws = values["monte_carlo.runs"]
    if drawn and draws is None:
        raise ConfigError(f"{source}: monte_carlo.runs is missing: how many draws of the monte_carlo axes")
    draws = draws or 1
    count = math.prod(len(dimension) for dimension in dimensions) * draws
    if count > MAX_RUNS:
        raise ConfigError(f"{source}: the campaign has {count:,} runs, more than {MAX_RUNS:,}; "
                          "give fewer grid values or monte_carlo.runs")
    label_axes = values["uncertainty_axes"]
    if label_axes is None:
        label_axes = [name for name in fields if (name in grid or name in case_axes) and name not in MAP_AXES]
    if "move" not in values["experiments"]:
        raise ConfigError(f"{source}: experiments = {values['experiments']!r} must include 'move' (the lever move "
                          "every run's main figures come from)")
    experiments = ",".join(name for name in EXPERIMENTS if name in values["experiments"])
    monte_carlo = any(name not in MAP_AXES for name in drawn)
    defaults = {name: field.default for name, field in fields.items()}
    point_draws = [_draws(drawn, values["monte_carlo.seed"], index) for index in range(draws)] if drawn else [{}]
    digests: dict[str, tuple[str, str]] = {}
    runs: list[Run] = []
    for point in itertools.product(*dimensions):
        chosen = {name: value for part in point for name, value in part.items()}
        for extra in point_draws:
            inputs: dict[str, Scalar] = {**defaults, **chosen, **extra}
            inputs.update(_fault_inputs(faults.get(str(inputs["fault"]))))
            inputs.update(_bus_fault_inputs(bus_faults.get(str(inputs["bus_fault"]))))
            inputs.update(_tables_inputs(source, str(inputs["tables"]), digests))
            inputs["experiments"] = experiments
            inputs["uncertainty"] = _label(all_axes, defaults, inputs, label_axes, monte_carlo)
            _check_load_step(source, len(runs), inputs, fields["payload_kg"])
            runs.append(Run.of(len(runs), inputs))
    return Campaign(str(values["name"]), source_sha256, tuple(runs))


def _draws(drawn: Mapping[str, _Distribution], seed: int, index: int) -> dict[str, Scalar]:
    """Draw ``index``'s values of the Monte Carlo axes (in AXES order) from (seed, index) only."""
    import numpy as np

    generator = np.random.default_rng([seed, index])
    return {name: distribution.draw(generator) for name, distribution in drawn.items()}


def _fault_inputs(fault: Mapping[str, Any] | None) -> dict[str, Scalar]:
    """The fault of a run as its inputs (so its key changes with the fault's definition)."""
    if fault is None:
        return {"fault_sensor": "", "fault_kind": NO_FAULT, "fault_start_s": 0.0, "fault_end_s": 0.0,
                "fault_value": 0.0}
    end = fault["end_s"]
    return {"fault_sensor": fault["sensor"], "fault_kind": fault["kind"], "fault_start_s": float(fault["start_s"]),
            "fault_end_s": FAULT_TO_THE_END_S if end is None else float(end), "fault_value": float(fault["value"])}


def _bus_fault_inputs(fault: Mapping[str, Any] | None) -> dict[str, Scalar]:
    """The bus fault of a run as its inputs."""
    if fault is None:
        return {"bus_fault_message": "", "bus_fault_kind": NO_FAULT, "bus_fault_start_s": 0.0, "bus_fault_end_s": 0.0,
                "bus_fault_rate": 0.0}
    end, rate = fault["end_s"], fault["rate"]
    return {"bus_fault_message": fault["message"], "bus_fault_kind": fault["kind"],
            "bus_fault_start_s": float(fault["start_s"]),
            "bus_fault_end_s": FAULT_TO_THE_END_S if end is None else float(end),
            "bus_fault_rate": 1.0 if rate is None else float(rate)}


def _label(all_axes: Mapping[str, Axis], defaults: Mapping[str, Scalar], inputs: Mapping[str, Scalar],
           label_axes: Sequence[str], monte_carlo: bool) -> str:
    """The run's uncertainty label: the label axes whose value is not the default, in AXES order
    ("nominal" when none is), and "monte carlo" when perturbation axes are drawn."""
    parts = [all_axes[name].label(inputs[name]) for name in all_axes
             if name in label_axes and inputs[name] != defaults[name]]
    if monte_carlo:
        parts.append("monte carlo")
    return ", ".join(parts) or "nominal"


def _check_load_step(source: str, index: int, inputs: Mapping[str, Scalar], payload: Field) -> None:
    after = float(inputs["payload_kg"]) + float(inputs["load_step_kg"])
    if not (payload.min or 0.0) <= after <= (payload.max or math.inf):
        raise ConfigError(f"{source}: run {index}: payload_kg {inputs['payload_kg']:g} + load_step_kg "
                          f"{inputs['load_step_kg']:g} = {after:g} kg is out of range ({payload.describe()}); "
                          "choose load steps that keep the payload within it")
