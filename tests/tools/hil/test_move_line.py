"""The move line of every plant report: the run's peak |v| and its sway after the reference
stops, as shares of the same scenario run uncontrolled without a bus (tools/hil/move.py), and
the cache of the uncontrolled runs."""
from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from plant_emulator.lever import LeverProfile, named_profile
from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools import cli
from tools.core import metrics
from tools.core.nodes import run_hil
from tools.core.scenario import Scenario, with_changes
from tools.hil import move
from tools.run.experiments import lever_move

PAPER = Scenario()  # the default of `ladder hil`: the paper's lever move


def printed(value: float, decimals: int) -> float:
    """``value`` as the report prints it."""
    return float(f"{value:.{decimals}f}")


def move_line_of(report: str) -> str:
    """The report's move line; it follows the plant line."""
    lines = report.splitlines()
    plant = next(index for index, line in enumerate(lines) if line.startswith("  plant: peak tip deflection"))
    assert lines[plant + 1].startswith("  plant: move: peak |v| ")
    return lines[plant + 1]


def test_ladder_hil_prints_the_figures_of_lever_move_for_its_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["hil", "--quiet"]) == 0
    report = move.parse_move_line(move_line_of(capsys.readouterr().out))
    assert report is not None
    figures = lever_move(PAPER)  # the numbers `ladder run` prints for the same scenario, without a bus
    assert report.uncontrolled_peak_m == printed(figures.peak["off"], 3)
    assert report.uncontrolled_sway_m == printed(figures.residual["off"], 3)
    truth = run_hil(PAPER).trajectory  # the same lock-step run: the same truth to the bit
    stop_s = metrics.reference_stop_time(figures.runs["full"])
    peak, sway = metrics.peak_of(truth.v), metrics.residual_of(truth.t_us * 1e-6, truth.v, stop_s)
    assert (report.peak_m, report.sway_m) == (printed(peak, 3), printed(sway, 3))
    assert report.peak_percent == printed(100 * peak / figures.peak["off"], 1)
    assert report.sway_percent == printed(100 * sway / figures.residual["off"], 1)
    # the fixed-point ECU on the bus moves as the design controller without a bus, to a tenth of a percent
    assert report.peak_percent == pytest.approx(100 * figures.peak_ratio("full"), abs=0.1)
    assert report.sway_percent == pytest.approx(100 * figures.residual_ratio("full"), abs=0.1)
    assert report.peak_percent <= 35.0 and report.sway_percent <= 3.0  # the headline bounds


