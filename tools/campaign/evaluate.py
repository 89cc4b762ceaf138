"""One run of a campaign -> one row: the figures of ``ladder run`` with the run's controller.

:func:`scenario_of` makes the run's Scenario from its inputs and seed; :func:`evaluate` runs on it the
experiments of ``ladder run`` (tools.run.experiments: the lever move, the tip push, the observer
separation where ``ladder run`` runs it, the valve step's spectrum; those the campaign's
``experiments`` input names) with the run's controller (:data:`SIMULATORS`), takes every figure of
``tools.run.acceptance.run_figures`` and judges it with ``tools.run.table.judge``: the same
definitions as ``ladder run``, no second copy. A run with a bus fault, jitter or error frames
(``experiments.on_bus``) also runs its controlled move over the lock-step bus (``experiments.bus_move``, figures ``acceptance.bus_figures``). The row (:func:`evaluate`) is a flat dict whose
columns depend only on the campaign: ``index``, ``key``, ``seed``, every input, every figure by its
id (float, NaN where not run), ``pass.<id>`` for every bounded figure (True / False, None where the
bound is not defined), ``pass``, ``error`` (the UserError of a run that could not be evaluated, else
"") and ``provenance.*`` (hashes of this checkout's code, tables and parameters: the same in every
process).
"""
from __future__ import annotations

import functools
import hashlib
import math
from pathlib import Path

from can_io.nodes.plant import FrameFault
from plant_emulator.disturbances import Disturbance, LoadStep, TipForce
from plant_emulator.sensor_faults import SensorFault
from tools.campaign.runs import Run
from tools.campaign.spec import FAULT_TO_THE_END_S, NO_FAULT, tables_of
from tools.core.loop import SIMULATORS
from tools.core.scenario import Scenario
from tools.errors import UserError
from tools.run.table import Figure

#: the gust of a run with ``gust_n``: a one-minus-cosine tip force of GUST_DURATION_S from GUST_START_S
#: (s; during the paper's move, which runs from 1.0 to 3.3 s)
GUST_START_S = 2.0
GUST_DURATION_S = 1.0
#: the load step of a run with ``load_step_kg``: the payload changes by it at LOAD_STEP_AT_S (s)
LOAD_STEP_AT_S = 2.0


_ROOT = Path(__file__).resolve().parents[2]
#: the packages whose code decides a run's figures, hashed into its provenance
CODE_FOLDERS = ("firmware_ref", "plant_emulator", "tools/core", "tools/run", "tools/campaign")

Row = dict[str, str | int | float | bool | None]


def _us(seconds: float) -> int:
    return math.floor(seconds * 1e6 + 0.5)


def scenario_of(run: Run) -> Scenario:
    """The run's scenario: its inputs (length, payload, factors, sensor errors, gust, load step,
    lever, observer, controller, tables, sensor fault, bus fault, jitter, error frames) and its seed."""
    inputs = run.inputs
    disturbances: list[Disturbance] = []
    if inputs["gust_n"] != 0.0:
        disturbances.append(TipForce(_us(GUST_START_S), _us(GUST_DURATION_S), float(inputs["gust_n"]),
                                     "one_minus_cosine"))
    if inputs["load_step_kg"] != 0.0:
        disturbances.append(LoadStep(_us(LOAD_STEP_AT_S), float(inputs["payload_kg"]) + float(inputs["load_step_kg"])))
    faults: tuple[SensorFault, ...] = ()
    if inputs["fault_kind"] != NO_FAULT:
        end = float(inputs["fault_end_s"])
        faults = (SensorFault(str(inputs["fault_sensor"]), inputs["fault_kind"], float(inputs["fault_start_s"]),  # type: ignore[arg-type]
                              math.inf if end >= FAULT_TO_THE_END_S else end, float(inputs["fault_value"])),)
    bus_faults: tuple[FrameFault, ...] = ()
    if inputs["bus_fault_kind"] != NO_FAULT:
        end = float(inputs["bus_fault_end_s"])
        bus_faults = (FrameFault(str(inputs["bus_fault_message"]), inputs["bus_fault_kind"],  # type: ignore[arg-type]
                                 _us(float(inputs["bus_fault_start_s"])), None if end >= FAULT_TO_THE_END_S else _us(end),
                                 float(inputs["bus_fault_rate"])),)
    return Scenario(
        length_m=float(inputs["length_m"]), payload_kg=float(inputs["payload_kg"]), lever=str(inputs["lever"]),
        controller=inputs["controller"], observer=inputs["observer"], seed=run.seed,  # type: ignore[arg-type]
        tables=tables_of(inputs),
        disturbances=tuple(disturbances), stiffness_factor=float(inputs["stiffness_factor"]),
        mass_factor=float(inputs["mass_factor"]), damping_factor=float(inputs["damping_factor"]),
        noise_factor=float(inputs["noise_factor"]), strain_scale=float(inputs["strain_scale"]),
        gyro_scale=float(inputs["gyro_scale"]), gyro_bias_rad_s=float(inputs["gyro_bias_rad_s"]),
        sensor_faults=faults, faults=bus_faults, jitter_us=int(inputs["jitter_us"]) or None,
        error_frames_per_s=float(inputs["error_frames_per_s"]))


