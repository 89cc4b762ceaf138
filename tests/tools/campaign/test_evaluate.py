"""One run -> one row: the scenario of a run's inputs (and its scenario file), ladder run's figures
with the run's controller, the verdicts, and the same row bit for bit in another process."""
from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from can_io.nodes.plant import FrameFault
from plant_emulator.disturbances import LoadStep, TipForce
from tools.campaign.evaluate import GUST_START_S, LOAD_STEP_AT_S, SIMULATORS, evaluate, scenario_of
from tools.campaign.spec import load_spec
from tools.core.scenario import Scenario
from tools.core.scenario_file import load_scenario, scenario_text
from tools.run.acceptance import RESIDUAL_MAX_M, RESIDUAL_MAX_RATIO
from toolchain_support import require_toolchain

ROOT = Path(__file__).resolve().parents[3]

SPEC = """
name = "small"
experiments = ["move"]
[grid]
length_m = [53.2]
controller = ["{controller}"]
stiffness_factor = [0.9]
gust_n = [400.0]
load_step_kg = [-100.0]
noise_factor = [1.5]
gyro_bias_rad_s = [0.001]
fault = ["strain_drift"]
[faults.strain_drift]
sensor = "strain"
kind = "drift"
start_s = 4.0
end_s = 9.0
value = 0.5
"""


def _run(tmp_path: Path, controller: str = "design"):
    path = tmp_path / "small.toml"
    path.write_text(SPEC.format(controller=controller), encoding="utf-8")
    return load_spec(path).runs[0]


def test_the_scenario_of_a_run_carries_every_input_and_its_file_reads_back_the_same(tmp_path):
    run = _run(tmp_path)
    scenario = scenario_of(run)
    assert scenario.seed == run.seed and scenario.length_m == 53.2 and scenario.controller == "design"
    assert scenario.stiffness_factor == 0.9 and scenario.noise_factor == 1.5 and scenario.gyro_bias_rad_s == 0.001
    gust, step = scenario.disturbances
    assert isinstance(gust, TipForce) and gust.peak_n == 400.0 and gust.start_us == GUST_START_S * 1e6
    assert isinstance(step, LoadStep) and step.payload_kg == 200.0 and step.at_us == LOAD_STEP_AT_S * 1e6
    (fault,) = scenario.sensor_faults
    assert (fault.sensor, fault.kind, fault.start_s, fault.end_s, fault.value) == ("strain", "drift", 4.0, 9.0, 0.5)
    file = tmp_path / "worst.toml"
    file.write_text(scenario_text(scenario, "worst"), encoding="utf-8")
    name, loaded = load_scenario(file)
    assert name == "worst" and loaded.lever.name == scenario.lever  # a named profile reads back as that profile
    assert dataclasses.replace(loaded, lever=scenario.lever) == scenario


def test_the_row_has_every_input_figure_and_verdict_and_the_residual_passes_by_either_bound(tmp_path):
    run = _run(tmp_path)
    row = evaluate(run)
    assert (row["index"], row["key"], row["seed"]) == (run.index, run.key, run.seed)
    assert all(row[name] == value for name, value in run.inputs.items())
    assert row["error"] == "" and all(isinstance(row[name], str) and row[name] for name in row
                                      if name.startswith("provenance."))
    peak, ratio, residual_m = row["move.peak_ratio.full"], row["move.residual_ratio.full"], row["move.residual_m.full"]
    assert 0.0 < peak < 1.0 and 0.0 < ratio < 1.0 and 0.0 < residual_m < 1.0
    assert row["pass.move.peak_ratio.full"] == (peak <= 0.35)
    # at 53.2 m the ratio is judged: the residual passes when the ratio or the metres meet their bound
    either = ratio <= RESIDUAL_MAX_RATIO or residual_m <= RESIDUAL_MAX_M
    assert row["pass.move.residual_ratio.full"] == row["pass.move.residual_m.full"] == either
    # experiments not run: NaN figures, no verdict
    assert math.isnan(row["push.settle_periods"]) and row["pass.push.settle_periods"] is None
    assert math.isnan(row["observer.improvement.mimo"]) and row["pass.observer.improvement.mimo"] is None
    verdicts = [value for name, value in row.items() if name.startswith("pass.")]
    assert row["pass"] == all(verdict is not False for verdict in verdicts)


