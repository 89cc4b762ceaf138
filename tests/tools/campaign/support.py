"""Test helpers of the campaign engine: small campaigns and fake evaluate functions.

The fake evaluations are module-level functions (dask workers import them by name: this folder is
on their ``PYTHONPATH``) and deterministic functions of the run's inputs and seed, with the column
kinds of a real row: ints, floats (NaN where a figure is not run), bools, None where a bound is not
defined, strings.
"""
from __future__ import annotations

import tools  # noqa: F401 (BLAS threads, the builds: as every entry point)

import os
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tools.campaign.runs import Campaign, Run

#: this folder (the workers' PYTHONPATH has it)
HERE = Path(__file__).resolve().parent
#: wall seconds a slow evaluation sleeps (so that a kill lands in the middle of a campaign)
SLOW_S = 0.25
#: the environment variable naming the file where slow_evaluate logs the runs it starts
STARTS_VARIABLE = "LADDER_TEST_CAMPAIGN_STARTS"
#: the run that failing_evaluate raises for
FAILING_INDEX = 3


def small_campaign(count: int = 12, name: str = "small", source_sha256: str = "a" * 64) -> Campaign:
    """A campaign of ``count`` runs over length, payload and stiffness."""
    runs = []
    for index in range(count):
        stiffness = (0.9, 1.0, 1.1)[index % 3]
        runs.append(Run.of(index, {"length_m": 20.0 + 10.0 * (index // 4 % 4), "payload_kg": (0.0, 300.0)[index // 3 % 2],
                                   "stiffness_factor": stiffness, "lever": "raise", "sample": index // 16,
                                   "uncertainty": f"stiffness x{stiffness:.2f}"}))
    return Campaign(name, source_sha256, tuple(runs))


def quick_evaluate(run: Run) -> dict[str, object]:
    """A row of ``run``: its identity, inputs, figures drawn from its seed, passes and provenance."""
    rng = np.random.default_rng(run.seed)
    peak = float(rng.uniform(0.1, 0.5))
    observer = float(rng.uniform(1.0, 9.0)) if float(run.inputs["length_m"]) >= 40.0 else float("nan")
    passes = {"pass.move.peak_ratio.full": peak <= 0.35,
              "pass.observer.improvement.mimo": None if observer != observer else observer >= 5.0}
    return {"index": run.index, "key": run.key, "seed": run.seed, **run.inputs,
            "move.peak_ratio.full": np.float64(peak), "observer.improvement.mimo": observer,
            "push.settle_periods": int(rng.integers(1, 4)), **passes,
            "pass": all(value is not False for value in passes.values()),
            "provenance.tables_sha256": "0" * 64,
            # the build choice: equal rows show that the workers run what this process runs
            "provenance.interpreted": os.environ.get("LADDER_INTERPRETED", "")}


def slow_evaluate(run: Run) -> dict[str, object]:
    """:func:`quick_evaluate` after :data:`SLOW_S` s; first appends "PID KEY" to the file that the
    environment variable :data:`STARTS_VARIABLE` names, if any (which process started which run)."""
    starts = os.environ.get(STARTS_VARIABLE)
    if starts:
        with open(starts, "a", encoding="utf-8") as log:
            log.write(f"{os.getpid()} {run.key}\n")
    time.sleep(SLOW_S)
    return quick_evaluate(run)


def failing_evaluate(run: Run) -> dict[str, object]:
    """:func:`quick_evaluate`, except for the run at :data:`FAILING_INDEX`, which raises."""
    if run.index == FAILING_INDEX:
        raise RuntimeError("the plant diverged")
    return quick_evaluate(run)


def fake_parts(count: int, evaluate: Callable[[Run], dict[str, object]],
               reports: list[tuple[Path, Path]]) -> dict[str, types.ModuleType]:
    """Modules standing in for the verb's other parts (name -> module, for ``sys.modules``): the spec
    loads small_campaign(count) whatever the file, ``evaluate`` evaluates the runs, the report records
    its calls in ``reports`` and returns the report.html path."""
    def write_report(runs: Path, out: Path, name: str) -> list[Path]:
        reports.append((runs, out))
        return [out / "pass_maps.png", out / "report.html"]

    parts = {"tools.campaign.spec": {"load_spec": lambda path: small_campaign(count)},
             "tools.campaign.evaluate": {"evaluate": evaluate},
             "tools.campaign.report": {"write_report": write_report}}
    modules = {}
    for name, functions in parts.items():
        modules[name] = types.ModuleType(name)
        vars(modules[name]).update(functions)
    return modules
