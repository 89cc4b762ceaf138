"""The identification experiment and its open-loop run on the emulator.

The experiment is the ECU's (firmware_ref.identification.experiment_words: valve steps, then
a burst at the overtone, within the flow limit at the start angle); :func:`experiment_config`
gives it what the ECU takes from the parameter file its tables come from,
:func:`identification_valve` is it as a valve command per cycle, and
:func:`identification_cycle` is the ECU's identification mode (Status_Mode 3) for a scenario.

:func:`run_open_loop` plays such a command on an emulated plant: the ECU's identification
mode without the bus (cycle k: sample the sensors at t_k, then hold u_k for one cycle).
:func:`plant_truth` gives the plant's true values of what :mod:`tools.identify` estimates,
so a round trip can be judged; :func:`recording_frames` writes a recording as the CAN frames
the bus would carry (to test the trace path: tools.trace.synth.write_candump).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from collections.abc import Iterator

import numpy as np

from can_io.codec import Codec, load_codec
from can_io.nodes.ecu import IdentificationCycle
from firmware_ref.identification import VALVE_STEP, ExperimentConfig, experiment_words, valve_words
from plant_emulator.params import PlantParams, load_params
from plant_emulator.plant import Plant
from plant_emulator.sensors import sample
from tools.core.scenario import TS_US, Scenario, model_params, with_changes
from tools.trace.synth import DEFAULT_START_US
from tools.identify.modal import prior_frequencies
from tools.identify.signals import Recording

#: the parameters :func:`perturbed_params` perturbs (and every damping ratio)
PERTURBED = ("beam.stiffness_scale", "beam.ladder_mass_kg", "beam.cage_mass_kg", "actuator.bandwidth_hz",
             "actuator.rate_at_reference_deg_s", "sensors.strain_per_moment_microstrain_per_Nm")


def experiment_config(prior: PlantParams, length_m: float, payload_kg: float, angle_deg: float) -> ExperimentConfig:
    """What the ECU's identification mode takes at ``length_m`` (m), ``payload_kg`` (kg) from
    ``angle_deg`` (deg), from the prior's parameter file: k_A at the angle and the flow limit (the
    prior's cylinder geometry), the overtone's frequency (the prior's beam model; steps barely
    excite it: the drive's lag and the gauge's small overtone gain), the default phases."""
    actuator = prior.actuator
    frequencies = prior_frequencies(prior, length_m, payload_kg)
    return ExperimentConfig(actuator.gain_rad_s(math.radians(angle_deg)), actuator.max_rate_rad_s,
                            float(frequencies[1]) if len(frequencies) > 1 else None, TS_US * 1e-6)


def identification_valve(prior: PlantParams, length_m: float, payload_kg: float, angle_deg: float) -> np.ndarray:
    """The identification experiment (firmware_ref.identification.experiment_words of
    :func:`experiment_config`) as the valve command per cycle (-1..1, on the Q15 step)."""
    return np.asarray(experiment_words(experiment_config(prior, length_m, payload_kg, angle_deg)),
                      np.float64) * VALVE_STEP


def identification_cycle(scenario: Scenario, codec: Codec) -> IdentificationCycle:
    """The ECU's identification mode for ``scenario``: its controller run with the law off (for
    its state machine) inside an :class:`~can_io.nodes.ecu.IdentificationCycle` whose experiment
    comes from the parameter file the controller's tables come from (``model_params``)."""
    from tools.core.nodes import make_controller  # tools.core.nodes builds this one for --mode identify

    return IdentificationCycle(codec, make_controller(with_changes(scenario, mode="off"), codec),
                               functools.partial(experiment_config, model_params(scenario)))


def perturbed_params(seed: int, spread: float = 0.15) -> PlantParams:
    """The committed file with each of PERTURBED and each damping ratio multiplied by a factor
    drawn uniformly from [1 - spread, 1 + spread] (numpy's generator seeded by ``seed``)."""
    nominal = load_params()
    rng = np.random.default_rng(seed)
    overrides: dict[str, object] = {}
    for key in PERTURBED:
        section, _, name = key.partition(".")
        overrides[key] = getattr(getattr(nominal, section), name) * float(rng.uniform(1 - spread, 1 + spread))
    overrides["damping.ratios"] = [ratio * float(rng.uniform(1 - spread, 1 + spread)) for ratio in nominal.damping.ratios]
    return load_params(None, overrides)


@dataclass(frozen=True)
class PlantTruth:
    """The plant's true values at the recording's start: freq_hz, damping (D_i), strain_gain
    (microstrain per rad/s^2: strain_per_moment sigma_i kappa_i), gyro_gain (s^2: psi_i kappa_i),
    tau_s (tau_A), params (for k_A(phi): ``params.actuator.gain_rad_s``), gyro_bias_rad_s (the
    bias's mean over the rest at the start: it drifts as a random walk)."""

    freq_hz: tuple[float, ...]
    damping: tuple[float, ...]
    strain_gain: tuple[float, ...]
    gyro_gain: tuple[float, ...]
    tau_s: float
    params: PlantParams
    gyro_bias_rad_s: float


