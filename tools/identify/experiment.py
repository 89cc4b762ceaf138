"""The identification experiment and its open-loop run on the emulator.

:func:`identification_valve`: valve steps, then a burst at the overtone. :func:`valve_steps`: the valve held at rest (gyro bias), then pairs of opposite valve steps,
each followed by a free decay; the ladder ends where it started. The amplitude keeps the
commanded rate k_A(phi) |u| below the flow limit at the angles of the test, so the actuator
stays linear (the rate clip is not modelled by the fit).

:func:`run_open_loop` plays such a command on an emulated plant: the ECU's identification
mode without the bus (cycle k: sample the sensors at t_k, then hold u_k for one cycle).
:func:`plant_truth` gives the plant's true values of what :mod:`tools.identify` estimates,
so a round trip can be judged; :func:`recording_frames` writes a recording as the CAN frames
the bus would carry (to test the trace path: tools.trace.synth.write_candump).
"""
from __future__ import annotations

from dataclasses import dataclass

import math
from collections.abc import Iterator

import numpy as np

from can_io.codec import load_codec
from plant_emulator.params import PlantParams, load_params
from plant_emulator.plant import Plant
from plant_emulator.sensors import sample
from tools.core.scenario import TS_US
from tools.trace.synth import DEFAULT_START_US
from tools.identify.modal import prior_frequencies
from tools.identify.signals import Recording

#: the parameters :func:`perturbed_params` perturbs (and every damping ratio)
PERTURBED = ("beam.stiffness_scale", "beam.ladder_mass_kg", "beam.cage_mass_kg", "actuator.bandwidth_hz",
             "actuator.rate_at_reference_deg_s", "sensors.strain_per_moment_microstrain_per_Nm")
#: the experiment's default phases (s): rest first, then each step and the free decay after it
REST_S, STEP_S, DECAY_S = 2.0, 1.0, 8.0
#: Valve_Command's raw step (dbc/ladder.dbc: Q15) and raw range
VALVE_STEP, VALVE_RAW = 2.0 ** -15, (-2 ** 15, 2 ** 15 - 1)
#: the overtone burst's length and the rest after it (s)
BURST_S, BURST_DECAY_S = 6.0, 3.0


def identification_valve(prior: PlantParams, length_m: float, payload_kg: float, angle_deg: float) -> np.ndarray:
    """The identification experiment at ``length_m`` (m), ``payload_kg`` (kg) from ``angle_deg``:
    :func:`valve_steps` (mode 0, the drive, the bias), then a :func:`valve_burst` at the prior's
    overtone (steps barely excite it: the drive's lag and the gauge's small overtone gain), at the
    largest amplitude whose commanded rate k_A(phi) |u| stays 5 % below the flow limit (prior's
    geometry at ``angle_deg``); each command on the valve's Q15 step, as the ECU sends it."""
    actuator = prior.actuator
    limit = min(1.0, 0.95 * actuator.max_rate_rad_s / actuator.gain_rad_s(math.radians(angle_deg)))
    pieces = [valve_steps(min(0.5, limit))]
    frequencies = prior_frequencies(prior, length_m, payload_kg)
    if len(frequencies) > 1:
        pieces.append(valve_burst(float(frequencies[1]), limit, BURST_S, BURST_DECAY_S))
    return valve_words(np.concatenate(pieces)) * VALVE_STEP


def valve_words(valve: np.ndarray) -> np.ndarray:
    """The raw Valve_Command words (int64) of ``valve`` (-1..1): rounded to the Q15 step, saturated."""
    return np.clip(np.rint(np.asarray(valve) / VALVE_STEP), *VALVE_RAW).astype(np.int64)


