"""The figure layouts shared by `ladder run` and `ladder trace` (tools/figures.py)."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from tools.figures import Line, amplitude_spectrum, lines_figure, panels_figure, robust_range

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def test_the_amplitude_spectrum_reads_a_sine_s_amplitude_at_its_frequency():
    ts_s, amplitude, frequency_hz = 0.01, 0.37, 2.5
    t = np.arange(4000) * ts_s  # 40 s: a whole number of periods, the sine falls on one bin
    freq, spectrum = amplitude_spectrum(1.5 + amplitude * np.sin(2 * np.pi * frequency_hz * t), ts_s)
    peak = int(np.argmax(spectrum))
    assert freq[peak] == pytest.approx(frequency_hz)
    assert spectrum[peak] == pytest.approx(amplitude, rel=1e-9)
    assert spectrum[0] == pytest.approx(0.0, abs=1e-12)  # the mean is removed


def test_every_layout_renders_a_png_and_closes_its_figure():
    t = np.linspace(0.0, 10.0, 200)
    lines = [Line(t, np.sin(t), "sine", marks=(2.0, 4.0)), Line(t, np.cos(t), "cosine", ":", width=0.8, color="k")]
    spike = np.where(t > 9.9, 50.0, np.sin(t))  # one outlying sample in 200
    before = set(plt.get_fignums())
    drawn = [lines_figure(lines, "time (s)", "value", "lines"),
             panels_figure([("one", lines), ("spike", [Line(t, spike, "spike")])], "time (s)", "deg", "panels",
                           robust_limits=True),
             panels_figure([("empty", [])], "time (s)", "deg", "a panel without lines")]
    assert all(png.startswith(PNG_SIGNATURE) for png in drawn)
    assert set(plt.get_fignums()) == before


def test_the_robust_range_leaves_a_few_outliers_off_the_scale_and_widens_a_flat_line():
    t = np.arange(1000) * 0.01
    values = np.sin(2 * np.pi * 0.5 * t)
    values[:3] = -40.0  # the ECU's reference reads 0 deg until it anchors: a few samples far off
    low, high = robust_range([Line(t, values, "reference"), Line(t, 0.5 * values, "half")])
    assert -1.3 < low < -1.0 and 1.0 < high < 1.3  # the sine's +-1 and a 10 % margin, not -40
    assert robust_range([Line(t, np.full(t.size, 3.0), "flat")]) == (2.5, 3.5)


def test_a_legend_outside_sits_right_of_its_axis_and_each_panel_takes_its_own_label():
    from tools.figures import finish_axis, new_figure

    t = np.linspace(0.0, 10.0, 200)
    figure, (axis,) = new_figure(1, 3.0)
    axis.plot(t, np.sin(t), label="sine")
    finish_axis(axis, "value")  # the default: outside, never over a curve
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    legend_box, axis_box = axis.get_legend().get_window_extent(renderer), axis.get_window_extent(renderer)
    assert legend_box.x0 >= axis_box.x1
    assert legend_box.x1 <= figure.bbox.x1  # the layout made room for it: not cut off
    plt.close(figure)
    png = panels_figure([("one", [Line(t, np.sin(t), "sine")]), ("two", [Line(t, np.cos(t), "cosine")])],
                        "time (s)", ["deg", "error (deg)"], "two labels")
    assert png.startswith(PNG_SIGNATURE)
