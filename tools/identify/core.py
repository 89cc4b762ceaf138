"""One recording identified: the gyro bias, the drive and the modes, in that order."""
from __future__ import annotations

from dataclasses import dataclass

from plant_emulator.params import PlantParams, load_params
from tools.identify.actuator import ActuatorFit, fit_actuator
from tools.identify.bias import gyro_bias
from tools.identify.estimate import Estimate
from tools.identify.modal import ModalFit, fit_modes
from tools.identify.signals import Recording


@dataclass(frozen=True, eq=False)
class Identification:
    """What one recording identifies at its length (m) and load (kg): the gyro bias at rest
    (rad/s), the drive (k_A per step, tau_A) and the modes; ``source`` as the recording's."""

    length_m: float
    payload_kg: float
    source: str
    gyro_bias_rad_s: Estimate
    actuator: ActuatorFit
    modes: ModalFit


def identify(recording: Recording, prior: PlantParams | None = None) -> Identification:
    """Identify ``recording`` (IdentifyError when it cannot be: too short, no excitation, no rest
    at the start); ``prior``: the parameter file the fit starts from (default: the committed one)."""
    recording = recording.checked()
    prior = prior if prior is not None else load_params()
    actuator = fit_actuator(recording, prior)
    return Identification(recording.length_m, recording.payload_kg, recording.source, gyro_bias(recording),
                          actuator, fit_modes(recording, actuator, prior))
