"""Round trips of tools.identify on the emulator: plants whose parameters differ from the
committed file by up to +-15 % each, recorded with the identification experiment, identified
within 2 % on frequencies and 10 % on damping and gains (issue 16's bounds)."""
from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest

from tools.identify.core import Identification, identify
from plant_emulator.params import PlantParams, load_params
from tools.identify.experiment import (
    PlantTruth, identification_valve, perturbed_params, recording_frames, run_open_loop,
)
from tools.identify.params_fit import fit_params, write_params
from tools.identify.signals import IdentifyError, Recording, recording_from_trace
from tools.trace.synth import write_candump

LENGTHS_M, LOADS_KG, SEEDS, ANGLE_DEG = (53.2, 40.0, 30.0, 20.0), (0.0, 300.0), (1, 2), 60.0


@functools.lru_cache(maxsize=None)
def round_trip(length_m: float, payload_kg: float, seed: int) -> tuple[Recording, PlantTruth, Identification]:
    valve = identification_valve(load_params(), length_m, payload_kg, ANGLE_DEG)
    recording, truth = run_open_loop(perturbed_params(seed), length_m, payload_kg, ANGLE_DEG, valve, seed)
    return recording, truth, identify(recording)


def relative_error(estimate: float, truth: float) -> float:
    return abs(estimate / truth - 1.0)


CASES = [(length, load, seed) for length in LENGTHS_M for load in LOADS_KG for seed in SEEDS]


@pytest.mark.parametrize("length_m,payload_kg,seed", CASES)
def test_modes_within_the_issues_bounds(length_m: float, payload_kg: float, seed: int) -> None:
    _, truth, found = round_trip(length_m, payload_kg, seed)
    modes = found.modes
    for i in range(2):
        assert relative_error(modes.freq_hz[i].value, truth.freq_hz[i]) < 0.02, ("f", i)
        assert relative_error(modes.damping[i].value, truth.damping[i]) < 0.10, ("D", i)
        assert relative_error(modes.gyro_gain[i].value, truth.gyro_gain[i]) < 0.10, ("gyro gain", i)
    assert relative_error(modes.strain_gain[0].value, truth.strain_gain[0]) < 0.10


@pytest.mark.parametrize("length_m,payload_kg,seed", CASES)
def test_overtone_strain_gain_within_bound_where_determined_else_within_its_interval(
        length_m: float, payload_kg: float, seed: int) -> None:
    """The overtone's strain is near the gauge's noise on a short ladder: where the fit says the
    gain is determined to 10 % it is right to 10 %; elsewhere the truth lies in its interval."""
    _, truth, found = round_trip(length_m, payload_kg, seed)
    gain = found.modes.strain_gain[1]
    if gain.determined(0.1):
        assert relative_error(gain.value, truth.strain_gain[1]) < 0.10
    else:
        assert abs(gain.value - truth.strain_gain[1]) < 4.0 * gain.std


@pytest.mark.parametrize("length_m,payload_kg,seed", CASES[::3])
def test_actuator_and_bias(length_m: float, payload_kg: float, seed: int) -> None:
    _, truth, found = round_trip(length_m, payload_kg, seed)
    actuator = found.actuator
    assert relative_error(actuator.tau_s.value, truth.tau_s) < 0.10
    for gain, angle in zip(actuator.gains_rad_s, actuator.angles_rad):
        assert relative_error(gain.value, truth.params.actuator.gain_rad_s(angle)) < 0.02
    assert abs(found.gyro_bias_rad_s.value - truth.gyro_bias_rad_s) < 4.0 * found.gyro_bias_rad_s.std


def test_the_trace_path_reads_what_the_emulator_recorded(tmp_path: Path) -> None:
    recording, _, found = round_trip(40.0, 300.0, 1)
    trace = write_candump(tmp_path / "identify.log", recording_frames(recording))
    read = recording_from_trace(trace)
    for name in ("valve", "angle_rad", "strain_microstrain", "gyro_rad_s"):
        assert np.array_equal(getattr(read, name), getattr(recording, name)), name
    assert (read.ts_s, read.length_m, read.payload_kg) == (recording.ts_s, recording.length_m, recording.payload_kg)
    assert identify(read).modes.freq_hz == found.modes.freq_hz


def test_a_trace_without_the_gyro_says_what_to_record(tmp_path: Path) -> None:
    recording, _, _ = round_trip(40.0, 300.0, 1)
    gyro_id = 256
    frames = (frame for frame in recording_frames(recording) if frame[1] != gyro_id)
    trace = write_candump(tmp_path / "no_gyro.log", frames)
    with pytest.raises(IdentifyError, match="tip gyro"):
        recording_from_trace(trace)


