"""A worst case of a campaign's report is reproduced by the one command the report prints:
``ladder campaign`` -> report -> ``ladder run --scenario worst/....toml --controller fixed`` gives every
figure of the run's row, bit for bit (metrics.json against runs.parquet), the bus faults' figures
included."""
from __future__ import annotations

import json
import math
import shlex
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tools.cli import main

SPEC = """\
name = "one"
experiments = ["move", "push", "observer"]
[grid]
length_m = [40.0]
payload_kg = [0.0]
stiffness_factor = [0.9]
controller = ["fixed"]
"""


@pytest.mark.slow
def test_the_worst_case_command_reproduces_the_row(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "one.toml"
    spec.write_text(SPEC, encoding="utf-8")
    out = tmp_path / "campaign"
    # 0: every bound holds at 40 m, x0.9 (the strain-gain estimate; before it the observer's failed)
    assert main(["campaign", str(spec), "--out", str(out), "--serial", "--quiet"]) == 0
    row = pq.read_table(out / "runs.parquet").to_pylist()[0]
    commands = [line.strip() for line in (out / "summary.txt").read_text(encoding="utf-8").splitlines()
                if line.strip().startswith("ladder run --scenario")]
    observer = [command for command in commands if "/observer.improvement.mimo-" in command]
    assert len(observer) == 1, commands  # one run: every figure's worst case is it, one file a figure
    words = shlex.split(observer[0])
    assert words[-2:] == ["--controller", "fixed"]
    capsys.readouterr()
    assert main([*words[1:], "--no-plots", "--quiet", "--out", str(tmp_path / "rerun")]) == 0
    figures = json.loads((tmp_path / "rerun" / "metrics.json").read_text(encoding="utf-8"))["figures"]
    compared = [name for name in figures if name in row and isinstance(row[name], float) and not math.isnan(row[name])]
    assert {"move.peak_ratio.full", "move.residual_m.full", "push.settle_periods",
            "observer.improvement.mimo"} <= set(compared)
    for name in compared:
        assert figures[name]["value"] == row[name], name
        verdict = row.get(f"pass.{name}")
        if verdict is not None:
            assert (figures[name]["status"] == "pass") == verdict, name


BUS_SPEC = """\
name = "lossy"
experiments = ["move"]
[grid]
length_m = [45.0]
payload_kg = [0.0]
controller = ["fixed"]
bus_fault = ["strain_loss"]
[bus_faults.strain_loss]
message = "StrainGauge"
kind = "loss"
start_s = 0.0
rate = 0.2
"""


@pytest.mark.slow
def test_a_bus_fault_run_reproduces_its_bus_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "lossy.toml"
    spec.write_text(BUS_SPEC, encoding="utf-8")
    out = tmp_path / "campaign"
    main(["campaign", str(spec), "--out", str(out), "--serial", "--quiet"])
    row = pq.read_table(out / "runs.parquet").to_pylist()[0]
    assert not math.isnan(row["bus.residual_m.full"]) and not row["error"]
    command = next(line.strip() for line in (out / "summary.txt").read_text(encoding="utf-8").splitlines()
                   if line.strip().startswith("ladder run --scenario") and "/move.peak_ratio.full-" in line)
    capsys.readouterr()
    main([*shlex.split(command)[1:], "--no-plots", "--quiet", "--out", str(tmp_path / "rerun")])
    table = capsys.readouterr().out
    assert "over the bus with frame faults" in table
    figures = json.loads((tmp_path / "rerun" / "metrics.json").read_text(encoding="utf-8"))["figures"]
    for name in ("bus.peak_ratio.full", "bus.residual_m.full", "move.residual_m.full"):
        assert figures[name]["value"] == row[name], name
        assert (figures[name]["status"] == "pass") == row[f"pass.{name}"], name
    assert figures["bus.residual_m.full"]["value"] != figures["move.residual_m.full"]["value"]  # the loss acts


def test_a_run_without_bus_faults_has_no_bus_figures(tmp_path: Path) -> None:
    from tools.core.scenario import Scenario
    from tools.run import experiments

    assert not experiments.on_bus(Scenario())
    scenario = tmp_path / "plain.toml"
    scenario.write_text("length_m = 20.0\n", encoding="utf-8")
    assert main(["run", "--scenario", str(scenario), "--no-plots", "--quiet", "--out", str(tmp_path / "run")]) == 0
    figures = json.loads((tmp_path / "run" / "metrics.json").read_text(encoding="utf-8"))["figures"]
    assert not any(name.startswith("bus.") for name in figures)
