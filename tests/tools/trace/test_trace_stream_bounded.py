"""The streamed control section holds a bounded window: many moves in a row are measured one by one,
each as on its own, while the frames kept stay as few as for one; the whole-trace figures are bounded."""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_trace_control_support import hil_trace

from tools.bench.trace import write_sized
from tools.core.metrics import spectral_peaks
from tools.figures import amplitude_spectrum
from tools.trace.analyse import decode_trace
from tools.trace.bounded import Decimated, SegmentSpectrum, ValueCounts
from tools.trace.control import control_report
from tools.trace.outputs import trace_report
from tools.trace.report import control_json
from tools.trace.signals import Series, SignalColumns, uniform
from tools.trace.stream import MARGIN_S, WINDOW_AFTER_STOP_S, ControlStream, replay


@pytest.fixture(scope="module")
def move_trace() -> Path:
    """A 12 s lock-step HIL trace with the paper's move at 1 s (the reference stops 3.2 s after the release)."""
    return hil_trace("paper_off", mode="off", duration_s=12.0)


def _copy_shift(columns: dict) -> float:
    """The time shift of one copy in :func:`_repeated` (s): the trace's span + 10 ms."""
    return max(float(m.timestamp[-1]) for m in columns.values()) - min(float(m.timestamp[0]) for m in columns.values()) + 0.01


def _repeated(columns: dict, copies: int) -> dict[str, SignalColumns]:
    """``copies`` of the decoded trace one after the other, each shifted by :func:`_copy_shift`."""
    shifts = _copy_shift(columns) * np.arange(copies)
    return {name: SignalColumns(
        np.concatenate([message.timestamp + shift for shift in shifts]), np.tile(message.crc_ok, copies),
        {signal: np.tile(values, copies) for signal, values in message.raw.items()},
        {signal: np.tile(values, copies) for signal, values in message.physical.items()})
        for name, message in columns.items()}


def _fed(columns: dict[str, SignalColumns], slice_s: float = 5.0) -> tuple[ControlStream, int]:
    """A stream fed ``columns`` in slices of ``slice_s``, and the most frames its window held."""
    stream, most = ControlStream("v0_hat"), 0
    start, end = (f(float(f(m.timestamp)) for m in columns.values()) for f in (min, max))
    for edge in np.arange(start + slice_s, end + slice_s, slice_s):
        stream.add_columns({name: SignalColumns(*(_part(c, m.timestamp, edge - slice_s, edge) for c in
                                                  (m.timestamp, m.crc_ok)),
                                                {k: _part(v, m.timestamp, edge - slice_s, edge) for k, v in m.raw.items()},
                                                {k: _part(v, m.timestamp, edge - slice_s, edge)
                                                 for k, v in m.physical.items()})
                            for name, m in columns.items()})
        most = max(most, stream.retained_frames())
    return stream, most


def _part(values: np.ndarray, stamps: np.ndarray, start: float, stop: float) -> np.ndarray:
    return values[(stamps >= start) & (stamps < stop)]


def test_many_moves_are_measured_one_by_one_in_a_window_as_small_as_for_one(move_trace: Path) -> None:
    decoded = decode_trace(move_trace)
    one = control_json(control_report(decoded, "v0_hat"))["moves"][0]
    stream, most = _fed(_repeated(decoded, 40))
    moves = control_json(stream.report())["moves"]
    assert len(moves) == 40
    shift = _copy_shift(decoded)
    for index, move in enumerate(moves[:-1]):  # each as the single move, its window ending where the next starts
        assert move["peak_during_m"] == one["peak_during_m"] and move["move_deg"] == pytest.approx(one["move_deg"])
        assert move["start_s"] == pytest.approx(one["start_s"] + index * shift, abs=2e-6)  # JSON: whole us
        assert move["end_s"] == pytest.approx(moves[index + 1]["start_s"])
    frames_per_copy = sum(len(m.timestamp) for m in decoded.values() if m.raw or m.physical)
    # held: a move's window and up to STEP_S of frames not yet looked at (12 s a copy), not the 40 copies
    assert most < 3 * frames_per_copy


def test_a_window_ends_a_bounded_time_after_the_stop(move_trace: Path) -> None:
    decoded = decode_trace(move_trace)
    end = max(float(m.timestamp[-1]) for m in decoded.values())
    idle = {name: SignalColumns(m.timestamp[m.timestamp > end - 2.0], m.crc_ok[m.timestamp > end - 2.0],
                                {k: v[m.timestamp > end - 2.0] for k, v in m.raw.items()},
                                {k: v[m.timestamp > end - 2.0] for k, v in m.physical.items()})
            for name, m in decoded.items()}  # the last 2 s: at rest
    padded = {name: SignalColumns(
        np.concatenate([m.timestamp] + [idle[name].timestamp + 2.0 * (k + 1) for k in range(60)]),
        np.concatenate([m.crc_ok] + [idle[name].crc_ok] * 60),
        {s: np.concatenate([v] + [idle[name].raw[s]] * 60) for s, v in m.raw.items()},
        {s: np.concatenate([v] + [idle[name].physical[s]] * 60) for s, v in m.physical.items()})
        for name, m in decoded.items()}  # 120 s more at rest
    (move,) = replay(padded, "v0_hat").moves
    assert move.move.end_s == pytest.approx(move.move.stop_s + WINDOW_AFTER_STOP_S)
    stream, most = _fed(padded)
    assert most < (WINDOW_AFTER_STOP_S + 2 * MARGIN_S + 12.0) * 1000  # about 900 control frames a second


