"""Sensor calibration errors and faults on the raw readings (plant_emulator.sensor_faults)."""
from __future__ import annotations

import pytest

from plant_emulator.disturbances import TipForce
from plant_emulator.params import load_params
from plant_emulator.plant import Plant
from plant_emulator.sensor_faults import SensorFault, perturbation
from plant_emulator.sensors import RAW_RANGES, sample

PARAMS = load_params()
TS_US = 10_000


def _record(scale=None, bias=None, faults=(), cycles=600):
    """Raw readings of a swaying plant every 10 ms, with the perturbations (None: none)."""
    plant = Plant(PARAMS, 53.2, 250.0, 66.0, seed=5)
    plant.apply_disturbance(TipForce(0, 300_000, 3000.0))
    plant.sensor_state.perturb = perturbation(PARAMS, scale or {}, bias or {}, list(faults), 5)
    rows = []
    for _ in range(cycles):
        rows.append(sample(plant))
        plant.advance(TS_US)
    return rows


CLEAN = _record()


def test_no_perturbation_is_no_hook():
    assert perturbation(PARAMS, {"gyro": 1.0}, {"gyro": 0.0}, [], 0) is None


def test_scale_and_bias_change_only_their_channel_as_documented():
    rows = _record(scale={"strain": 1.1}, bias={"gyro": 0.5})
    for clean, row in zip(CLEAN, rows):
        assert row.raw["angle"] == clean.raw["angle"] and row.raw["length"] == clean.raw["length"]
        assert abs(row.raw["strain"] - 1.1 * clean.raw["strain"]) <= 0.5
        assert abs(row.raw["gyro"] - clean.raw["gyro"] - 0.5 / PARAMS.sensors.gyro_step_deg_s) <= 0.5


def test_stuck_holds_the_last_value_before_its_start_until_its_end():
    rows = _record(faults=[SensorFault("gyro", "stuck", 2.0, 4.0)])
    before = [row.raw["gyro"] for row in rows[:200]]
    assert before == [row.raw["gyro"] for row in CLEAN[:200]]
    assert {row.raw["gyro"] for row in rows[200:400]} == {before[-1]}
    assert len({row.raw["gyro"] for row in CLEAN[200:400]}) > 10  # the clean gyro moves meanwhile
    assert [row.raw["gyro"] for row in rows[400:]] == [row.raw["gyro"] for row in CLEAN[400:]]


@pytest.mark.parametrize("kind, value, expected", [
    ("bias_step", 2.0, lambda t: 2.0),
    ("drift", 0.5, lambda t: 0.5 * (t - 1.0)),
])
def test_bias_step_and_drift_add_their_bias_from_their_start(kind, value, expected):
    rows = _record(faults=[SensorFault("strain", kind, 1.0, value=value)])
    step = PARAMS.sensors.strain_step_microstrain
    for clean, row in zip(CLEAN, rows):
        t = row.t_us * 1e-6
        added = expected(t) if t >= 1.0 else 0.0
        assert abs((row.raw["strain"] - clean.raw["strain"]) * step - added) <= step


def test_a_noise_burst_adds_noise_in_its_window_only_and_moves_no_other_stream():
    rows = _record(faults=[SensorFault("angle", "noise_burst", 1.0, 2.0, value=0.5)])
    differences = [(row.raw["angle"] - clean.raw["angle"]) * PARAMS.sensors.angle_step_deg
                   for clean, row in zip(CLEAN, rows)]
    assert all(difference == 0 for difference in differences[:100] + differences[200:])
    burst = differences[100:200]
    rms = (sum(d * d for d in burst) / len(burst)) ** 0.5
    assert 0.35 < rms < 0.65
    assert [row.raw["gyro"] for row in rows] == [row.raw["gyro"] for row in CLEAN]


def test_readings_saturate_to_the_raw_range():
    rows = _record(faults=[SensorFault("gyro", "bias_step", 0.0, value=1e5)], cycles=5)
    assert {row.raw["gyro"] for row in rows} == {RAW_RANGES["gyro"][1]}


def test_a_fault_of_an_unknown_sensor_or_kind_is_refused():
    with pytest.raises(ValueError, match="sensor 'wind' is unknown"):
        SensorFault("wind", "stuck", 1.0)
    with pytest.raises(ValueError, match="kind 'melted' is unknown"):
        SensorFault("gyro", "melted", 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="before end_s"):
        SensorFault("gyro", "stuck", 3.0, 2.0)