@pytest.mark.parametrize("argv", [
    ["hil", "--realtime"],
    ["hil", "-i", "udp_multicast", "--bus-kwargs", "port={port}"],
    ["hil", "-i", "udp_multicast", "--bus-kwargs", "port={port}", "--realtime", "--rt-priority", "0"],
], ids=["real time", "two processes", "two processes in real time"])
def test_every_run_path_prints_the_move_line(argv: list[str], udp_port: int,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([word.format(port=udp_port) for word in argv] + ["--duration", "1", "--quiet"]) == 0
    line = move_line_of(capsys.readouterr().out)  # the lever is not yet active at 1 s: nothing sways uncontrolled
    assert ", sway after the reference stops " in line
    assert line.endswith("no share of uncontrolled (the uncontrolled run does not sway)")


def test_a_reference_that_never_stops_is_said_on_the_line_and_the_run_passes(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["hil", "--duration", "2", "--quiet"]) == 0  # the lever is up from 1 s to 3.3 s
    line = move_line_of(capsys.readouterr().out)
    assert line.endswith("no sway figure after the reference stops: the reference does not stop within the run "
                         "(1.99 s): release the lever earlier or lengthen the run (duration_s of the scenario file)")
    assert move.parse_move_line(line) is None


@pytest.mark.parametrize("ran_s", [3.0, 10.0])
def test_a_run_stopped_early_is_compared_over_the_time_it_ran(ran_s: float) -> None:
    """A run stopped at 3 s (the lever still up) or 10 s (after the reference stopped at 6.51 s)."""
    truth = run_hil(with_changes(PAPER, duration_s=ran_s)).trajectory
    line = move.move_line(truth, PAPER)
    assert line == move.move_line(truth, with_changes(PAPER, duration_s=ran_s))
    uncontrolled = move.uncontrolled_move(with_changes(PAPER, duration_s=ran_s))
    assert f"({metrics.peak_of(truth.v):.3f} m of {uncontrolled.peak_m:.3f} m)" in line
    assert (move.parse_move_line(line) is None) == (ran_s < 6.51)
    if ran_s < 6.51:
        assert line.endswith("no sway figure after the reference stops: the reference does not stop within the run "
                             "(2.99 s): release the lever earlier or lengthen the run (duration_s of the scenario file)")


def test_without_uncontrolled_sway_there_is_no_share(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["hil", "--profile", "hold", "--duration", "2", "--quiet"]) == 0
    line = move_line_of(capsys.readouterr().out)
    assert line.count("no share of uncontrolled (the uncontrolled run does not sway)") == 2


def test_runs_that_differ_only_on_the_bus_share_one_uncontrolled_run() -> None:
    uncontrolled = move.uncontrolled_move(PAPER)
    on_a_bus = with_changes(PAPER, controller="c", mode="feedforward", jitter_us=50, ecu_output_delay_us=0)
    assert move.uncontrolled_move(on_a_bus) is uncontrolled
    assert move.uncontrolled_move(with_changes(PAPER, payload_kg=100.0)).peak_m != uncontrolled.peak_m


def test_the_move_line_parses_back_to_its_figures() -> None:
    figures = move.MoveReport(14.0, 0.262, 1.87, 0.7, 0.012, 1.634)
    line = ("  plant: move: peak |v| 14.0 % of uncontrolled (0.262 m of 1.870 m), "
            "sway after the reference stops 0.7 % of uncontrolled (0.012 m of 1.634 m)")
    assert move.parse_move_line(f"before\n{line}\nafter") == figures
    assert dataclasses.astuple(figures) == (14.0, 0.262, 1.87, 0.7, 0.012, 1.634)


def test_the_uncontrolled_figures_are_kept_on_disk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = move.uncontrolled_move(PAPER, tmp_path)
    (kept,) = tmp_path.glob("*.json")
    move._uncontrolled_move.cache_clear()  # a new process: only the file is left
    monkeypatch.setattr(move, "run_uncontrolled", lambda scenario: pytest.fail("the uncontrolled run ran again"))
    assert move.uncontrolled_move(PAPER, tmp_path) == first
    assert kept.name == f"{move.cache_key(with_changes(PAPER, mode='off'))}.json"


def test_a_damaged_or_unwritable_cache_is_ignored(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    made = move.UncontrolledMove(1.0, 6.51, 0.5)
    monkeypatch.setattr(move, "run_uncontrolled", lambda scenario: made)
    damaged = tmp_path / f"{move.cache_key(with_changes(PAPER, mode='off'))}.json"
    damaged.write_text('{"peak_m": 1.0, "stop')
    move._uncontrolled_move.cache_clear()
    assert move.uncontrolled_move(PAPER, tmp_path) == made
    assert move.UncontrolledMove(**json.loads(damaged.read_text())) == made  # written anew
    damaged.write_text('{"peak_m": "1.0", "stop_s": 6.51, "residual_m": 0.5, "no_stop": ""}')  # edited by hand
    move._uncontrolled_move.cache_clear()
    assert move.uncontrolled_move(PAPER, tmp_path) == made
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("")
    assert move.uncontrolled_move(PAPER, not_a_folder) == made  # figures, and no cache


def test_the_cache_key_follows_the_parameter_file_and_the_sources(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    params = tmp_path / "plant.toml"
    shutil.copy(DEFAULT_PARAMS_PATH, params)
    scenario = with_changes(PAPER, mode="off", params_path=params)
    before = move.cache_key(scenario)
    params.write_text(params.read_text() + "\n# edited\n")
    assert move.cache_key(scenario) != before
    (tmp_path / "src").mkdir()
    source = tmp_path / "src" / "model.py"
    source.write_text("GAIN = 1\n")
    monkeypatch.setattr(move, "ROOT", tmp_path)
    monkeypatch.setattr(move, "CACHE_SOURCES", ("src",))
    before = move.cache_key(scenario)
    source.write_text("GAIN = 2\n")
    assert move.cache_key(scenario) != before


def test_a_lever_profile_object_is_keyed_by_its_content() -> None:
    """A scenario file's lever is a profile object: two equal ones share a key, whatever their address."""
    paper = named_profile("paper_raise_65_71")
    copy = LeverProfile(paper.name, paper.points, paper.duration_us, paper.start_angle_deg)
    shorter = LeverProfile(paper.name, paper.points[:-1], paper.duration_us, paper.start_angle_deg)
    key = move.cache_key(with_changes(PAPER, lever=paper))
    assert key == move.cache_key(with_changes(PAPER, lever=copy)) != move.cache_key(with_changes(PAPER, lever=shorter))
