"""Control metrics from traces: the definitions on known signals, the paper's move over the HIL
bus against the plant's truth and the no-bus figures, and `trace report --control`."""
from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant_emulator.lever import LeverPoint, LeverProfile
from test_trace_control_support import PAPER_MOVE_S, hil_run, hil_trace, read_candump, write_frames
from tools import cli
from tools.core import metrics
from tools.run.experiments import DEFAULT_PUSH
from tools.trace.analyse import decode_trace
from tools.trace.control import REFERENCE_SETTLE_S, control_report, detect_moves, free_decay, settling_time_s
from tools.trace.outputs import write_trace_report
from tools.trace.report import CONTROL_SCHEMA
from tools.trace.signals import Series, TraceSignals, schedule_modes

CONTROL_KEYS = {"schema", "sway_source", "length_m", "payload_kg", "f0_schedule_hz", "f1_schedule_hz", "period0_s",
                "spectrum", "moves", "notes"}
MOVE_KEYS = {"index", "detected_by", "start_s", "release_s", "stop_s", "end_s", "period0_s", "move_deg", "peak_during_m",
             "peak_after_m", "first_swing_m", "settling_periods", "damping_ratio", "log_decrement", "decay_extrema",
             "tracking_delay_s"}
F0_HZ = 0.3166


def paper_move(mode: str) -> tuple[Path, object]:
    return hil_run(f"paper_{mode}", mode=mode, duration_s=PAPER_MOVE_S)


def decaying(zeta: float, seconds: float = 20.0, noise_m: float = 0.0, seed: int = 0) -> Series:
    """A decay of a mode at F0_HZ from 1 m at t = 1 s (the record starts before its first
    peak), sampled every 10 ms, with a 2 % overtone at 4.8 f0 and white noise."""
    t = np.arange(0.0, seconds, 0.01)
    omega, tau = 2 * math.pi * F0_HZ, t - 1.0
    v = np.exp(-zeta * omega * tau) * np.cos(omega * math.sqrt(1 - zeta**2) * tau)
    v += 0.02 * np.exp(-0.08 * 4.8 * omega * tau) * np.sin(4.8 * omega * tau)
    return Series(t, v + noise_m * np.random.default_rng(seed).standard_normal(t.size))


@pytest.mark.parametrize("zeta", [0.01, 0.02, 0.1, 0.3, 0.55])
def test_free_decay_measures_a_known_damping_ratio(zeta: float) -> None:
    decay = free_decay(decaying(zeta, noise_m=0.002), 1 / F0_HZ)
    assert decay is not None and decay.extrema >= 2
    assert decay.damping_ratio == pytest.approx(zeta, rel=0.08, abs=0.004)
    assert decay.log_decrement == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta**2), rel=0.08, abs=0.03)


def test_noise_alone_is_no_decay() -> None:
    assert free_decay(Series(np.arange(0, 20, 0.01), np.zeros(2000)), 1 / F0_HZ) is None
    noise = decaying(0.02, noise_m=0.0005)
    assert free_decay(Series(noise.t, noise.value * 1e-4), 1 / F0_HZ) is None  # below the 1 mm floor


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=60), st.floats(0.01, 1.5), st.integers(0, 59))
def test_settling_time_is_the_run_metrics_definition(values: list[float], threshold: float, start: int) -> None:
    t = np.arange(len(values)) * 0.01
    v = np.array(values)
    after = float(t[min(start, len(t) - 1)])
    run_like = SimpleNamespace(t=t, v=v)  # tools.core.metrics.settling_time reads only t and v
    expected = _settling_by_definition(t, v, threshold, after)
    assert settling_time_s(Series(t, v), threshold, after) == expected == metrics.settling_time(run_like, threshold,
                                                                                                 after)


def _settling_by_definition(t: np.ndarray, v: np.ndarray, threshold: float, after_s: float) -> float:
    """docs/controller.md read literally: the first sample from which |v| stays below the
    threshold to the end, counted from after_s (0 when it already does, inf if never)."""
    later = [(float(ti), float(vi)) for ti, vi in zip(t, v) if ti >= after_s]
    for n, (ti, _) in enumerate(later):
        if all(abs(vk) < threshold for _, vk in later[n:]):
            return 0.0 if n == 0 else ti - after_s
    return math.inf


def test_schedule_modes_match_the_design_notes() -> None:
    for length, payload, f0, f1 in ((53.2, 300.0, 0.317, 1.530), (40.0, 300.0, 0.466, 2.612), (30.0, 300.0, 0.659, 4.677)):
        modes = schedule_modes(length, payload)
        assert modes.f0_hz == pytest.approx(f0, rel=0.02) and modes.f1_hz == pytest.approx(f1, rel=0.03)
    assert schedule_modes(15.0, 0.0).f1_hz == pytest.approx(10.0, rel=1e-6)  # the overtone model's clamp