def valve_steps(amplitude: float = 0.5, pairs: int = 2, rest_s: float = REST_S, step_s: float = STEP_S,
                decay_s: float = DECAY_S, ts_s: float = TS_US * 1e-6) -> np.ndarray:
    """The valve command per cycle (-1..1): ``rest_s`` at rest, then ``pairs`` times (+amplitude
    for ``step_s``, rest for ``decay_s``, -amplitude for ``step_s``, rest for ``decay_s``)."""
    if not 0.0 < amplitude <= 1.0:
        raise ValueError(f"amplitude {amplitude!r} must be in (0, 1]")
    def cycles(seconds: float) -> int:
        return int(round(seconds / ts_s))
    pieces = [np.zeros(cycles(rest_s))]
    for _ in range(pairs):
        for sign in (1.0, -1.0):
            pieces += [np.full(cycles(step_s), sign * amplitude), np.zeros(cycles(decay_s))]
    return np.concatenate(pieces)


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


def valve_burst(freq_hz: float, amplitude: float = 0.5, burst_s: float = 3.0, decay_s: float = 3.0,
                ts_s: float = TS_US * 1e-6) -> np.ndarray:
    """A square wave of the valve at ``freq_hz`` for ``burst_s`` (+-``amplitude``, starting up,
    ending at rest), then ``decay_s`` at rest: energy at an overtone that steps barely excite."""
    t = np.arange(int(round(burst_s / ts_s))) * ts_s
    wave = amplitude * np.where(np.sin(2.0 * math.pi * freq_hz * (t + 0.5 * ts_s)) >= 0.0, 1.0, -1.0)
    return np.concatenate([wave, np.zeros(int(round(decay_s / ts_s)))])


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
    modes, actuator = plant.modes, params.actuator
    n = plant.n_modes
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
    truth = PlantTruth(
        freq_hz=tuple(modes.freq_hz.tolist()), damping=tuple(params.damping.ratios[:n]),
        strain_gain=tuple((params.sensors.strain_per_moment_microstrain_per_Nm * modes.sigma * modes.kappa).tolist()),
        gyro_gain=tuple((modes.psi * modes.kappa).tolist()), tau_s=actuator.tau_s, params=params,
        gyro_bias_rad_s=float(np.mean(bias[:recording.rest_samples()])))
    return recording, truth


#: when the ECU sends its valve frame after the sensor frames of its cycle (us)
VALVE_DELAY_US = 1000
#: LengthLoad's period in ECU cycles
LENGTH_LOAD_EVERY = 10


def recording_frames(recording: Recording, start_us: int = DEFAULT_START_US) -> Iterator[tuple[int, int, bytes]]:
    """(time us, frame id, payload) of ``recording`` as the bus carries it (dbc/ladder.dbc): per
    cycle k at start_us + k 10 ms the AngleEncoder, StrainGauge and TipGyro frames, every
    LENGTH_LOAD_EVERY cycles a LengthLoad frame, VALVE_DELAY_US later the ValveCommand of k."""
    codec = load_codec()
    encoder, strain, gyro, length_load, valve = (codec[name] for name in (
        "AngleEncoder", "StrainGauge", "TipGyro", "LengthLoad", "ValveCommand"))
    steps = recording_steps()
    valve_values = dict.fromkeys(valve.signal_names, 0)
    period_us = int(round(recording.ts_s * 1e6))
    for k, (word, angle, micro, rate) in enumerate(zip(valve_words(recording.valve).tolist(), recording.angle_rad.tolist(),
                                                   recording.strain_microstrain.tolist(), recording.gyro_rad_s.tolist())):
        t_us = start_us + k * period_us
        yield t_us, encoder.frame_id, encoder.encode_dict({"Encoder_RaiseAngle": round(math.degrees(angle) / steps["angle"])}, k)
        yield t_us, strain.frame_id, strain.encode_dict({"Strain_BaseStrain": round(micro / steps["strain"])}, k)
        yield t_us, gyro.frame_id, gyro.encode_dict({"Gyro_PitchRate": round(math.degrees(rate) / steps["gyro"])}, k)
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