def test_report_memory_does_not_grow_with_the_trace(move_trace: Path, tmp_path: Path) -> None:
    peaks = []
    for frames in (400_000, 1_200_000):  # both over a spectrum segment (327 s: 360k frames)
        target = tmp_path / f"{frames}.log"
        write_sized(move_trace, frames, target)
        tracemalloc.start()
        output = trace_report(target, control=True)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        target.unlink()
        assert len(output.document["control"]["moves"]) == -(-frames // 10_920)  # one move per copy of the trace
    assert peaks[1] < 1.25 * peaks[0]  # 3x the frames; the columns kept whole grew it 3x


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(-5, 5), max_size=20), min_size=1, max_size=6))
def test_value_counts_give_numpy_s_median(blocks: list[list[int]]) -> None:
    counts, values = ValueCounts(), [value * 0.1 for block in blocks for value in block]
    for block in blocks:
        counts.add(np.array(block, float) * 0.1)
    assert counts.median() == (float(np.median(values)) if values else None)


def test_a_signal_shorter_than_a_segment_has_its_whole_trace_spectrum() -> None:
    t = np.sort(np.random.default_rng(1).uniform(0.0, 60.0, 6000))
    series = Series(t, np.sin(2 * np.pi * 0.317 * t) + 0.3 * np.sin(2 * np.pi * 1.53 * t))
    spectrum = SegmentSpectrum()
    for part in np.array_split(np.arange(len(t)), 7):
        spectrum.add(t[part], series.value[part])
    result = spectrum.result()
    values, step = uniform(series)
    assert result.segments == 1 and result.step_s == step
    frequency, amplitude = amplitude_spectrum(values, step)
    np.testing.assert_array_equal(result.amplitude, amplitude)
    np.testing.assert_array_equal(result.frequency_hz, frequency)
    assert spectral_peaks(values, step, (0.317,))[0][1] == pytest.approx(float(np.max(result.peak_magnitude)))


def test_segments_average_a_steady_tone_to_its_amplitude() -> None:
    t = np.arange(0.0, 1000.0, 0.01)
    spectrum = SegmentSpectrum(segment_samples=2 ** 13)
    for part in np.array_split(np.arange(len(t)), 50):
        spectrum.add(t[part], 0.25 * np.sin(2 * np.pi * 1.25 * t[part]))
    result = spectrum.result()
    assert result.segments == len(t) // 2 ** 13 and len(result.amplitude) == 2 ** 12 + 1
    peak = int(np.argmax(result.peak_magnitude))
    assert result.peak_frequency_hz[peak] == pytest.approx(1.25, abs=result.peak_bin_hz)
    assert result.peak_magnitude[peak] * result.to_amplitude == pytest.approx(0.25, rel=0.02)


def test_a_decimated_series_keeps_its_envelope_in_bounded_samples() -> None:
    t = np.arange(0.0, 500.0, 0.01)
    value = np.sin(0.05 * t) + 0.2 * np.sin(7.0 * t)
    short, long = Decimated(limit=1000), Decimated(limit=1000)
    short.add(t[:900], value[:900])
    for part in np.array_split(np.arange(len(t)), 37):
        long.add(t[part], value[part])
    np.testing.assert_array_equal(short.series().value, value[:900])  # under the limit: every sample
    kept = long.series()
    assert len(kept.t) <= 1000 and np.all(np.diff(kept.t) > 0) and long.count == len(t)
    assert kept.value.max() == value.max() and kept.value.min() == value.min()
    width = long.bucket_s
    assert 0 < width < 50
    for start in range(0, 500, 50):  # every 50 s keeps the extremes of the buckets within it
        inner = (t >= start + width) & (t < start + 50 - width)
        window = (kept.t >= start) & (kept.t < start + 50)
        assert kept.value[window].max() >= value[inner].max() and kept.value[window].min() <= value[inner].min()


def test_a_trace_without_moves_is_measured_over_its_first_minute() -> None:
    idle = decode_trace(hil_trace("idle", lever="idle", duration_s=3.0))
    stream, most = _fed(_repeated(idle, 40))  # 120 s at rest
    report = stream.report()
    (window,) = report.moves
    assert window.move.detected_by == "none" and window.move.end_s == WINDOW_AFTER_STOP_S
    assert report.notes[0].startswith("no move") and report.signals.duration_s > 119.0
    frames_per_second = sum(len(m.timestamp) for m in idle.values() if m.raw or m.physical) / 3.0
    assert most < (WINDOW_AFTER_STOP_S + 2 * MARGIN_S + 5.0) * frames_per_second  # the head, then cut
    assert stream.retained_frames() < 10 * frames_per_second