def evaluate(run: Run) -> Row:
    """The row of ``run`` (the module doc): pure and deterministic, the same dict bit for bit in any
    process of one checkout; prints nothing."""
    from tools.run import acceptance, experiments
    from tools.run.table import judge

    scenario = scenario_of(run)
    chosen = str(run.inputs["experiments"]).split(",")
    simulator = SIMULATORS[scenario.controller]
    error = ""
    try:
        _check_tables(scenario, str(run.inputs["tables_sha256"]))
        move = experiments.lever_move(scenario, simulator=simulator)
        push = experiments.tip_push(scenario, simulator=simulator) if "push" in chosen else None
        observer = experiments.observer_separation(scenario, simulator=simulator) if (
            "observer" in chosen and scenario.length_m >= acceptance.OBSERVER_MIN_LENGTH_M) else None
        spectrum = experiments.step_spectrum(scenario) if "spectrum" in chosen else None
        bus = experiments.bus_move(scenario) if experiments.on_bus(scenario) else None
        rows = [judge(figure, scenario.length_m, scenario.payload_kg)
                for figure in [*acceptance.run_figures(move, push, observer, spectrum, scenario.observer),
                               *acceptance.bus_figures(move, bus)]]
    except (UserError, ValueError) as problem:  # the scenario refused, or a figure that cannot be taken
        error = str(problem)
        rows = [judge(figure, scenario.length_m, scenario.payload_kg) for figure in figure_template(scenario.observer)]
    row: Row = {"index": run.index, "key": run.key, "seed": run.seed, **run.inputs}
    row.update((figure_row.figure.key, float(figure_row.figure.value)) for figure_row in rows)
    skipped = tuple(f"{name}." for name in ("push", "observer", "spectrum") if name not in chosen)
    if not experiments.on_bus(scenario):
        skipped += ("bus.",)
    if scenario.length_m < acceptance.OBSERVER_MIN_LENGTH_M:  # as ladder run: not run there
        skipped += ("observer.",)
    verdicts = {f"pass.{figure_row.figure.key}": _verdict(figure_row.status, bool(error),
                                                          figure_row.figure.key.startswith(skipped))
                for figure_row in rows if figure_row.figure.bound is not None}
    row.update(verdicts)
    row["pass"] = not error and all(verdict is not False for verdict in verdicts.values())
    row["error"] = error
    row.update(provenance())
    return row


def _check_tables(scenario: Scenario, expected_sha256: str) -> None:
    """The tables' parameter file is the one the run's key names (its sha256 at the expansion);
    UserError when it changed since."""
    from can_io.files import sha256_of

    path = scenario.tables_path
    if path is not None and path.is_file() and sha256_of(path) != expected_sha256:  # a missing one: resolve()
        raise UserError(f"tables {path}: its content changed since the campaign was expanded (sha256 "
                        f"{expected_sha256[:12]}...); rerun the campaign command")


def _verdict(status: str, failed_to_run: bool, not_run: bool) -> bool | None:
    """True / False: the bound is met or not; None: not defined there or its experiment not run."""
    if not_run:
        return None
    if failed_to_run:
        return False
    return None if status == "n/a" else status == "pass"


@functools.lru_cache(maxsize=2)
def figure_template(observer_variant: str) -> tuple[Figure, ...]:
    """The figures of a run that measured nothing: the same ids, every value NaN (a run that failed)."""
    from tools.run import acceptance, experiments

    nan = math.nan
    runs = {mode: _NanRun() for mode in ("off", "feedforward", "full")}
    move = experiments.MoveFigures(runs,  # type: ignore[arg-type]  # stand-ins: only .scenario is read
                                   {mode: nan for mode in runs}, {mode: nan for mode in runs},
                                   {mode: nan for mode in runs}, {mode: nan for mode in runs})
    return (*acceptance.run_figures(move, None, None, None, observer_variant), *acceptance.bus_figures(move, None))


class _NanRun:
    """The stand-in of a run that did not happen: a scenario at no length and load."""

    scenario = Scenario(length_m=0.0, payload_kg=0.0)


@functools.lru_cache(maxsize=1)
def provenance() -> dict[str, str]:
    """Where the figures come from, the same in every process of one checkout: the project's version,
    sha256 of the code (CODE_FOLDERS' .py, .c and .h files: path, NUL, bytes), of the committed tables
    (as in metrics.json) and of the default parameter file."""
    from plant_emulator.params import DEFAULT_PARAMS_PATH
    from can_io.files import sha256_of
    from tools.run.metrics_file import project_version, tables_sha256

    digest = hashlib.sha256()
    for folder in CODE_FOLDERS:
        for path in sorted((_ROOT / folder).rglob("*")):
            if path.suffix in (".py", ".c", ".h") and path.is_file():
                digest.update(str(path.relative_to(_ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
    return {"provenance.project_version": project_version(), "provenance.code_sha256": digest.hexdigest(),
            "provenance.tables_sha256": tables_sha256(), "provenance.params_sha256": sha256_of(DEFAULT_PARAMS_PATH)}