def run_open_loop(params: PlantParams, length_m: float, payload_kg: float, angle_deg: float, valve: np.ndarray,
                  seed: int = 0) -> tuple[Recording, PlantTruth]:
    """Play ``valve`` (one command per 10 ms cycle) on a plant of ``params`` at ``length_m`` (m),
    ``payload_kg`` (kg), from rest at ``angle_deg``; the sensors' noise from ``seed``."""
    plant = Plant(params, length_m, payload_kg, angle_deg, seed)
    rows = []
    for u in valve.tolist():
        readings = sample(plant)
        rows.append((readings.angle_rad, readings.strain_microstrain, readings.gyro_rad_s,
                     plant.sensor_state.gyro_bias_rad_s))
        plant.set_command(u)
        plant.advance(TS_US)
    angle, strain, gyro, bias = (np.array(column) for column in zip(*rows))
    recording = Recording(TS_US * 1e-6, np.asarray(valve, np.float64), angle, strain, gyro,
                          float(length_m), float(payload_kg), f"emulator L={length_m:g} m, load={payload_kg:g} kg, "
                          f"{angle_deg:g} deg, seed {seed}")
    return recording, plant_truth(plant, float(np.mean(bias[:recording.rest_samples()])))


def plant_truth(plant: Plant, gyro_bias_rad_s: float) -> PlantTruth:
    """The true values of ``plant`` (at its length and load) with ``gyro_bias_rad_s`` (rad/s)
    as the bias's mean over the recording's first rest."""
    params, modes = plant.params, plant.modes
    return PlantTruth(
        freq_hz=tuple(modes.freq_hz.tolist()), damping=tuple(params.damping.ratios[:plant.n_modes]),
        strain_gain=tuple((params.sensors.strain_per_moment_microstrain_per_Nm * modes.sigma * modes.kappa).tolist()),
        gyro_gain=tuple((modes.psi * modes.kappa).tolist()), tau_s=params.actuator.tau_s, params=params,
        gyro_bias_rad_s=gyro_bias_rad_s)


#: when the ECU sends its valve frame after the sensor frames of its cycle (us)
VALVE_DELAY_US = 1000
#: LengthLoad's period in ECU cycles
LENGTH_LOAD_EVERY = 10


def recording_frames(recording: Recording, start_us: int = DEFAULT_START_US) -> Iterator[tuple[int, int, bytes]]:
    """(time us, frame id, payload) of ``recording`` as the bus carries it (dbc/ladder.dbc): per
    cycle k at start_us + k 10 ms every LENGTH_LOAD_EVERY cycles a LengthLoad frame,
    VALVE_DELAY_US later the ValveCommand of k, and the AngleEncoder, StrainGauge and TipGyro
    frames each its recording's delay before it (the emulator's: 0, with the valve frame, so
    that the trace reads back as the recording: tools.identify.signals.recording_from_trace)."""
    codec = load_codec()
    encoder, strain, gyro, length_load, valve = (codec[name] for name in (
        "AngleEncoder", "StrainGauge", "TipGyro", "LengthLoad", "ValveCommand"))
    steps = recording_steps()
    valve_values = dict.fromkeys(valve.signal_names, 0)
    period_us = int(round(recording.ts_s * 1e6))
    angle_us, strain_us, gyro_us = (VALVE_DELAY_US - int(round(delay * 1e6)) for delay in (
        recording.angle_delay_s, recording.strain_delay_s, recording.gyro_delay_s))
    for k, (word, angle, micro, rate) in enumerate(zip(valve_words(recording.valve.tolist()), recording.angle_rad.tolist(),
                                                   recording.strain_microstrain.tolist(), recording.gyro_rad_s.tolist())):
        t_us = start_us + k * period_us
        yield t_us + angle_us, encoder.frame_id, encoder.encode_dict({"Encoder_RaiseAngle": round(math.degrees(angle) / steps["angle"])}, k)
        yield t_us + strain_us, strain.frame_id, strain.encode_dict({"Strain_BaseStrain": round(micro / steps["strain"])}, k)
        yield t_us + gyro_us, gyro.frame_id, gyro.encode_dict({"Gyro_PitchRate": round(math.degrees(rate) / steps["gyro"])}, k)
        if k % LENGTH_LOAD_EVERY == 0:
            yield t_us, length_load.frame_id, length_load.encode_dict({
                "LengthLoad_LadderLength": round(recording.length_m / steps["length"]),
                "LengthLoad_CageLoad": round(recording.payload_kg / steps["load"])}, k // LENGTH_LOAD_EVERY)
        valve_values.update(Valve_Command=word, Valve_EcuCycle=k & 0xFFFF)
        yield t_us + VALVE_DELAY_US, valve.frame_id, valve.encode_dict(valve_values, k)


def recording_steps() -> dict[str, float]:
    """The raw steps of the recorded signals (docs/architecture.md): angle and gyro in deg and
    deg/s, strain in microstrain, length in m, load in kg (the committed file's sensors)."""
    sensors = load_params().sensors
    return {"angle": sensors.angle_step_deg, "strain": sensors.strain_step_microstrain,
            "gyro": sensors.gyro_step_deg_s, "length": sensors.length_step_m, "load": sensors.load_step_kg}
