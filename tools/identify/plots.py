"""The figures of ``ladder identify --plots``, one pair a recording: the measured response
against the identified model's (angle encoder, strain gauge, tip gyro over time), and the
spectra (Welch, scipy.signal) of the measured and modelled strain and gyro with the
identified f0 and f1 marked.

Each function returns PNG bytes (the layouts of tools/figures.py; the caller writes every
file at once, atomically). Times in s from the recording's first cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from plant_emulator.params import PlantParams
from tools.figures import Line, finish_axis, new_figure, panels_figure, png_bytes
from tools.identify.actuator import lag_response
from tools.identify.core import Identification
from tools.identify.modal import drive_input
from tools.identify.signals import Recording

#: Welch's segment length (samples): 20.48 s at 10 ms, a resolution of 0.05 Hz (f0 >= 0.3 Hz)
WELCH_SEGMENT = 2048
#: the lowest frequency shown (Hz)
SPECTRUM_MIN_HZ = 0.05


@dataclass(frozen=True, eq=False)
class ModelResponse:
    """The identified model's readings at the recording's samples: angle_rad (the drive from the
    valve command), strain_microstrain and gyro_rad_s (the modal fit's)."""

    angle_rad: np.ndarray
    strain_microstrain: np.ndarray
    gyro_rad_s: np.ndarray


def model_response(recording: Recording, found: Identification, prior: PlantParams) -> ModelResponse:
    """The model of ``found`` (identified from ``recording`` with ``prior``) played on the
    recording's valve command: the angle through the fitted drive (its k_A per excitation, its
    tau_A); strain and gyro the readings plus the fit's residuals (model - reading)."""
    command = drive_input(recording, found.actuator, prior)
    angle = recording.angle_rad[0] + lag_response(command, found.actuator.tau_s.value, recording.ts_s,
                                                  recording.angle_delay_s)[0]
    return ModelResponse(angle, recording.strain_microstrain + found.modes.residual_strain,
                         recording.gyro_rad_s + found.modes.residual_gyro)


def _title(found: Identification, what: str) -> str:
    return f"{what}, L = {found.length_m:g} m, load {found.payload_kg:g} kg ({found.source.split(' ')[0]})"


def figure_response(recording: Recording, found: Identification, model: ModelResponse) -> bytes:
    """Measured vs model over time: angle (deg), strain (microstrain), gyro (deg/s), one panel each."""
    t = np.arange(len(recording.valve)) * recording.ts_s
    panels = [(name, [Line(t, measured * scale, "measured", width=0.8),
                      Line(t, modelled * scale, "model (identified)", "--", width=0.8)])
              for name, measured, modelled, scale in (
                  ("angle encoder", recording.angle_rad, model.angle_rad, 180.0 / math.pi),
                  ("strain gauge", recording.strain_microstrain, model.strain_microstrain, 1.0),
                  ("tip gyro", recording.gyro_rad_s, model.gyro_rad_s, 180.0 / math.pi))]
    return panels_figure(panels, "time from the recording's start (s)", ["angle (deg)", "strain (microstrain)",
                         "gyro (deg/s)"], _title(found, "Measured and identified response"))


def welch(values: np.ndarray, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The power spectral density of ``values`` sampled every ``ts_s`` s (scipy.signal.welch,
    Hann segments of WELCH_SEGMENT, mean removed): (Hz, unit^2 per Hz)."""
    return signal.welch(values, fs=1.0 / ts_s, nperseg=min(WELCH_SEGMENT, len(values)))  # type: ignore[no-any-return]


def figure_spectra(recording: Recording, found: Identification, model: ModelResponse) -> bytes:
    """Welch spectra of the measured and modelled strain and gyro, f0 and f1 marked."""
    figure, axes = new_figure(2, 6.0)
    marks = [estimate.value for estimate in found.modes.freq_hz]
    for axis, (name, unit, measured, modelled) in zip(axes, (
            ("strain gauge", "microstrain^2/Hz", recording.strain_microstrain, model.strain_microstrain),
            ("tip gyro", "(deg/s)^2/Hz", np.degrees(recording.gyro_rad_s), np.degrees(model.gyro_rad_s)))):
        for values, label, style in ((measured, "measured", "-"), (modelled, "model (identified)", "--")):
            frequency, density = welch(values, recording.ts_s)
            keep = frequency >= SPECTRUM_MIN_HZ
            axis.loglog(frequency[keep], density[keep], style, label=label, linewidth=0.9)
        for i, mark in enumerate(marks):
            axis.axvline(mark, color="k", linestyle=":", linewidth=0.8, label=f"f{i} = {mark:.3f} Hz")
        axis.set_title(name, fontsize=10)
        finish_axis(axis, unit, which="both")
    axes[-1].set_xlabel("frequency (Hz)")
    figure.suptitle(_title(found, "Spectra (Welch)"))
    return png_bytes(figure)


def recording_figures(recording: Recording, found: Identification, prior: PlantParams) -> dict[str, bytes]:
    """Both figures of one recording by file suffix: ``response.png``, ``spectra.png``."""
    model = model_response(recording, found, prior)
    return {"response.png": figure_response(recording, found, model),
            "spectra.png": figure_spectra(recording, found, model)}