@pytest.mark.parametrize("change,message", [
    (lambda r: dataclasses.replace(r, valve=r.valve[:500], angle_rad=r.angle_rad[:500],
                                   strain_microstrain=r.strain_microstrain[:500], gyro_rad_s=r.gyro_rad_s[:500]),
     "too short"),
    (lambda r: dataclasses.replace(r, valve=np.zeros_like(r.valve)), "no excitation"),
    (lambda r: dataclasses.replace(r, valve=np.roll(r.valve, -150)), "at rest first"),
])
def test_bad_recordings_say_what_recording_is_needed(change, message: str) -> None:
    recording, _, _ = round_trip(40.0, 300.0, 1)
    with pytest.raises(IdentifyError, match=message):
        identify(change(recording))


@pytest.mark.parametrize("angle_deg", [30.0, 60.0, 72.0])
def test_the_experiment_stays_below_the_flow_limit(angle_deg: float) -> None:
    """The fit does not model the rate clip: the commanded rate k_A(phi) |u| stays below it."""
    actuator = load_params().actuator
    valve = identification_valve(load_params(), 40.0, 300.0, angle_deg)
    assert 0.5 < np.abs(valve).max() * actuator.gain_rad_s(np.radians(angle_deg)) / actuator.max_rate_rad_s < 1.0


def fitted_file(seed: int, tmp: Path) -> tuple[PlantParams, PlantParams, dict[str, object]]:
    """(the perturbed plant's parameters, the file written from its identifications, the overrides)."""
    truth = perturbed_params(seed)
    found = []
    for length_m in LENGTHS_M[:3]:
        for payload_kg in LOADS_KG:
            recording, _ = run_open_loop(truth, length_m, payload_kg, ANGLE_DEG,
                                         identification_valve(load_params(), length_m, payload_kg, ANGLE_DEG), seed)
            found.append(identify(recording))
    overrides = fit_params(found, load_params())
    return truth, write_params(overrides, [f.source for f in found], tmp / f"identified_{seed}.toml"), overrides


@pytest.mark.parametrize("seed", SEEDS)
def test_the_parameter_file_from_identifications_at_three_lengths_and_two_loads(seed: int, tmp_path: Path) -> None:
    """The perturbed values come back within 2 % (0.5 % as measured), marked measured; the rest is the prior's."""
    truth, written, overrides = fitted_file(seed, tmp_path)
    for key in overrides:
        section, _, name = key.partition(".")
        value, true = getattr(getattr(written, section), name), getattr(getattr(truth, section), name)
        for got, want in zip(np.atleast_1d(value)[:2], np.atleast_1d(true)[:2]):
            assert relative_error(got, want) < 0.02, key
        assert written.provenance[key] == "identified"
    assert written.provenance["beam.ei_base_Nm2"] == load_params().provenance["beam.ei_base_Nm2"]


def test_one_load_cannot_tell_stiffness_from_mass() -> None:
    _, _, found = round_trip(40.0, 300.0, 1)
    with pytest.raises(IdentifyError, match="two cage loads"):
        fit_params([found], load_params())


def test_the_residuals_are_the_sensors_noise() -> None:
    """At 40 m the model is right: the residuals' RMS is the gauge's and the gyro's white noise
    (0.5 microstrain, 0.02 deg/s in the committed file) to 20 %."""
    _, truth, found = round_trip(40.0, 300.0, 1)
    modes, noise = found.modes, truth.params.noise
    assert modes.rms_strain == pytest.approx(float(np.sqrt(np.mean(modes.residual_strain ** 2))))
    assert modes.rms_strain == pytest.approx(noise.strain_microstrain, rel=0.2)
    assert modes.rms_gyro == pytest.approx(np.radians(noise.gyro_deg_s), rel=0.2)


def test_lost_frames_and_jitter_in_the_trace(tmp_path: Path) -> None:
    """1 % of every message's frames lost, the sensor frames' time stamps jittered by 0.3 ms:
    the cycle grid stays (the ECU's cycle counter), the identification stays within the bounds."""
    recording, truth, _ = round_trip(40.0, 300.0, 1)
    rng = np.random.default_rng(5)
    valve_id = 160
    frames = sorted(((t if frame_id == valve_id else t + int(rng.normal(0.0, 300.0)), frame_id, data)
                     for t, frame_id, data in recording_frames(recording) if rng.random() >= 0.01),
                    key=lambda frame: frame[0])
    read = recording_from_trace(write_candump(tmp_path / "lossy.log", frames))
    assert read.ts_s == recording.ts_s and len(recording.valve) - 3 <= len(read.valve) <= len(recording.valve)
    modes = identify(read).modes
    for i in range(2):
        assert relative_error(modes.freq_hz[i].value, truth.freq_hz[i]) < 0.02
        assert relative_error(modes.damping[i].value, truth.damping[i]) < 0.10
        assert relative_error(modes.gyro_gain[i].value, truth.gyro_gain[i]) < 0.10
