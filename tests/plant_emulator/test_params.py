"""Plant parameter file: content, provenance, overrides and cross-key checks."""
from __future__ import annotations

import math
import re

import pytest

from plant_emulator.config import ConfigError
from plant_emulator.params import DEFAULT_PARAMS_PATH, VALUE_SCHEMA, load_params

PARAMS = load_params()


def test_beam_follows_the_notes():
    beam = PARAMS.beam
    masses = beam.section_masses_kg()
    assert len(masses) == 6 and sum(masses) == pytest.approx(4820.0)
    assert all(b / a == pytest.approx(0.8) for a, b in zip(masses, masses[1:]))
    ei = beam.section_ei_Nm2()
    assert ei[0] == 9e8 and ei[1] == pytest.approx(5.4e8)
    assert beam.base_spring_Nm_per_rad == 3e7 and beam.cage_mass_kg == 200.0
    assert (beam.length_min_m, beam.length_max_m, beam.mode_count) == (12.0, 53.2, 2)
    assert PARAMS.damping.ratios[:2] == (0.02, 0.08)


def test_actuator_follows_the_paper():
    actuator = PARAMS.actuator
    assert actuator.tau_s == pytest.approx(1 / (2 * math.pi * 3.0))
    assert (actuator.end_stop_min_deg, actuator.end_stop_max_deg, actuator.max_rate_deg_s) == (-12.0, 75.0, 3.0)


def test_sensor_steps_are_the_raw_steps_of_the_architecture():
    sensors = PARAMS.sensors
    assert (sensors.angle_step_deg, sensors.strain_step_microstrain, sensors.gyro_step_deg_s,
            sensors.length_step_m, sensors.load_step_kg) == (0.001, 0.01, 0.001, 0.001, 0.1)


def test_every_value_has_a_provenance_mark():
    assert set(PARAMS.provenance) == {key for key in VALUE_SCHEMA}
    assert PARAMS.provenance["beam.ladder_mass_kg"] == "paper"
    assert PARAMS.provenance["beam.ei_base_Nm2"] == "derived"
    assert PARAMS.provenance["actuator.bandwidth_hz"] == "paper"
    assert PARAMS.provenance["damping.ratios"] == "derived"


def test_overrides_replace_values_and_are_checked():
    stiff = load_params(overrides={"beam.stiffness_scale": 1.1, "beam.mode_count": 3})
    assert stiff.beam.section_ei_Nm2()[0] == pytest.approx(9.9e8)
    assert stiff.beam.mode_count == 3 and stiff.actuator == PARAMS.actuator
    with pytest.raises(ConfigError, match=r"overrides: beam.stiffness_scale = -1 is out of range \(must be in \(0, 10\]\)"):
        load_params(overrides={"beam.stiffness_scale": -1})
    with pytest.raises(ConfigError, match="overrides: unknown key beam.stifness_scale.*did you mean beam.stiffness_scale"):
        load_params(overrides={"beam.stifness_scale": 1.1})


@pytest.mark.parametrize("overrides, message", [
    ({"beam.mode_count": 3, "damping.ratios": [0.02, 0.08]}, "give one damping ratio per mode"),
    ({"beam.length_max_m": 70.0}, r"must lie within \[10.5, 63\] m"),
    ({"beam.length_min_m": 60.0}, "must be smaller than beam.length_max_m"),
    ({"actuator.end_stop_min_deg": 80.0}, "end_stop_min_deg must be smaller"),
    ({"actuator.cylinder_anchor_y_m": 1.9}, "cylinder geometry"),
])
def test_inconsistent_parameters_are_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_params(overrides=overrides)


def test_a_file_without_a_provenance_mark_is_refused(tmp_path):
    text = DEFAULT_PARAMS_PATH.read_text()
    edited = re.sub(r'\nei_base_Nm2 = "derived"', "", text)
    path = tmp_path / "identified.toml"
    path.write_text(edited)
    with pytest.raises(ConfigError, match=r"identified.toml: missing required key provenance.beam.ei_base_Nm2"):
        load_params(path)


def test_a_user_file_with_measured_values_loads(tmp_path):
    text = DEFAULT_PARAMS_PATH.read_text().replace("ei_base_Nm2 = 9.0e8", "ei_base_Nm2 = 8.5e8")
    text = text.replace('ei_base_Nm2 = "derived"', 'ei_base_Nm2 = "measured"')
    path = tmp_path / "identified.toml"
    path.write_text(text)
    params = load_params(path)
    assert params.beam.ei_base_Nm2 == 8.5e8 and params.provenance["beam.ei_base_Nm2"] == "measured"
