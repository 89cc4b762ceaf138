"""Control metrics of a decoded ladder trace: moves, sway, damping, settling, tracking delay, spectra.

Input: the columns of :func:`tools.trace.analyse.decode_trace` or of a
:class:`tools.trace.signals.ControlCollector` (frames with a good CRC only), as the
physical signals of :mod:`tools.trace.signals`. Times are seconds from the trace's first
decoded frame. Definitions
(docs/trace.md, "Control metrics"; the run metrics of docs/controller.md where they
exist, written here for arrays):

- *sway* v and *T0*, f0, f1: see :mod:`tools.trace.signals`.
- a *move*: a run of HandLever frames with the lever active (position non-zero, deadman
  pressed); runs are merged while the reference has not stopped in between. Without
  HandLever frames, a run of EcuDiagReference/EcuDiagControl frames not at rest.
- *release*: the first inactive lever frame after the move's last active one.
- *the reference stops*: the first frame at or after the release with z2_ref and
  z3_ref both 0 (raw); without those diagnostics, the release plus the trajectory
  generator's settle time (1.28 + 0.64 + 0.32 s).
- per move, window [start, end) with end = the next move's start, the stop +
  ``tools.trace.stream.WINDOW_AFTER_STOP_S`` or the trace's end, whichever comes first
  (set by :class:`tools.trace.stream.ControlStream`; T0 and L of the move's metrics at its
  window's median length and load, :func:`window_length_load`):
  *peak during* max |v| over [start, stop]; *peak after* (residual) max |v| over
  [stop, end); *first swing* max |v| over [start, start + T0];
  *settling* the time from the window's largest |v| until |v| stays below
  SETTLE_FRACTION of it to the window's end, in T0 (None: not within the window);
  *damping ratio* by logarithmic decrement over the free decay after the stop (below);
  *tracking delay* of the cage angle phi_A + v/L behind z1_ref at half the move
  (``tools.core.metrics.crossing_time`` of both, as ``half_move_delay`` does for runs).
- *free decay* (window from the stop to the end, at least one T0): v resampled to its
  median interval and smoothed by a centred moving average over T0/4 (a linear filter
  leaves a mode's decay rate unchanged; it takes out noise and most of the overtone),
  c = that - (its median over the window's last T0), from its largest |c| on. Samples
  with |c| below the floor (DECAY_FLOOR_FRACTION of that largest, at least DECAY_FLOOR_M)
  are noise; each run of same-sign samples above it is a half cycle, its extremum a_i
  (not where the window cuts it: at its first or last sample).
  The decay goes on while each |a_i| is smaller than the one before and 0.25-0.75 T0
  after it. A least-squares line through ln|a_i| against time gives the decay rate
  sigma, the extrema's spacing the damped frequency w_d = pi / half period: zeta =
  sigma / sqrt(sigma^2 + w_d^2), log decrement (per period) delta = 2 pi sigma / w_d.
  At least two extrema, else none.
- no move in the trace: one window over its first ``WINDOW_AFTER_STOP_S`` (``detected_by``
  "none"), with the free decay and settling from its largest sway.
- *spectral peaks* of gyro and strain gauge near f0 and f1 over the whole trace:
  ``tools.core.metrics.peaks_in_spectrum`` of the segment-averaged spectrum of
  :class:`tools.trace.bounded.SegmentSpectrum` (one segment: the whole trace, as
  ``spectral_peaks`` gives it); a maximum at the edge of the +-25 % band is no peak (None);
  magnitudes are given as amplitudes (x 2 / sum of the Hann window).
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from firmware_ref.design.trajectory import TS_S, WINDOWS
from tools.core.metrics import crossing_time, peaks_in_spectrum, settling_time_of
from tools.trace.choices import SwaySource
from tools.trace.bounded import AveragedSpectrum
from tools.trace.signals import (
    MessageColumns, ScheduleModes, Series, TraceSignals, cage_angle_deg, schedule_modes, uniform,
)

#: settling: |v| stays below this share of the window's largest sway
SETTLE_FRACTION = 0.10
#: free decay: values below this share of the largest one, or below DECAY_FLOOR_M, are noise
DECAY_FLOOR_FRACTION = 0.05
DECAY_FLOOR_M = 1e-3
#: free decay: centred moving average over this many T0 (an LTI filter keeps a mode's decay rate)
SMOOTHING_PERIODS = 0.25
#: free decay: consecutive extrema of one decay lie this many T0 apart (half a period nominal)
HALF_CYCLE_PERIODS = (0.25, 0.75)
#: without reference diagnostics the reference stops this long after the lever's release (s)
REFERENCE_SETTLE_S = sum(WINDOWS) * TS_S


@dataclass(frozen=True)
class Move:
    """One lever move (s from the trace's start); release/stop None when not within the trace."""

    start_s: float
    release_s: float | None
    stop_s: float | None
    end_s: float
    detected_by: Literal["lever", "reference", "none"]


def detect_moves(signals: TraceSignals) -> list[Move]:
    """The moves of the trace (see the module doc), in time order."""
    if signals.lever_active is not None:
        runs, detected_by = _runs(signals.lever_active), "lever"
    elif signals.reference_at_rest is not None:
        moving = signals.reference_at_rest
        runs, detected_by = _runs(Series(moving.t, 1.0 - moving.value)), "reference"
    else:
        return []
    merged: list[tuple[float, float | None, float | None]] = []
    for start, release in runs:
        if merged and (merged[-1][2] is None or start < merged[-1][2]):
            start = merged.pop()[0]
        stop = release if detected_by == "reference" else _reference_stop(signals, release)
        merged.append((start, release if detected_by == "lever" else None, stop))
    ends = [start for start, _, _ in merged[1:]] + [signals.duration_s]
    return [Move(start, release, stop, end, detected_by) for (start, release, stop), end in zip(merged, ends)]


def _runs(flag: Series) -> list[tuple[float, float | None]]:
    """(first sample with the flag set, first sample after the run without it) of every run."""
    on = np.concatenate(([False], flag.value > 0.5, [False]))
    edges = np.flatnonzero(np.diff(on.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2]
    return [(float(flag.t[a]), float(flag.t[b]) if b < len(flag.t) else None) for a, b in zip(starts, ends)]


def _reference_stop(signals: TraceSignals, release_s: float | None) -> float | None:
    if release_s is None:
        return None
    rest = signals.reference_at_rest
    if rest is None:
        stop = release_s + REFERENCE_SETTLE_S
        return stop if stop <= signals.duration_s else None
    index = np.flatnonzero((rest.t >= release_s) & (rest.value > 0.5))
    return float(rest.t[index[0]]) if index.size else None


@dataclass(frozen=True)
class Decay:
    """A free decay: damping ratio, log decrement (per period), extrema used, decay rate (1/s)."""

    damping_ratio: float
    log_decrement: float
    extrema: int
    decay_rate_per_s: float


def free_decay(sway: Series, period0_s: float) -> Decay | None:
    """Logarithmic decrement over ``sway`` (see the module doc); None with fewer than two extrema."""
    if len(sway.t) < 4 or sway.t[-1] - sway.t[0] < period0_s:
        return None
    values, step = uniform(sway)
    width = max(1, round(SMOOTHING_PERIODS * period0_s / step)) | 1
    if len(values) <= width:
        return None
    smooth = np.convolve(values, np.full(width, 1.0 / width), mode="valid")
    times = sway.t[0] + step * (np.arange(len(smooth)) + width // 2)
    centred = smooth - np.median(smooth[times >= times[-1] - period0_s])
    largest = int(np.argmax(np.abs(centred)))
    part, times = centred[largest:], times[largest:]
    floor = max(DECAY_FLOOR_M, DECAY_FLOOR_FRACTION * abs(part[0]))
    strong = np.flatnonzero(np.abs(part) >= floor)  # below the floor: noise, no zero crossing
    half_cycles = np.split(strong, np.flatnonzero(np.diff(np.sign(part[strong])) != 0) + 1)
    peaks = [first + int(np.argmax(np.abs(part[first:last + 1]))) for first, last in
             ((group[0], group[-1]) for group in half_cycles if group.size)]
    peaks = [peak for peak in peaks if 0 < peak + largest < len(centred) - 1]  # cut by the window: no extremum
    count = 1
    while count < len(peaks) and abs(part[peaks[count]]) < abs(part[peaks[count - 1]]) \
            and HALF_CYCLE_PERIODS[0] * period0_s <= times[peaks[count]] - times[peaks[count - 1]] \
            <= HALF_CYCLE_PERIODS[1] * period0_s:
        count += 1
    if count < 2:
        return None
    amplitude, at = np.abs(part[peaks[:count]]), times[peaks[:count]]
    sigma = -float(np.polyfit(at, np.log(amplitude), 1)[0])
    omega_d = math.pi * (count - 1) / float(at[-1] - at[0])
    return Decay(damping_ratio=sigma / math.hypot(sigma, omega_d), log_decrement=2.0 * math.pi * sigma / omega_d,
                 extrema=count, decay_rate_per_s=sigma)


def settling_time_s(sway: Series, threshold: float, after_s: float) -> float:
    """Time (s) from ``after_s`` until |v| stays below ``threshold`` to the series' end (inf if
    never): ``tools.core.metrics.settling_time`` on the series."""
    return settling_time_of(sway.t, sway.value, threshold, after_s)


@dataclass(frozen=True)
class MoveMetrics:
    """The metrics of one move (m, s, deg; None where the trace cannot give them); ``period0_s``
    the T0 its settling is counted in (the schedule at its window's median length and load)."""

    move: Move
    period0_s: float
    move_deg: float | None
    peak_during_m: float | None
    peak_after_m: float | None
    first_swing_m: float | None
    settling_periods: float | None
    decay: Decay | None
    tracking_delay_s: float | None


def window_length_load(move: Move, signals: TraceSignals) -> tuple[float, float]:
    """The median length (m) and load (kg) of the LengthLoad frames in the move's window (the
    latest before it when none is in it; the trace's medians without their series)."""
    def median(series: Series | None, whole: float | None) -> float:
        if series is None:
            return whole  # type: ignore[return-value]
        inside = series.window(move.start_s, move.end_s).value
        return float(np.median(inside)) if len(inside) else float(series.value[max(
            int(np.searchsorted(series.t, move.start_s, side="right")) - 1, 0)])

    return median(signals.lengths_m, signals.length_m), median(signals.payloads_kg, signals.payload_kg)


def move_metrics(move: Move, sway: Series, signals: TraceSignals) -> MoveMetrics:
    """Every metric of ``move`` from the ``sway`` series; T0 and L from :func:`window_length_load`."""
    length_m, payload_kg = window_length_load(move, signals)
    period0_s = 1.0 / schedule_modes(length_m, payload_kg).f0_hz

    def peak(start: float, end: float) -> float | None:
        part = sway.window(start, end)
        return float(np.max(np.abs(part.value))) if len(part.t) else None

    window = sway.window(move.start_s, move.end_s)
    settling = None
    if len(window.t):
        largest = int(np.argmax(np.abs(window.value)))
        settle = settling_time_s(window, SETTLE_FRACTION * abs(window.value[largest]), float(window.t[largest]))
        settling = settle / period0_s if math.isfinite(settle) else None
    stop, moving = move.stop_s, move.detected_by != "none"
    return MoveMetrics(
        move=move, period0_s=period0_s,
        move_deg=_move_size(move, signals) if moving else None,
        peak_during_m=peak(move.start_s, stop if stop is not None else move.end_s) if moving else None,
        peak_after_m=peak(stop, move.end_s) if stop is not None else None,
        first_swing_m=peak(move.start_s, move.start_s + period0_s) if moving else None,
        settling_periods=settling,
        decay=free_decay(sway.window(stop, move.end_s), period0_s) if stop is not None else None,
        tracking_delay_s=_tracking_delay(move, sway, signals, length_m) if moving else None,
    )


def _move_size(move: Move, signals: TraceSignals) -> float | None:
    reference = signals.z1_ref_deg if signals.z1_ref_deg is not None else signals.angle_deg
    if reference is None:
        return None
    return float(reference.at(move.stop_s if move.stop_s is not None else move.end_s) - reference.at(move.start_s))


def _tracking_delay(move: Move, sway: Series, signals: TraceSignals, length_m: float) -> float | None:
    cage, reference = cage_angle_deg(signals.angle_deg, sway, length_m), signals.z1_ref_deg
    if cage is None or reference is None or move.stop_s is None:
        return None
    cage, reference = cage.window(move.start_s, move.end_s), reference.window(move.start_s, move.end_s)
    if len(cage.t) < 2 or len(reference.t) < 2:
        return None
    level = 0.5 * (float(reference.at(move.start_s)) + float(reference.at(move.stop_s)))
    delay = crossing_time(cage.t, cage.value, level) - crossing_time(reference.t, reference.value, level)
    return delay if math.isfinite(delay) else None


@dataclass(frozen=True)
class SpectralPeak:
    """The spectrum's maximum near ``expected_hz``: frequency (Hz) and amplitude (signal units:
    a steady sinusoid of amplitude A at that frequency reads A; a decaying one less)."""

    expected_hz: float
    frequency_hz: float
    amplitude: float


def peaks_near(spectrum: AveragedSpectrum | None, expected_hz: tuple[float, ...]) -> list[SpectralPeak | None] | None:
    """Spectral peaks of a signal's averaged ``spectrum`` near each expected frequency: None for a
    frequency whose band (+-25 %) has its maximum at an edge (no peak there); None for all when
    the signal is too short to resolve them."""
    if spectrum is None:
        return None
    try:
        found = peaks_in_spectrum(spectrum.peak_frequency_hz, spectrum.peak_magnitude, expected_hz)
    except ValueError:
        return None
    bin_hz, to_amplitude = spectrum.peak_bin_hz, spectrum.to_amplitude
    return [SpectralPeak(expected, frequency, magnitude * to_amplitude)
            if 0.75 * expected + bin_hz < frequency < 1.25 * expected - bin_hz else None
            for expected, (frequency, magnitude) in zip(expected_hz, found)]


@dataclass(frozen=True, eq=False)
class ControlReport:
    """The control metrics of one trace, with what its figures draw: ``signals`` (the plotted
    series, decimated: :class:`tools.trace.bounded.Decimated`), the ``sway`` series likewise, and
    the averaged spectra of the tip gyro and the strain gauge (``spectra``, None: too short)."""

    signals: TraceSignals
    sway_source: Literal["strain", "v0_hat"]
    sway: Series
    modes: ScheduleModes
    moves: tuple[MoveMetrics, ...]
    gyro_peaks: list[SpectralPeak | None] | None
    strain_peaks: list[SpectralPeak | None] | None
    notes: tuple[str, ...]
    spectra: Mapping[str, AveragedSpectrum | None]

    @property
    def period0_s(self) -> float:
        return 1.0 / self.modes.f0_hz

    @property
    def cage_angle_deg(self) -> Series | None:
        return cage_angle_deg(self.signals.angle_deg, self.sway, self.signals.length_m)


def control_report(columns: Mapping[str, MessageColumns], sway_source: SwaySource = "auto",
                   path: str | os.PathLike[str] | None = None) -> ControlReport:
    """Every control metric of a decoded trace (see the module doc); ``path`` names it in errors.
    The columns are fed in time order to the streaming analyser of ``ladder trace report``
    (:class:`tools.trace.stream.ControlStream`), so that both give the same figures."""
    from tools.trace.stream import replay

    return replay(columns, sway_source, path)
