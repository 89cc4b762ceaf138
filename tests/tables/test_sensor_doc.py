"""docs/can.md's sensor and actuator table: generated from the code, and it describes what
the plant emulator's sensors and valve really do."""
from __future__ import annotations

import math

import pytest

from plant_emulator.params import load_params
from plant_emulator.plant import Plant, TipForce
from plant_emulator.sensors import sample
from tools.tables import sensor_doc

QUIET = {"noise.strain_microstrain": 0.0, "noise.gyro_deg_s": 0.0, "noise.gyro_bias_deg_s": 0.0,
         "noise.gyro_drift_deg_s_per_sqrt_s": 0.0}


def doc_section() -> str:
    text = sensor_doc.DOC_PATH.read_text(encoding="utf-8")
    return text[text.index(sensor_doc.BEGIN):text.index(sensor_doc.END) + len(sensor_doc.END)]


def modal_rows(section: str) -> dict[tuple[float, float], list[float]]:
    """(L, payload) -> [f0, f1, strain/m v0, strain/m v1, gyro per m/s dv0, dv1] as ``section`` states them."""
    rows = {}
    for line in section.splitlines():
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        if len(cells) == 8 and cells[0].replace(".", "").isdigit():
            rows[float(cells[0]), float(cells[1])] = [float(cell) for cell in cells[2:]]
    return rows


def test_the_doc_holds_the_generated_section() -> None:
    assert doc_section() == sensor_doc.render(), "run `ladder tables generate`"


def test_the_numbers_follow_the_parameter_file() -> None:
    nominal = modal_rows(sensor_doc.render())
    doubled = modal_rows(sensor_doc.render(
        params=load_params(overrides={"sensors.strain_per_moment_microstrain_per_Nm": 8e-4})))
    assert len(nominal) == len(sensor_doc.LENGTHS_M) * len(sensor_doc.PAYLOADS_KG) == len(doubled)
    for key, row in nominal.items():
        assert doubled[key][2:4] == pytest.approx([2 * value for value in row[2:4]], abs=0.11)  # twice the strain (each rounded to 0.1)
        assert doubled[key][:2] + doubled[key][4:] == row[:2] + row[4:]  # the same frequencies and gyro


@pytest.mark.parametrize(("length_m", "payload_kg"), [(53.2, 300.0), (30.0, 0.0), (12.0, 300.0)])
def test_strain_gauge_and_gyro_read_what_the_table_says(length_m: float, payload_kg: float) -> None:
    """Push the emulated tip, then read its sensors: the doc's per-metre factors give the readings."""
    factors = modal_rows(doc_section())[length_m, payload_kg]
    plant = Plant(load_params(overrides=QUIET), length_m, payload_kg, 60.0)
    plant.apply_disturbance(TipForce(0, 200_000, 3000.0))
    plant.set_command(0.5)
    readings = []
    for _ in range(40):  # 0.4 s: both modes and the raising rate away from zero
        plant.advance(10_000)
        v, dv = plant.v_modes, plant.dv_modes
        reading = sample(plant)
        strain = factors[2] * v[0] + factors[3] * v[1]
        # the doc's factors carry 4 significant digits; the raw steps are 0.01 ustrain and 0.001 deg/s
        assert reading.strain_microstrain == pytest.approx(strain, rel=1e-3, abs=0.02)
        gyro = math.degrees(plant.dphi) + factors[4] * dv[0] + factors[5] * dv[1]
        assert math.degrees(reading.gyro_rad_s) == pytest.approx(gyro, rel=1e-3, abs=0.002)
        readings.append((reading.strain_microstrain, v[0]))
    assert max(abs(strain) for strain, _ in readings) > 1.0  # the push bent the ladder measurably
    largest = max(abs(v0) for _, v0 in readings)
    assert all(strain * v0 > 0 for strain, v0 in readings if abs(v0) > largest / 2)  # + strain: tip up (mode 0)


def test_valve_rates_match_the_table() -> None:
    """A full command from rest reaches the table's rate after the lag (5 tau_A: within 1 %)."""
    params = load_params()
    header, _, rates = [line for line in doc_section().splitlines() if line.startswith("| ")][-3:]
    angles = [float(cell) for cell in header.strip("|").split("|")[1:]]
    table = dict(zip(angles, [float(cell) for cell in rates.strip("|").split("|")[1:]]))
    for angle in (0.0, 65.0, 70.0):
        plant = Plant(params, 20.0, 0.0, angle)
        plant.set_command(1.0)
        plant.advance(270_000)
        assert math.degrees(plant.dphi) == pytest.approx(table[angle], rel=0.02)
        assert plant.dphi > 0  # positive command raises
