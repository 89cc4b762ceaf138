"""The scenario-file writer: what ``scenario_text`` writes, ``load_scenario`` reads back equal."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from can_io.nodes.plant import FrameFault
from plant_emulator.lever import LeverProfile, named_profile, profile_from_seconds
from plant_emulator.params import DEFAULT_PARAMS_PATH
from plant_emulator.plant import LoadStep, Telescope, TipForce
from tools.core.scenario import Scenario, with_changes
from tools.core.scenario_file import _WRITERS, NOT_IN_FILES, load_scenario, scenario_text
from tools.errors import UserError


def _comparable(scenario: Scenario) -> Scenario:
    """``scenario`` with its lever as the profile's content (a LeverProfile compares by identity)."""
    lever = named_profile(scenario.lever) if isinstance(scenario.lever, str) else scenario.lever
    assert isinstance(lever, LeverProfile)
    return with_changes(scenario, lever=(lever.points, lever.duration_us, lever.start_angle_deg))


def _round_trip(tmp_path: Path, scenario: Scenario, name: str = "worst") -> tuple[str, Scenario]:
    path = tmp_path / f"{name}.toml"
    path.write_text(scenario_text(scenario, name), encoding="utf-8")
    return load_scenario(path)


SCENARIOS = {
    "paper": Scenario(),
    "factors": Scenario(length_m=40.0, payload_kg=0.0, stiffness_factor=0.9, mass_factor=1.1 + 1e-12,
                        controller="design", observer="paper", seed=2**59 + 12345, mode="feedforward"),
    "disturbances": Scenario(length_m=27.3, disturbances=(
        TipForce(2_000_000, 200_000, 2000.0), TipForce(7_500_001, 1_000_000, -350.5, "one_minus_cosine"),
        LoadStep(5_000_000, 100.0), Telescope(9_000_000, 30.0, 0.25)), duration_s=12.5, start_angle_deg=50.0),
    "another lever": Scenario(lever="paper_raise_65_71", tables="committed", params_path=DEFAULT_PARAMS_PATH.resolve()),
    "tables file": Scenario(length_m=40.0, stiffness_factor=0.9, tables=DEFAULT_PARAMS_PATH.resolve()),
    "scripted lever": Scenario(lever=profile_from_seconds("mine", [(0.0, 0.0, False), (0.5, 0.0, True),
                                                                   (1.25, -0.7, True), (3.000001, 0.0, True)],
                                                          9.0, 68.5)),
    "bus": Scenario(jitter_us=2500, error_frames_per_s=12.5, faults=(
        FrameFault("TipGyro", "loss", 1_000_000, None, 0.05), FrameFault("StrainGauge", "silent", 2_000_000, 2_300_000))),
}


@pytest.mark.parametrize("label", SCENARIOS)
def test_a_written_scenario_reads_back_equal(tmp_path, label):
    scenario = SCENARIOS[label]
    name, read = _round_trip(tmp_path, scenario)
    assert name == "worst"
    assert _comparable(read) == _comparable(scenario)


def test_a_named_profile_with_another_duration_and_start_is_written_by_name(tmp_path):
    paper = named_profile("paper_raise_65_71")
    lever = LeverProfile(paper.name, paper.points, paper.duration_us + 1_500_000, 61.0, paper.description)
    text = scenario_text(Scenario(lever=lever), "longer")
    assert 'profile = "paper_raise_65_71"' in text and "segments" not in text
    _, read = _round_trip(tmp_path, Scenario(lever=lever))
    assert _comparable(read) == _comparable(Scenario(lever=lever))


def test_every_scenario_field_is_written_or_listed_as_not_in_files():
    fields = {field.name for field in dataclasses.fields(Scenario)}
    assert fields == set(_WRITERS) | NOT_IN_FILES
    assert not set(_WRITERS) & NOT_IN_FILES


def test_a_field_no_scenario_file_sets_is_refused_by_name():
    with pytest.raises(UserError, match="latency_us = 500 cannot be written"):
        scenario_text(Scenario(latency_us=500), "x")


def test_names_with_quotes_and_unicode_survive(tmp_path):
    name, _ = _round_trip(tmp_path, Scenario(), 'worst "case" \\ µ')
    assert name == 'worst "case" \\ µ'


def test_a_loss_rate_is_refused_on_another_frame_fault_kind(tmp_path):
    from plant_emulator.config import ConfigError

    path = tmp_path / "bad.toml"
    path.write_text('[[frame_fault]]\nmessage = "TipGyro"\nkind = "crc"\nstart_s = 1.0\nrate = 0.5\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"frame_fault\[0\].rate = 0.5 applies to kind 'loss' only"):
        load_scenario(path)