def test_a_run_that_cannot_be_evaluated_gives_the_same_columns_and_fails(tmp_path, monkeypatch):
    from tools.campaign import evaluate as module
    from tools.errors import UserError

    run = _run(tmp_path)
    good = evaluate(run)

    def refuse(scenario):
        raise UserError("scenario: refused")

    monkeypatch.setitem(module.SIMULATORS, "design", refuse)
    bad = evaluate(run)
    assert list(bad) == list(good) and bad["error"] == "scenario: refused" and bad["pass"] is False
    assert math.isnan(bad["move.peak_ratio.full"]) and bad["pass.move.peak_ratio.full"] is False


def _row_text(row) -> str:
    return json.dumps({name: repr(value) for name, value in row.items()}, sort_keys=True)


@pytest.mark.parametrize("controller", ["fixed"])
def test_a_run_gives_the_same_row_bit_for_bit_in_another_process(tmp_path, controller):
    run = _run(tmp_path, controller)
    here = _row_text(evaluate(run))
    code = ("import sys, json; from pathlib import Path; from tools.campaign.spec import load_spec; "
            "from tools.campaign.evaluate import evaluate; "
            "row = evaluate(load_spec(Path(sys.argv[1])).runs[0]); "
            "print(json.dumps({k: repr(v) for k, v in row.items()}, sort_keys=True))")
    there = subprocess.run([sys.executable, "-c", code, str(tmp_path / "small.toml")], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.strip()
    assert there == here


def test_the_c_controller_runs_the_c_twin_bit_for_bit_like_the_fixed_point_cycle():
    require_toolchain("gcc", ("-O2",))
    scenario = Scenario(length_m=30.0, seed=3, duration_s=6.0)
    c_run, python_run = SIMULATORS["c"](scenario), SIMULATORS["fixed"](scenario)
    assert np.array_equal(c_run.valve, python_run.valve) and np.array_equal(c_run.v, python_run.v)
    assert np.count_nonzero(python_run.valve) > 100  # the controller acts


def test_a_scenario_file_refuses_a_sensor_fault_that_ends_before_it_starts(tmp_path):
    from plant_emulator.config import ConfigError

    file = tmp_path / "bad.toml"
    file.write_text('[[sensor_fault]]\nsensor = "gyro"\nkind = "stuck"\nstart_s = 3.0\nend_s = 2.0\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad.toml: sensor_fault\[0\]: sensor fault: start_s = 3.0 must be >= 0 "
                                          r"and before end_s = 2.0"):
        load_scenario(file)


BUS = """
name = "bus"
experiments = ["move"]
[grid]
length_m = [40.0]
controller = ["fixed"]
bus_fault = ["late", "gyro_silent"]
[bus_faults.late]
message = "HandLever"
kind = "repeat"
start_s = 19.9
[bus_faults.gyro_silent]
message = "TipGyro"
kind = "silent"
start_s = 2.0
end_s = 2.3
"""


def test_a_bus_fault_runs_the_controlled_move_over_the_lock_step_bus_with_the_moves_bounds(tmp_path):
    path = tmp_path / "bus.toml"
    path.write_text(BUS, encoding="utf-8")
    late, silent = (evaluate(run) for run in load_spec(path).runs)
    # a fault after the move changes nothing of it: the bus run's figures are the loop's, within the bus's timing
    assert late["bus.peak_ratio.full"] == pytest.approx(late["move.peak_ratio.full"], rel=0.01)
    assert late["bus.residual_m.full"] == pytest.approx(late["move.residual_m.full"], abs=5e-4)
    assert late["pass.bus.peak_ratio.full"] is True and late["pass.bus.residual_m.full"] is True
    # the gyro silent for 0.3 s during the move: the ECU's fault state ends the damping
    assert silent["bus.residual_m.full"] > 10 * late["bus.residual_m.full"]
    assert silent["pass.bus.residual_m.full"] is False and silent["pass"] is False
    assert silent["uncertainty"] == "bus fault gyro_silent"
    scenario = scenario_of(load_spec(path).runs[1])
    file = tmp_path / "silent.toml"
    file.write_text(scenario_text(scenario, "silent"), encoding="utf-8")
    assert load_scenario(file)[1].faults == scenario.faults == (FrameFault("TipGyro", "silent", 2_000_000, 2_300_000),)
    assert list(late) == list(silent)


BUS_NOISE = """
name = "bus_noise"
experiments = ["move"]
[grid]
length_m = [40.0]
controller = ["fixed"]
bus_fault = ["none", "gyro_loss"]
jitter_us = [0, 3000]
error_frames_per_s = [0.0, 100.0]
[bus_faults.gyro_loss]
message = "TipGyro"
kind = "loss"
start_s = 0.0
rate = 0.05
"""


def test_a_loss_rate_jitter_and_error_frames_run_the_move_over_the_bus_and_are_reproduced_by_the_file(tmp_path):
    path = tmp_path / "bus_noise.toml"
    path.write_text(BUS_NOISE, encoding="utf-8")
    runs = load_spec(path).runs
    # none / errors / jitter / jitter+errors / loss / loss+errors / loss+jitter / all three
    chosen = [runs[0], runs[1], runs[2], runs[4], runs[7]]
    clean, errors, jitter, loss, every = (evaluate(run) for run in chosen)
    assert math.isnan(clean["bus.peak_ratio.full"]) and clean["pass.bus.peak_ratio.full"] is None
    for row in (errors, jitter, loss, every):
        # 5 % of the gyro frames lost, 3 ms jitter, 100 error frames/s: the damping is kept within the bounds
        assert row["bus.peak_ratio.full"] == pytest.approx(row["move.peak_ratio.full"], rel=0.1)
        assert row["pass.bus.peak_ratio.full"] is True and row["pass.bus.residual_m.full"] is True
    assert len({row["bus.residual_m.full"] for row in (errors, jitter, loss, every)}) == 4  # each changes the run
    assert json.dumps(every) == json.dumps(evaluate(chosen[-1]))  # deterministic: the seed derives from the key
    scenario = scenario_of(chosen[-1])
    assert scenario.jitter_us == 3000 and scenario.error_frames_per_s == 100.0
    assert scenario.faults == (FrameFault("TipGyro", "loss", 0, None, 0.05),)
    file = tmp_path / "every.toml"
    file.write_text(scenario_text(scenario, "every"), encoding="utf-8")
    assert dataclasses.replace(load_scenario(file)[1], lever=scenario.lever) == scenario


def test_a_tables_file_gives_the_runs_tables_apart_from_its_plant_and_a_changed_one_is_refused(tmp_path):
    """tables = FILE: the scenario's tables are FILE's, its plant the run's (stiffness x0.9); the
    worst-case file carries them; a file edited after the expansion gives an error row, not a run on it."""
    from plant_emulator.params import DEFAULT_PARAMS_PATH

    tables = tmp_path / "identified.toml"
    tables.write_text(DEFAULT_PARAMS_PATH.read_text().replace("stiffness_scale = 1.0", "stiffness_scale = 0.9"))
    path = tmp_path / "small.toml"
    path.write_text('name = "t"\nexperiments = ["move"]\n[grid]\nlength_m = [30.0]\n'
                    'stiffness_factor = [0.9]\ntables = ["identified.toml"]\n', encoding="utf-8")
    (run,) = load_spec(path).runs
    scenario = scenario_of(run)
    assert scenario.tables == tables.resolve() and scenario.params_path is None and scenario.stiffness_factor == 0.9
    file = tmp_path / "worst.toml"
    file.write_text(scenario_text(scenario, "worst"), encoding="utf-8")
    assert dataclasses.replace(load_scenario(file)[1], lever=scenario.lever) == scenario
    tables.write_text(tables.read_text() + "\n# edited\n")
    row = evaluate(run)
    assert "its content changed since the campaign was expanded" in row["error"] and row["pass"] is False
