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
#: width of every figure (inches): the axes and a legend to their right
FIGURE_WIDTH_IN = 9.5
GRID_ALPHA = 0.3
#: where the layouts put a legend: "outside" to the right of the axis (it never covers a
#: curve), or inside at one of matplotlib's places
LegendPlace = Literal["outside", "best", "upper right", "lower right"]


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


def finish_axis(axis: plt.Axes, ylabel: str, legend_loc: LegendPlace = "outside",
                which: Literal["major", "minor", "both"] = "major") -> None:
    """The common dress of an axis: its y label, a light grid (of ``which`` ticks) and a
    small legend at ``legend_loc`` (none when the axis has no labelled line). A figure
    with legends outside its axes needs a layout that makes room for them: make it with
    :func:`new_figure`."""
    axis.set_ylabel(ylabel)
    axis.grid(True, which=which, alpha=GRID_ALPHA)
    if any(not str(line.get_label()).startswith("_") for line in axis.lines):
        if legend_loc == "outside":
            axis.legend(fontsize=LEGEND_FONT_SIZE, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        else:
            axis.legend(fontsize=LEGEND_FONT_SIZE, loc=legend_loc)


def new_figure(rows: int, height_in: float, sharex: bool = False) -> tuple[plt.Figure, np.ndarray]:
    """A figure of ``rows`` axes one above the other (an array of them), ``height_in``
    inches tall, in matplotlib's constrained layout (room for legends outside the axes)."""
    figure, axes = plt.subplots(rows, 1, sharex=sharex, figsize=(FIGURE_WIDTH_IN, height_in), squeeze=False,
                                layout="constrained")
    return figure, axes[:, 0]


def _draw(axis: plt.Axes, line: Line) -> None:
    style: dict[str, Any] = {name: value for name, value in (("linewidth", line.width), ("color", line.color))
                             if value is not None}
    drawn, = axis.plot(line.t, line.value, line.style, label=line.label, **style)
    for mark_s in line.marks:
        axis.axvline(mark_s, color=drawn.get_color(), linestyle=":", linewidth=0.8)


def lines_figure(lines: Sequence[Line], xlabel: str, ylabel: str, title: str) -> bytes:
    """Fig. 6 / 8 layout: every line on one axis of time."""
    figure, (axis,) = new_figure(1, 3.6)
    for line in lines:
        _draw(axis, line)
    axis.set_xlabel(xlabel)
    finish_axis(axis, ylabel)
    axis.set_title(title)
    return png_bytes(figure)


def panels_figure(panels: Sequence[tuple[str, Sequence[Line]]], xlabel: str, ylabel: str | Sequence[str],
                  title: str, robust_limits: bool = False) -> bytes:
    """Fig. 7 layout: one panel a (title, lines), on a shared time axis; ``ylabel``: one
    for every panel or one a panel. With ``robust_limits`` each panel's y range is
    :func:`robust_range` of its lines."""
    figure, axes = new_figure(len(panels), 2.6 * len(panels), sharex=True)
    ylabels = [ylabel] * len(panels) if isinstance(ylabel, str) else list(ylabel)
    for axis, (panel_title, lines), panel_ylabel in zip(axes, panels, ylabels):
        for line in lines:
            _draw(axis, line)
        if robust_limits and lines:
            axis.set_ylim(*robust_range(lines))
        axis.set_title(panel_title, fontsize=10)
        finish_axis(axis, panel_ylabel)
    axes[-1].set_xlabel(xlabel)
    figure.suptitle(title)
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
