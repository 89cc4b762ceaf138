"""PNG plots in the style of the paper's figures, from closed-loop runs (SI in, deg/m out).

Each function returns PNG bytes (tools/figures.py draws the layouts shared with
``ladder trace``); ``ladder run`` writes them into its staged output folder.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

from tools.figures import (Line, amplitude_spectrum, finish_axis, lines_figure, new_figure, panels_figure,
                           png_bytes)

import numpy as np  # noqa: E402  (after tools.figures has chosen the backend)

from tools.core.loop import RunResult  # noqa: E402
from tools.run.experiments import SpectrumFigures  # noqa: E402

_DEG = 180.0 / math.pi
Labelled = Sequence[tuple[str, RunResult]]
#: the mathtext names of the plotted quantities
REFERENCE = r"$\tilde y_\mathrm{ref}$"
CAGE_ANGLE = r"$\varphi_A + v/L$"


def cage_angle_deg(run: RunResult) -> np.ndarray:
    """Angle of the cage seen from the turntable, phi_A + v/L (deg)."""
    return (run.phi + run.v / run.scenario.length_m) * _DEG


def plot_cage_angle(runs: Labelled) -> bytes:
    """Fig. 7: cage angle against the flat output's reference y~_ref, one panel a run,
    and below them each run's error, cage angle - reference (deg)."""
    panels = [(label, (Line(run.t, run.z_ref[:, 0] * _DEG, f"reference {REFERENCE}", "--"),
                       Line(run.t, cage_angle_deg(run), f"cage angle {CAGE_ANGLE}"))) for label, run in runs]
    errors = [Line(run.t, cage_angle_deg(run) - run.z_ref[:, 0] * _DEG, label) for label, run in runs]
    return panels_figure([*panels, (f"error {CAGE_ANGLE} $-$ {REFERENCE}", errors)], "time $t$ (s)",
                         [*(r"$\varphi$ (deg)" for _ in panels), r"$\Delta\varphi$ (deg)"],
                         f"Cage angle, $L$ = {runs[0][1].scenario.length_m:g} m (cf. paper Fig. 7)")


def plot_tip_deflection(runs: Labelled) -> bytes:
    """Fig. 8: tip deflection v of each run on one axis."""
    return lines_figure([Line(run.t, run.v, label, width=1.0) for label, run in runs], "time $t$ (s)",
                        "tip deflection $v$ (m)",
                        f"Tip deflection, $L$ = {runs[0][1].scenario.length_m:g} m (cf. paper Fig. 8)")


def plot_observer(run: RunResult) -> bytes:
    """Fig. 6: observer estimate v0_hat against the strain gauge and the true v0."""
    return lines_figure(
        [Line(run.t, run.strain_deflection, "strain gauge (as deflection)", width=0.9),
         Line(run.t, run.v0_hat, rf"observer $\hat v_0$ ({run.scenario.observer})", "-.", width=1.2),
         Line(run.t, run.v_modes[:, 0], "true $v_0$ (plant mode 0)", ":", width=1.0, color="k")],
        "time $t$ (s)", "fundamental sway $v_0$ (m)",
        f"Fundamental sway: sensed vs observed, $L$ = {run.scenario.length_m:g} m (cf. paper Fig. 6)")


def plot_spectrum(spectrum: SpectrumFigures, max_hz: float = 4.0, zoom_s: float = 4.0) -> bytes:
    """Fig. 2: spectra of the gyro and the strain gauge in a valve step response (log
    scale, each normalized to its largest peak, up to ``max_hz``) and, below, the first
    ``zoom_s`` seconds of both signals divided by their largest magnitude (zero and
    sign kept), where the overtone's ripple shows in the gyro."""
    figure, (top, bottom) = new_figure(2, 6.0)
    ts_s = float(spectrum.t[1] - spectrum.t[0])
    signals = ((r"tip gyro $\dot\varphi_A + \sum_i \psi_i \dot v_i$", spectrum.gyro),
               (r"strain gauge $\propto \sum_i \sigma_i v_i$", spectrum.strain))
    for label, signal in signals:
        freq, amplitude = amplitude_spectrum(signal, ts_s)
        shown = (freq > 0.0) & (freq <= max_hz)
        top.semilogy(freq[shown], amplitude[shown] / amplitude[shown].max(), label=label)
    for index, frequency in enumerate(spectrum.freq_hz):
        if frequency <= max_hz:
            top.axvline(frequency, color="grey", linestyle=":", linewidth=1)
            top.annotate(f"$f_{index}$ = {frequency:.3f} Hz", (frequency, 1.3), fontsize=8, ha="center")
    top.set_xlabel("frequency $f$ (Hz)")
    top.set_ylim(1e-4, 3.0)
    finish_axis(top, "amplitude (normalized)", which="both")
    top.set_title(f"Valve step response, $L$ = {spectrum.length_m:g} m (cf. paper Fig. 2): mode 1 / mode 0 "
                  f"amplitude gyro {spectrum.gyro_ratio:.2f}, strain {spectrum.strain_ratio:.2f}", fontsize=10)
    early = spectrum.t <= zoom_s
    for label, signal in signals:
        window = signal[early]
        bottom.plot(spectrum.t[early], window / np.max(np.abs(window)), label=label)
    bottom.axhline(0.0, color="k", linewidth=0.6)
    bottom.set_xlabel("time after the valve step $t$ (s)")
    finish_axis(bottom, "signal / max |signal|")
    return png_bytes(figure)
