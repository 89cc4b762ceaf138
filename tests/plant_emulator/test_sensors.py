"""Sensors: quantization to the raw steps, signal definitions, noise, bias, determinism."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import plant_emulator.sensors as sensors_module
from plant_emulator.disturbances import TipForce
from plant_emulator.params import load_params
from plant_emulator.plant import Plant
from plant_emulator.sensors import RAW_RANGES, sample, sample_raw, to_raw

QUIET = load_params(overrides={f"noise.{key}": 0.0 for key in
                               ("angle_deg", "strain_microstrain", "gyro_deg_s", "gyro_bias_deg_s",
                                "gyro_drift_deg_s_per_sqrt_s", "length_m", "load_kg")})
NOISY = load_params()


def swaying_plant(params, seed=0):
    plant = Plant(params, 53.2, 250.0, 66.0, seed=seed)
    plant.apply_disturbance(TipForce(start_us=0, duration_us=400_000, peak_n=600.0))
    plant.advance(1_300_000)
    return plant


def test_to_raw_rounds_half_up_and_saturates():
    assert to_raw(2.5, 1.0, "gyro") == 3 and to_raw(-2.5, 1.0, "gyro") == -2
    assert to_raw(1e9, 1.0, "gyro") == 2**15 - 1 and to_raw(-1e9, 1.0, "gyro") == -2**15
    assert to_raw(-3.0, 1.0, "length") == 0


def test_noise_free_readings_are_the_truth_quantized():
    plant = swaying_plant(QUIET)
    readings = sample(plant)
    s = QUIET.sensors
    assert readings.raw["angle"] == math.floor(math.degrees(plant.phi) / 0.001 + 0.5)
    assert readings.angle_rad == math.radians(readings.raw["angle"] * 0.001)
    strain = s.strain_per_moment_microstrain_per_Nm * float(plant.modes.sigma @ plant.v_modes)
    assert abs(strain) > 1.0
    assert abs(readings.strain_microstrain - strain) <= 0.005 + 1e-9
    rate = plant.dphi + float(plant.modes.psi @ plant.dv_modes)
    assert abs(math.degrees(readings.gyro_rad_s - rate)) <= 0.0005 + 1e-9
    assert readings.length_m == 53.2 and readings.payload_kg == 250.0
    assert set(readings.raw) == set(RAW_RANGES) - {"lever"}
    assert readings.raw["length"] == 53_200 and readings.raw["load"] == 2_500


def test_strain_sees_mode_one_with_opposite_sign_and_the_gyro_sees_it_more():
    modes = swaying_plant(QUIET).modes
    assert modes.sigma[0] > 0 > modes.sigma[1]
    assert modes.psi[1] > 4 * modes.psi[0] > 0


def test_gyro_saturates_at_the_int16_range():
    plant = swaying_plant(QUIET)
    plant._state[1] = math.radians(50.0)
    assert sample(plant).raw["gyro"] == 2**15 - 1


def test_noise_levels_and_gyro_bias():
    plant = Plant(NOISY, 30.0, 100.0, 10.0, seed=11)
    strains, gyros, loads = [], [], []
    for _ in range(4000):
        plant.advance(10_000)
        readings = sample(plant)
        strains.append(readings.strain_microstrain)
        gyros.append(math.degrees(readings.gyro_rad_s))
        loads.append(readings.payload_kg)
    assert np.std(strains) == pytest.approx(0.5, rel=0.1)
    assert np.std(np.diff(gyros)) / math.sqrt(2) == pytest.approx(0.02, rel=0.1)
    assert np.std(loads) == pytest.approx(1.0, rel=0.1)
    assert np.mean(gyros[-100:]) == pytest.approx(math.degrees(plant.sensor_state.gyro_bias_rad_s), abs=0.01)
    # over 40 s the bias random-walk moves by about 0.002 * sqrt(40) deg/s, far below the bias itself
    assert abs(np.mean(gyros[:500]) - np.mean(gyros[-500:])) < 0.1


def test_initial_gyro_bias_differs_between_seeds():
    biases = {Plant(NOISY, 30.0, 0.0, 10.0, seed=seed).sensor_state.gyro_bias_rad_s for seed in range(5)}
    assert len(biases) == 5


def run_raw(params, seed):
    plant = Plant(params, 45.0, 100.0, 50.0, seed=seed)
    plant.apply_disturbance(TipForce(start_us=0, duration_us=500_000, peak_n=300.0, shape="one_minus_cosine"))
    rows = []
    for k in range(300):
        plant.set_command(0.5 * math.sin(0.1 * k))
        plant.advance(10_000)
        readings = sample(plant)
        rows.append([readings.raw[key] for key in ("angle", "strain", "gyro", "length", "load")])
    return np.array(rows)


def test_same_seed_gives_identical_readings_and_different_seeds_differ():
    first, again, other = run_raw(NOISY, 7), run_raw(NOISY, 7), run_raw(NOISY, 8)
    np.testing.assert_array_equal(first, again)
    assert np.count_nonzero(first[:, 1] != other[:, 1]) > 250  # strain noise differs
    assert np.count_nonzero(first[:, 2] != other[:, 2]) > 250  # gyro noise differs


def test_sample_raw_refuses_an_unknown_channel():
    with pytest.raises(KeyError, match="wind"):
        sample_raw(swaying_plant(QUIET), ("angle", "wind"))


def test_noise_block_size_does_not_change_the_readings(monkeypatch):
    reference = run_raw(NOISY, 5)
    monkeypatch.setattr(sensors_module, "_NOISE_BLOCK", 7)
    np.testing.assert_array_equal(run_raw(NOISY, 5), reference)


def test_gyro_bias_random_walk_grows_with_the_square_root_of_time():
    drifting = load_params(overrides={**{f"noise.{key}": 0.0 for key in ("gyro_deg_s", "gyro_bias_deg_s")},
                                      "noise.gyro_drift_deg_s_per_sqrt_s": 0.1})
    changes = []
    for seed in range(60):
        plant = Plant(drifting, 30.0, 100.0, 10.0, seed=seed)
        first = sample(plant).gyro_rad_s
        for _ in range(100):
            plant.advance(100_000)
            last = sample(plant).gyro_rad_s
        changes.append(math.degrees(last - first))
    assert np.std(changes) == pytest.approx(0.1 * math.sqrt(10.0), rel=0.25)


@given(st.floats(min_value=-30.0, max_value=30.0, allow_nan=False), st.sampled_from([0.001, 0.01, 0.1]))
def test_quantization_error_is_at_most_half_a_step(value, step):
    assert abs(to_raw(value, step, "strain") * step - value) <= step / 2 * (1 + 1e-9)