def _signals(lever: np.ndarray | None, at_rest: np.ndarray | None, step: float = 0.01) -> TraceSignals:
    def series(values: np.ndarray | None) -> Series | None:
        return None if values is None else Series(np.arange(len(values)) * step, values.astype(float))

    length = len(lever if lever is not None else at_rest)
    return TraceSignals(duration_s=(length - 1) * step, length_m=53.2, payload_kg=300.0, lever_active=series(lever),
                        angle_deg=None, strain_microstrain=None, strain_m=None, v0_hat_m=None, gyro_deg_s=None,
                        z1_ref_deg=None, reference_at_rest=series(at_rest))


def test_moves_from_the_lever_merge_while_the_reference_moves() -> None:
    lever = np.zeros(3000)
    lever[100:200] = lever[250:300] = 1  # a second push before the reference stopped: one move
    lever[1500:1600] = 1                 # later: a move of its own
    moves = detect_moves(_signals(lever, None))
    assert [(m.start_s, m.release_s) for m in moves] == [(1.0, 3.0), (15.0, 16.0)]
    assert [m.stop_s for m in moves] == pytest.approx([3.0 + REFERENCE_SETTLE_S, 16.0 + REFERENCE_SETTLE_S])
    assert [m.end_s for m in moves] == pytest.approx([15.0, 29.99])
    at_rest = np.ones(3000)
    at_rest[100:500] = at_rest[1500:] = 0
    with_reference = detect_moves(_signals(lever, at_rest))
    assert with_reference[0].stop_s == 5.0 and with_reference[1].stop_s is None  # the reference never rests after 16 s
    still_moving = lever.copy()
    still_moving[2900:] = 1
    assert detect_moves(_signals(still_moving, None))[-1].release_s is None


def test_moves_from_the_reference_alone() -> None:
    at_rest = np.ones(1000)
    at_rest[200:420] = 0
    (move,) = detect_moves(_signals(None, at_rest))
    assert (move.start_s, move.release_s, move.stop_s, move.detected_by) == (2.0, None, 4.2, "reference")


def test_paper_move_over_the_bus_matches_the_plant_and_the_no_bus_figures() -> None:
    reports = {}
    for mode in ("off", "full"):
        path, result = paper_move(mode)
        truth_peak = float(np.max(np.abs(result.trajectory.v)))
        columns = decode_trace(path)
        for source in ("strain", "v0_hat"):
            report = control_report(columns, source)
            (move,) = report.moves
            # (5.98 deg: the cruise is looked up at the reference's angle, below 67.5 deg under the full rate)
            assert move.move.detected_by == "lever" and move.move_deg == pytest.approx(6.0, abs=0.02)
            assert move.move.start_s == pytest.approx(1.0, abs=0.02)
            assert move.move.stop_s == pytest.approx(move.move.release_s + REFERENCE_SETTLE_S, abs=0.02)
            # sensed sway vs the plant's true v = v0 + v1: both sensors see v0 (the strain gauge v0 + 3.3 v1,
            # with 4 mm noise), so up to 3.3 % apart here
            assert move.peak_during_m == pytest.approx(truth_peak, rel=0.04, abs=0.03)
            reports[mode, source] = move
    for source in ("strain", "v0_hat"):
        off, full = reports["off", source], reports["full", source]
        assert 0.11 <= full.peak_during_m / off.peak_during_m <= 0.18          # 14.0 % without the bus
        assert full.peak_after_m / off.peak_after_m <= 0.03                  # residual under 3 %
        assert off.decay.damping_ratio == pytest.approx(0.02, abs=0.003)     # the plant's derived D0
        # the controlled sway follows the reference's acceleration: below 10 % of its peak (at the
        # start) once the reference has stopped, 1.67 T0 after the peak; uncontrolled never
        assert off.settling_periods is None and full.settling_periods < 2.0
        assert abs(full.tracking_delay_s) < 0.05 and off.tracking_delay_s < -0.3
    assert reports["full", "v0_hat"].decay is None  # the residual is gone within half a period: nothing to fit


def test_tip_push_damping_with_and_without_the_feedback() -> None:
    hold = LeverProfile("hold", [LeverPoint(0, 0.0, False), LeverPoint(500_000, 0.0, True)], 10_000_000, 65.0)
    windows = {}
    for mode in ("off", "full"):
        trace = hil_trace(f"push_{mode}", mode=mode, lever=hold, disturbances=(DEFAULT_PUSH,), duration_s=10.0)
        (windows[mode],) = control_report(decode_trace(trace), "v0_hat").moves
    off, full = windows["off"], windows["full"]
    assert off.move.detected_by == "none" and off.decay.damping_ratio == pytest.approx(0.02, abs=0.005)
    assert 0.4 <= full.decay.damping_ratio <= 0.65  # k3 is scheduled for 0.55 on the error cubic's pair
    assert off.settling_periods is None and full.settling_periods <= 1.0
    assert full.peak_after_m < 0.7 * off.peak_after_m


