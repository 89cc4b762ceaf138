"""The paper-style figure layouts, drawn once for ``ladder run`` (closed-loop runs,
tools/run/plots.py) and ``ladder trace`` (traces, tools/trace/plots.py).

The callers pick the data and the words; this module lays out the axes: one axis of
time lines (Fig. 6, 8), one panel a run of time lines (Fig. 7), and the amplitude
spectrum (Fig. 2). Every figure is rendered in memory to PNG bytes (the caller writes
all its outputs at once, atomically). Importing it selects matplotlib's Agg backend.
"""
from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

#: resolution of every PNG (dots per inch)
PNG_DPI = 110
LEGEND_FONT_SIZE = 8
GRID_ALPHA = 0.3
#: where the layouts put a legend
LegendPlace = Literal["best", "upper right", "lower right"]


@dataclass(frozen=True, eq=False)
class Line:
    """One curve: ``value`` against ``t`` (s), its legend ``label``, matplotlib line
    ``style``, ``width`` (points) and ``color`` (None: matplotlib's defaults); ``marks``:
    times (s) drawn as dotted vertical lines in the curve's colour."""

    t: np.ndarray
    value: np.ndarray
    label: str
    style: str = "-"
    width: float | None = None
    color: str | None = None
    marks: Sequence[float] = ()


def png_bytes(figure: plt.Figure) -> bytes:
    """``figure`` as PNG (closed afterwards)."""
    buffer = io.BytesIO()
    try:
        figure.savefig(buffer, format="png", dpi=PNG_DPI)
    finally:
        plt.close(figure)
    return buffer.getvalue()


def finish_axis(axis: plt.Axes, ylabel: str, legend_loc: LegendPlace = "best",
                which: Literal["major", "minor", "both"] = "major") -> None:
    """The common dress of an axis: its y label, a light grid (of ``which`` ticks) and a
    small legend at ``legend_loc`` (none when the axis has no line)."""
    axis.set_ylabel(ylabel)
    axis.grid(True, which=which, alpha=GRID_ALPHA)
    if axis.lines:
        axis.legend(fontsize=LEGEND_FONT_SIZE, loc=legend_loc)


def _draw(axis: plt.Axes, line: Line) -> None:
    style: dict[str, Any] = {name: value for name, value in (("linewidth", line.width), ("color", line.color))
                             if value is not None}
    drawn, = axis.plot(line.t, line.value, line.style, label=line.label, **style)
    for mark_s in line.marks:
        axis.axvline(mark_s, color=drawn.get_color(), linestyle=":", linewidth=0.8)


def lines_figure(lines: Sequence[Line], xlabel: str, ylabel: str, title: str) -> bytes:
    """Fig. 6 / 8 layout: every line on one axis of time."""
    figure, axis = plt.subplots(figsize=(8, 3.6))
    for line in lines:
        _draw(axis, line)
    axis.set_xlabel(xlabel)
    finish_axis(axis, ylabel)
    axis.set_title(title)
    figure.tight_layout()
    return png_bytes(figure)


def panels_figure(panels: Sequence[tuple[str, Sequence[Line]]], xlabel: str, ylabel: str, title: str,
                  robust_limits: bool = False) -> bytes:
    """Fig. 7 layout: one panel a (title, lines), on a shared time axis. With
    ``robust_limits`` each panel's y range is :func:`robust_range` of its lines."""
    figure, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(8, 2.6 * len(panels)), squeeze=False)
    for axis, (panel_title, lines) in zip(axes[:, 0], panels):
        for line in lines:
            _draw(axis, line)
        if robust_limits and lines:
            axis.set_ylim(*robust_range(lines))
        axis.set_title(panel_title, fontsize=10)
        finish_axis(axis, ylabel, legend_loc="lower right")
    axes[-1, 0].set_xlabel(xlabel)
    figure.suptitle(title)
    figure.tight_layout()
    return png_bytes(figure)


def robust_range(lines: Sequence[Line]) -> tuple[float, float]:
    """A y range over the 0.5-99.5 percentiles of every line's values, plus a 10 % margin
    (0.5 when they are flat), so that a few outlying samples do not flatten the rest."""
    bounds = [np.percentile(line.value, (0.5, 99.5)) for line in lines]
    low, high = np.min(bounds), np.max(bounds)
    margin = 0.1 * (high - low) or 0.5
    return low - margin, high + margin


def amplitude_spectrum(signal: np.ndarray, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of ``signal`` sampled every ``ts_s`` s (mean removed,
    no window: a transient decays inside its record): (Hz, amplitude in signal units)."""
    centred = signal - signal.mean()
    amplitude = np.abs(np.fft.rfft(centred)) * 2.0 / centred.size
    return np.fft.rfftfreq(centred.size, ts_s), amplitude
