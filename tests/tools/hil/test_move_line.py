"""The move line of every plant report: the run's peak |v| and its sway after the reference
stops, as shares of the same scenario run uncontrolled without a bus (tools/hil/output.py)."""
from __future__ import annotations

import dataclasses

import pytest

from tools import cli
from tools.core import metrics
from tools.core.nodes import run_hil
from tools.core.scenario import Scenario, with_changes
from tools.hil import output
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
    report = output.parse_move_line(move_line_of(capsys.readouterr().out))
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


@pytest.mark.parametrize("argv", [["hil", "--realtime"], ["hil", "-i", "udp_multicast", "--bus-kwargs", "port={port}"]],
                         ids=["real time", "two processes"])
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
    assert output.parse_move_line(line) is None


def test_a_run_that_ends_before_the_reference_stops_says_so() -> None:
    """An interrupted run: its truth ends at 3 s, the reference of its scenario stops at 6.51 s."""
    truth = run_hil(with_changes(PAPER, duration_s=3.0)).trajectory
    line = output.move_line(truth, PAPER)
    assert line.endswith("no sway figure after the reference stops: the run ends at 2.99 s, before 6.51 s "
                         "(the reference's stop + delay): lengthen the run")
    assert f"({metrics.peak_of(truth.v):.3f} m of {output.uncontrolled_move(PAPER).peak_m:.3f} m)" in line


def test_without_uncontrolled_sway_there_is_no_share(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["hil", "--profile", "hold", "--duration", "2", "--quiet"]) == 0
    line = move_line_of(capsys.readouterr().out)
    assert line.count("no share of uncontrolled (the uncontrolled run does not sway)") == 2


def test_runs_that_differ_only_on_the_bus_share_one_uncontrolled_run() -> None:
    uncontrolled = output.uncontrolled_move(PAPER)
    on_a_bus = with_changes(PAPER, controller="c", mode="feedforward", jitter_us=50, ecu_output_delay_us=0)
    assert output.uncontrolled_move(on_a_bus) is uncontrolled
    assert output.uncontrolled_move(with_changes(PAPER, payload_kg=100.0)).peak_m != uncontrolled.peak_m


def test_the_move_line_parses_back_to_its_figures() -> None:
    figures = output.MoveReport(14.0, 0.262, 1.87, 0.7, 0.012, 1.634)
    line = ("  plant: move: peak |v| 14.0 % of uncontrolled (0.262 m of 1.870 m), "
            "sway after the reference stops 0.7 % of uncontrolled (0.012 m of 1.634 m)")
    assert output.parse_move_line(f"before\n{line}\nafter") == figures
    assert dataclasses.astuple(figures) == (14.0, 0.262, 1.87, 0.7, 0.012, 1.634)
