"""Paper-style figures from traces: cage angle (Fig. 7), sway (Fig. 8), sensor spectra (Fig. 2).

Each function takes one or more labelled :class:`~tools.trace.control.ControlReport` and
returns PNG bytes (tools/figures.py draws the layouts shared with ``ladder run``; the
caller writes every output of a command at once, atomically). Times in s from each
trace's first frame; deflections in m.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tools.figures import Line, finish_axis, lines_figure, panels_figure, png_bytes

import matplotlib.pyplot as plt  # noqa: E402  (after tools.figures has chosen the backend)

from tools.trace.control import ControlReport  # noqa: E402
from tools.trace.signals import Series  # noqa: E402

Labelled = Sequence[tuple[str, ControlReport]]
SPECTRUM_MAX_HZ = 4.0


def _length_title(reports: Labelled) -> str:
    lengths = sorted({f"{report.signals.length_m:g}" for _, report in reports})
    return f"L = {' / '.join(lengths)} m"


def anchored(reference: Series | None) -> Series | None:
    """The ECU's reference from the frame where it is anchored on: before that (state INIT)
    its EcuDiagReference frames read exactly 0, which is no reference (no drop at t = 0)."""
    if reference is None:
        return None
    moved = np.flatnonzero(reference.value != 0.0)
    start = int(moved[0]) if moved.size else len(reference.t)
    return Series(reference.t[start:], reference.value[start:])


def figure_cage_angle(reports: Labelled) -> bytes:
    """Fig. 7: the cage angle phi_A + v/L against the reference z1_ref (from its anchoring on),
    one panel a trace; the y range leaves outliers out."""
    panels = []
    for label, report in reports:
        lines = [Line(series.t, series.value, name, style) for series, style, name in
                 ((anchored(report.signals.z1_ref_deg), "--", r"reference $z_{1,\mathrm{ref}}$ (EcuDiagReference)"),
                  (report.cage_angle_deg, "-", r"cage angle $\varphi_A + v/L$"))
                 if series is not None and len(series.t)]
        panels.append((label, lines))
    return panels_figure(panels, "time from the trace's start (s)", "angle (deg)",
                         f"Cage angle from the trace, {_length_title(reports)} (cf. paper Fig. 7)", robust_limits=True)


def figure_sway(reports: Labelled) -> bytes:
    """Fig. 8: the sway v of every trace on one axis, the moves' reference stops marked."""
    lines = [Line(report.sway.t, report.sway.value,
                  f"{label} ({'v0_hat' if report.sway_source == 'v0_hat' else 'strain gauge'})", width=1.0,
                  marks=[metrics.move.stop_s for metrics in report.moves
                         if metrics.move.stop_s is not None and metrics.move.detected_by != "none"])
             for label, report in reports]
    return lines_figure(lines, "time from the trace's start (s); dotted: the reference stops", r"tip deflection $v$ (m)",
                        f"Sway from the trace, {_length_title(reports)} (cf. paper Fig. 8)")


def figure_spectrum(reports: Labelled) -> bytes:
    """Fig. 2 style: amplitude spectra of the tip gyro and the strain gauge over each whole
    trace (segment-averaged: ``ControlReport.spectra``; log scale, signal units), the
    schedule's f0 and f1 marked."""
    figure, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for axis, (title, unit, name) in zip(axes, (("tip gyro", "deg/s", "gyro"), ("strain gauge", "ustrain", "strain"))):
        for label, report in reports:
            spectrum = report.spectra.get(name)
            if spectrum is None:
                continue
            frequency, amplitude = spectrum.frequency_hz, spectrum.amplitude
            shown = (frequency > 0.0) & (frequency <= SPECTRUM_MAX_HZ)
            axis.semilogy(frequency[shown], amplitude[shown], linewidth=0.9, label=label)
        for name, frequency in (("f0", reports[0][1].modes.f0_hz), ("f1", reports[0][1].modes.f1_hz)):
            if frequency <= SPECTRUM_MAX_HZ:
                axis.axvline(frequency, color="grey", linestyle=":", linewidth=1)
                axis.annotate(f"{name} {frequency:.3f} Hz (schedule)", (frequency, 0.92), fontsize=8,
                              xycoords=("data", "axes fraction"), ha="left")
        axis.set_title(title, fontsize=10)
        finish_axis(axis, f"amplitude ({unit})", legend_loc="upper right", which="both")
    axes[-1].set_xlabel("frequency (Hz)")
    figure.suptitle(f"Sensor spectra over the trace, {_length_title(reports)} (cf. paper Fig. 2)")
    figure.tight_layout()
    return png_bytes(figure)


#: the figures of a report or a comparison: file suffix -> (caption, figure function)
FIGURES = {
    "fig7_cage_angle.png": ("Cage angle against its reference (cf. paper Fig. 7)", figure_cage_angle),
    "fig8_sway.png": ("Sway, tip deflection v (cf. paper Fig. 8)", figure_sway),
    "spectrum.png": ("Spectra of the tip gyro and the strain gauge (cf. paper Fig. 2)", figure_spectrum),
}


def all_figures(reports: Labelled) -> dict[str, bytes]:
    """Every figure of :data:`FIGURES` for ``reports``: file suffix -> PNG."""
    return {suffix: draw(reports) for suffix, (_, draw) in FIGURES.items()}
