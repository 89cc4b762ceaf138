"""Whole-trace figures in bounded memory, fed block after block: exact medians, averaged spectra,
decimated series for the figures.

- :class:`ValueCounts`: how often each value occurs (a trace's lengths and loads take few
  distinct values: their raw values are integers), so the median is exact.
- :class:`SegmentSpectrum`: a signal resampled linearly to its median frame interval (the
  median over its first :data:`SEGMENT_SAMPLES` frames), cut into consecutive segments of
  :data:`SEGMENT_SAMPLES` samples, each segment's spectra averaged by power (Welch's method
  without overlap; an unfinished last segment is left out). A signal shorter than one
  segment is one segment of all its samples: the whole-trace spectrum.
- :class:`Decimated`: the samples of a series while they are at most :data:`FIGURE_SAMPLES`;
  beyond that, of each time bucket its smallest and largest sample (the bucket doubling in
  width as the trace grows, to half the limit each time), which keeps a plot's envelope.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tools.trace.signals import Series, uniform

#: samples of a spectrum segment: 327.68 s at the 10 ms frame cycle
SEGMENT_SAMPLES = 2 ** 15
#: zero padding of the peak-finding spectrum (as ``tools.core.metrics.spectral_peaks``)
PEAK_PADDING = 8
#: at most this many samples of a series are kept for a figure
FIGURE_SAMPLES = 20_000
#: fewer samples than this: no spectrum
MIN_SPECTRUM_SAMPLES = 16


class ValueCounts:
    """Counts of the values fed so far; their median as :func:`numpy.median` gives it."""

    def __init__(self) -> None:
        self._counts: dict[float, int] = {}

    def add(self, values: np.ndarray) -> None:
        found, counts = np.unique(values, return_counts=True)
        for value, count in zip(found.tolist(), counts.tolist()):
            self._counts[value] = self._counts.get(value, 0) + count

    def median(self) -> float | None:
        """The median of every value fed (None: none)."""
        if not self._counts:
            return None
        values = sorted(self._counts)
        ends = np.cumsum([self._counts[value] for value in values])
        total = int(ends[-1])
        lower, upper = (values[int(np.searchsorted(ends, rank, side="right"))]
                        for rank in ((total - 1) // 2, total // 2))
        return float(np.mean([lower, upper])) if lower != upper else float(lower)


@dataclass(frozen=True, eq=False)
class AveragedSpectrum:
    """The averaged spectra of one signal: ``peak_frequency_hz`` / ``peak_magnitude`` (Hann
    window, :data:`PEAK_PADDING` x zero padding, magnitude of the FFT: for peaks) and
    ``frequency_hz`` / ``amplitude`` (no window, signal units: for the figure)."""

    step_s: float
    segment_samples: int
    segments: int
    peak_frequency_hz: np.ndarray
    peak_magnitude: np.ndarray
    frequency_hz: np.ndarray
    amplitude: np.ndarray

    @property
    def to_amplitude(self) -> float:
        """Factor from the peak spectrum's magnitude to a sinusoid's amplitude (2 / sum of the Hann window)."""
        return 2.0 / float(np.hanning(self.segment_samples).sum())

    @property
    def peak_bin_hz(self) -> float:
        return 1.0 / (PEAK_PADDING * self.segment_samples * self.step_s)


class SegmentSpectrum:
    """Streams a signal (s, value) into the segment-averaged spectra of :class:`AveragedSpectrum`;
    memory: one segment of samples and the two spectra."""

    def __init__(self, segment_samples: int = SEGMENT_SAMPLES) -> None:
        self.segment_samples = segment_samples
        self._head_t: list[np.ndarray] = []  # raw samples until the interval is known
        self._head_v: list[np.ndarray] = []
        self._head_count = 0
        self._grid: tuple[float, float] | None = None  # (first time, interval) of the resampling grid
        self._next = 0  # index of the next grid point
        self._last: tuple[float, float] = (0.0, 0.0)  # the last raw sample (interpolation across blocks)
        self._segment: list[np.ndarray] = []
        self._filled = 0
        self._power: list[np.ndarray] | None = None  # summed squares of (peak magnitude, amplitude)
        self._first: tuple[np.ndarray, np.ndarray] | None = None
        self._segments = 0
        self.samples = 0

    def add(self, t: np.ndarray, value: np.ndarray) -> None:
        """Samples ``t`` (s, ascending) and their values."""
        if not len(t):
            return
        self.samples += len(t)
        if self._grid is None:
            self._head_t.append(t)
            self._head_v.append(value)
            self._head_count += len(t)
            if self._head_count > self.segment_samples:
                self._start_grid()
            return
        self._resample(t, value)

    def _start_grid(self) -> None:
        t, value = np.concatenate(self._head_t), np.concatenate(self._head_v)
        self._head_t, self._head_v = [], []
        step = float(np.median(np.diff(t)))
        first = float(t[0])
        self._grid = (first, (first + step) - first)  # the spacing numpy.arange uses
        self._step = step
        self._last = (first, float(value[0]))
        self._resample(t, value)

    def _resample(self, t: np.ndarray, value: np.ndarray) -> None:
        first, spacing = self._grid  # type: ignore[misc]
        known_t = np.concatenate(([self._last[0]], t))
        known_v = np.concatenate(([self._last[1]], value))
        stop = int(np.ceil((float(t[-1]) - first) / self._step))  # grid points before the newest sample
        if stop > self._next:
            points = first + np.arange(self._next, stop) * spacing
            self._take(np.interp(points, known_t, known_v))
            self._next = stop
        self._last = (float(t[-1]), float(value[-1]))

    def _take(self, values: np.ndarray) -> None:
        while len(values):
            room = self.segment_samples - self._filled
            self._segment.append(values[:room])
            self._filled += min(room, len(values))
            values = values[room:]
            if self._filled == self.segment_samples:
                self._add_segment(np.concatenate(self._segment))
                self._segment, self._filled = [], 0

    def _add_segment(self, values: np.ndarray) -> None:
        centred = values - np.mean(values)
        magnitude = np.abs(np.fft.rfft(centred * np.hanning(len(values)), n=PEAK_PADDING * len(values)))
        amplitude = np.abs(np.fft.rfft(centred)) * 2.0 / len(values)  # as tools.figures.amplitude_spectrum
        if self._first is None:
            self._first = (magnitude, amplitude)
            self._power = [magnitude * magnitude, amplitude * amplitude]
        else:
            self._power[0] += magnitude * magnitude  # type: ignore[index]
            self._power[1] += amplitude * amplitude  # type: ignore[index]
        self._segments += 1

    def result(self) -> AveragedSpectrum | None:
        """The averaged spectra of everything fed (None: under :data:`MIN_SPECTRUM_SAMPLES` samples); once."""
        if self.samples < MIN_SPECTRUM_SAMPLES:
            return None
        if self._grid is None:  # shorter than a segment: one segment of every sample
            values, self._step = uniform(Series(np.concatenate(self._head_t), np.concatenate(self._head_v)))
            if len(values) < 2:
                return None
            self.segment_samples = len(values)
            self._add_segment(values)
        elif self._segments == 0:  # over a segment of frames, under one of grid points
            partial = np.concatenate(self._segment)
            self.segment_samples = len(partial)
            self._add_segment(partial)
        if self._segments == 1:
            magnitude, amplitude = self._first  # type: ignore[misc]
        else:
            magnitude, amplitude = (np.sqrt(power / self._segments) for power in self._power)  # type: ignore[union-attr]
        size = self.segment_samples
        return AveragedSpectrum(
            step_s=self._step, segment_samples=size, segments=self._segments,
            peak_frequency_hz=np.fft.rfftfreq(PEAK_PADDING * size, self._step), peak_magnitude=magnitude,
            frequency_hz=np.fft.rfftfreq(size, self._step), amplitude=amplitude)


class Decimated:
    """A series for a figure in at most :data:`FIGURE_SAMPLES` samples (see the module doc)."""

    def __init__(self, limit: int = FIGURE_SAMPLES) -> None:
        self.limit = limit
        self._t = np.zeros(0)
        self._v = np.zeros(0)
        self._bucket_s = 0.0  # 0: every sample kept
        self.count = 0  # samples fed

    def add(self, t: np.ndarray, value: np.ndarray) -> None:
        """Samples ``t`` (s from the trace's start, ascending) and their values."""
        self.count += len(t)
        self._t, self._v = np.concatenate((self._t, t)), np.concatenate((self._v, value))
        if len(self._t) <= self.limit:
            return
        if self._bucket_s:  # the new samples into the buckets so far
            self._t, self._v = self._reduced(self._t, self._v)
        while len(self._t) > self.limit // 2:  # then wider buckets, to room for as many again
            span = float(self._t[-1] - self._t[0])
            self._bucket_s = 2.0 * self._bucket_s if self._bucket_s else 4.0 * span / self.limit
            self._t, self._v = self._reduced(self._t, self._v)

    def _reduced(self, t: np.ndarray, value: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Of each run of samples in one bucket its (first) smallest and largest sample, in time order."""
        if not len(t):
            return t, value
        bucket = np.floor(t / self._bucket_s)
        starts = np.flatnonzero(np.concatenate(([True], bucket[1:] != bucket[:-1])))
        counts = np.diff(np.append(starts, len(t)))
        keep = np.zeros(len(t), bool)
        for extreme in (np.minimum, np.maximum):
            hits = np.flatnonzero(value == np.repeat(extreme.reduceat(value, starts), counts))
            keep[hits[np.concatenate(([True], bucket[hits][1:] != bucket[hits][:-1]))]] = True
        return t[keep], value[keep]

    @property
    def bucket_s(self) -> float:
        """The width of the buckets now (s; 0: every sample kept)."""
        return self._bucket_s

    def series(self) -> Series | None:
        """The kept samples (None: none fed)."""
        return Series(self._t, self._v) if self.count else None