def test_spectral_peaks_of_the_uncontrolled_move() -> None:
    report = control_report(decode_trace(paper_move("off")[0]))
    for peaks in (report.gyro_peaks, report.strain_peaks):
        f0, f1 = peaks
        assert f0.frequency_hz == pytest.approx(report.modes.f0_hz, rel=0.03)
        assert f1.frequency_hz == pytest.approx(report.modes.f1_hz, rel=0.03)
    assert report.strain_peaks[0].amplitude > 30 * report.strain_peaks[1].amplitude  # the base sees mode 1 little
    controlled = control_report(decode_trace(paper_move("full")[0]))
    assert controlled.gyro_peaks[0] is None  # damped: no resonance peak at f0, only the move's own spectrum


def test_report_control_section_files_and_stable_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace, out, page = paper_move("full")[0], tmp_path / "out", tmp_path / "page.html"
    assert cli.main(["trace", "report", str(trace), "--control", "--out", str(out), "--html", str(page),
                     "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "control  sway from the ECU's observer estimate v0_hat" in text and "peak during m" in text
    name = trace.name
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{name}.report.{suffix}" for suffix in ("txt", "json", "fig7_cage_angle.png", "fig8_sway.png", "spectrum.png"))
    assert all((out / f"{name}.report.{s}").read_bytes().startswith(b"\x89PNG")
               for s in ("fig8_sway.png", "spectrum.png"))
    document = json.loads((out / f"{name}.report.json").read_text())
    control = document["control"]
    assert set(control) == CONTROL_KEYS and control["schema"] == CONTROL_SCHEMA
    assert set(control["spectrum"]) == {"gyro_deg_s", "strain_microstrain"}
    assert [set(move) for move in control["moves"]] == [MOVE_KEYS]
    assert control["moves"][0]["peak_during_m"] == pytest.approx(0.264, abs=0.01)
    html = page.read_text()
    assert html.count('src="data:image/png;base64,') == 3 and "http" not in html
    assert (out / f"{name}.report.txt").read_text() == text


def test_write_trace_report_for_ladder_run(tmp_path: Path) -> None:
    written, report = write_trace_report(paper_move("off")[0], tmp_path / "run")
    assert list(report.sections) == ["Bus", "Control"] and len(report.figures) == 3  # for ladder run's page
    assert {path.suffix for path in written} == {".txt", ".json", ".png", ".html"} and len(written) == 6
    assert all(path.is_file() and path.parent == tmp_path / "run" for path in written)
    assert json.loads(next(p for p in written if p.suffix == ".json").read_text())["control"]["moves"][0][
        "settling_periods"] is None


def test_idle_trace_is_one_window(tmp_path: Path) -> None:
    report = control_report(decode_trace(hil_trace("idle", lever="idle", duration_s=3.0)))
    (window,) = report.moves
    assert window.move.detected_by == "none" and window.peak_during_m is None and window.tracking_delay_s is None
    assert window.peak_after_m is not None and report.notes[0].startswith("no move")


def test_trace_without_a_sway_signal_is_refused_and_nothing_written(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    frames = [f for f in read_candump(paper_move("full")[0]) if f[1] in (0x110, 0x108)]  # lever and encoder only
    trace = write_frames(tmp_path / "sensors.log", frames)
    out = tmp_path / "out"
    assert cli.main(["trace", "report", str(trace), "--control", "--out", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("ladder trace: error: ") and "need a sway signal" in error and "\n" not in error
    assert not out.exists()
    assert cli.main(["trace", "report", str(trace), "--control", "--sway-source", "strain",
                     "--html", str(tmp_path / "p.html"), "--quiet"]) == 2
    assert "try --sway-source auto" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sensors.log"]
    # by default the report leaves the control section out and says why
    assert cli.main(["trace", "report", str(trace), "--quiet"]) == 0
    assert "control metrics: left out (the control metrics need a sway signal" in capsys.readouterr().out


def test_fig7_draws_the_reference_from_its_anchoring_not_the_zeros_of_init() -> None:
    from tools.trace.plots import anchored
    from tools.trace.signals import Series

    reference = Series(np.arange(5) * 0.01, np.array([0.0, 0.0, 65.0, 65.1, 0.0]))
    drawn = anchored(reference)
    np.testing.assert_array_equal(drawn.value, [65.0, 65.1, 0.0])  # a later 0 is a reference value
    np.testing.assert_array_equal(drawn.t, [0.02, 0.03, 0.04])
    assert anchored(None) is None and len(anchored(Series(np.zeros(3), np.zeros(3))).t) == 0
