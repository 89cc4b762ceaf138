"""PNG plots in the style of the paper's figures, from closed-loop runs (SI in, deg/m out).

Every figure is written atomically: rendered to a temporary file beside the target and
renamed, so an interrupted run leaves no half-written PNG.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from can_io.files import staged_path  # noqa: E402
from tools.experiments import SpectrumFigures  # noqa: E402
from tools.core.loop import RunResult  # noqa: E402

_DEG = 180.0 / math.pi


def save_figure(figure: plt.Figure, path: Path) -> Path:
    """Write ``figure`` to ``path`` (PNG) atomically (``can_io.files.staged_path``) and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with staged_path(path) as temporary:
            figure.savefig(temporary, format="png", dpi=110)
    finally:
        plt.close(figure)
    return path


def cage_angle_deg(run: RunResult) -> np.ndarray:
    """Angle of the cage seen from the turntable, phi_A + v/L (deg)."""
    return (run.phi + run.v / run.scenario.length_m) * _DEG


def plot_cage_angle(runs: Sequence[tuple[str, RunResult]], path: Path) -> Path:
    """Fig. 7: cage angle against the flat output's reference y~_ref, one panel a run."""
    figure, axes = plt.subplots(len(runs), 1, sharex=True, figsize=(8, 2.6 * len(runs)), squeeze=False)
    for axis, (label, run) in zip(axes[:, 0], runs):
        axis.plot(run.t, run.z_ref[:, 0] * _DEG, "--", label="reference y~_ref")
        axis.plot(run.t, cage_angle_deg(run), label="cage angle phi_A + v/L")
        axis.set_ylabel("deg")
        axis.set_title(label, fontsize=10)
        axis.grid(True, alpha=0.3)
        axis.legend(loc="lower right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    figure.suptitle(f"Cage angle, L = {runs[0][1].scenario.length_m:g} m (cf. paper Fig. 7)")
    figure.tight_layout()
    return save_figure(figure, path)


def plot_tip_deflection(runs: Sequence[tuple[str, RunResult]], path: Path) -> Path:
    """Fig. 8: tip deflection v of each run on one axis."""
    figure, axis = plt.subplots(figsize=(8, 3.6))
    for label, run in runs:
        axis.plot(run.t, run.v, label=label, linewidth=1.0)
    axis.set_xlabel("time (s)")
    axis.set_ylabel("tip deflection v (m)")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8)
    axis.set_title(f"Tip deflection, L = {runs[0][1].scenario.length_m:g} m (cf. paper Fig. 8)")
    figure.tight_layout()
    return save_figure(figure, path)


def plot_observer(run: RunResult, path: Path) -> Path:
    """Fig. 6: observer estimate v0_hat against the strain gauge and the true v0."""
    figure, axis = plt.subplots(figsize=(8, 3.6))
    axis.plot(run.t, run.strain_deflection, label="strain gauge (as deflection)", linewidth=0.9)
    axis.plot(run.t, run.v0_hat, "-.", label=f"observer v0_hat ({run.scenario.observer})", linewidth=1.2)
    axis.plot(run.t, run.v_modes[:, 0], ":", color="k", label="true v0 (plant mode 0)", linewidth=1.0)
    axis.set_xlabel("time (s)")
    axis.set_ylabel("fundamental sway v0 (m)")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8)
    axis.set_title(f"Fundamental sway: sensed vs observed, L = {run.scenario.length_m:g} m (cf. paper Fig. 6)")
    figure.tight_layout()
    return save_figure(figure, path)


def amplitude_spectrum(signal: np.ndarray, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of ``signal`` (mean removed, no window: a transient
    decays inside its record): (Hz, amplitude in signal units)."""
    centred = signal - signal.mean()
    amplitude = np.abs(np.fft.rfft(centred)) * 2.0 / centred.size
    return np.fft.rfftfreq(centred.size, ts_s), amplitude


def plot_spectrum(spectrum: SpectrumFigures, path: Path, max_hz: float = 4.0, zoom_s: float = 4.0) -> Path:
    """Fig. 2: spectra of the gyro and the strain gauge in a valve step response (log
    scale, each normalized to its largest peak) and, below, the first seconds of both
    signals normalized to their range, where the overtone's ripple shows in the gyro."""
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6))
    ts_s = float(spectrum.t[1] - spectrum.t[0])
    signals = (("tip gyro", spectrum.gyro), ("strain gauge", spectrum.strain))
    for label, signal in signals:
        freq, amplitude = amplitude_spectrum(signal, ts_s)
        shown = (freq > 0.0) & (freq <= max_hz)
        top.semilogy(freq[shown], amplitude[shown] / amplitude[shown].max(), label=label)
    for index, frequency in enumerate(spectrum.freq_hz):
        top.axvline(frequency, color="grey", linestyle=":", linewidth=1)
        top.annotate(f"f{index} = {frequency:.3f} Hz", (frequency, 1.3), fontsize=8, ha="center")
    top.set_xlabel("frequency (Hz)")
    top.set_ylabel("amplitude (normalized)")
    top.set_ylim(1e-4, 3.0)
    top.grid(True, which="both", alpha=0.3)
    top.legend(fontsize=8, loc="upper right")
    top.set_title(f"Valve step response, L = {spectrum.length_m:g} m (cf. paper Fig. 2): mode 1 / mode 0 "
                  f"amplitude gyro {spectrum.gyro_ratio:.2f}, strain {spectrum.strain_ratio:.2f}", fontsize=10)
    early = spectrum.t <= zoom_s
    for label, signal in signals:
        window = signal[early]
        bottom.plot(spectrum.t[early], (window - window.min()) / np.ptp(window), label=label)
    bottom.set_xlabel("time after the valve step (s)")
    bottom.set_ylabel("signal (normalized)")
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize=8, loc="lower right")
    figure.tight_layout()
    return save_figure(figure, path)
