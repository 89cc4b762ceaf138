"""The MIMO observer under a stiffness error of +-10 % (docs/controller.md, section 5,
"Stiffness error"): where the 5x bound of `ladder run` holds with the tables' strain
sensitivity, why it does not at 40 m, and that the on-line strain-gain estimate (the
controller's ``adaptation``, on by default) restores it. Figures printed: run with ``-rP``.

The experiment is `ladder run`'s (tools.run.experiments.observer_separation: the lever
as a square wave at the model's f1, uncontrolled; raw-strain RMS error / v0_hat RMS
error). A stiffness factor k scales EI and the base spring: the frequencies move by
sqrt(k), the mode shapes stay, so the gyro's sensitivity psi stays and the strain
gauge's sigma (base moment per tip deflection) moves by k.
"""
from __future__ import annotations

import functools
import tomllib
from pathlib import Path

import pytest

from firmware_ref.design.controller import ControllerConfig
from firmware_ref.design.schedule import SHARED_COEFFICIENTS, Schedule
from plant_emulator.params import DEFAULT_PARAMS_PATH, load_params, scaled_params
from tools.core import loop, scenario as scenario_module
from tools.core.scenario import Scenario
from tools.run import experiments
from tools.tables import design as tables

REQUIRED = 5.0  # the bound of `ladder run` (observer.improvement.mimo, L >= 40 m)
STIFFNESS = [0.9, 1.1]


def improvement(scenario: Scenario) -> float:
    figures = experiments.observer_separation(scenario)
    plant = scenario.params_path.name if scenario.params_path else f"the model x{scenario.stiffness_factor}"
    print(f"{scenario.length_m} m {scenario.payload_kg:.0f} kg, plant stiffness {plant}: raw strain RMS "
          f"error {figures.rms_strain * 1000:.1f} mm, mimo {figures.improvement('mimo'):.2f}x")
    return figures.improvement("mimo")


@pytest.mark.parametrize("stiffness", STIFFNESS)
@pytest.mark.parametrize("payload_kg", [0.0, 300.0])
def test_the_committed_observer_holds_5x_at_53_2_m_under_stiffness_error(payload_kg, stiffness):
    """At 53.2 m the leaked overtone (sigma1/sigma0 = -3.3) dominates the raw strain's
    error, so removing it beats the raw signal more than 5x despite the 10 % gain error."""
    assert improvement(Scenario(length_m=53.2, payload_kg=payload_kg, stiffness_factor=stiffness)) >= REQUIRED


def identified_params(tmp_path: Path, stiffness: float) -> Path:
    """A parameter file of the ladder whose stiffness was identified as ``stiffness`` x the model."""
    text = DEFAULT_PARAMS_PATH.read_text(encoding="utf-8")
    nominal = tomllib.loads(text)["beam"]["stiffness_scale"]
    line = next(line for line in text.splitlines() if line.startswith("stiffness_scale ="))
    path = tmp_path / f"identified_x{stiffness}.toml"
    path.write_text(text.replace(line, f"stiffness_scale = {nominal * stiffness!r}", 1), encoding="utf-8")
    assert load_params(path).beam.stiffness_scale == pytest.approx(nominal * stiffness)
    return path


def frequencies_only(stiffness: float) -> Schedule:
    """Tables designed for the plant's frequencies (the model at ``stiffness``) but the
    model's strain sensitivity: what scheduling on a measured frequency would give if the
    strain gauge's conversion stayed the model's."""
    column = SHARED_COEFFICIENTS.index("strain_to_deflection")
    nominal = tables.build(load_params(), "nominal")
    module = tables.build(scaled_params(stiffness_factor=stiffness), "frequencies")
    module.NODES_SHARED = tuple(row[:column] + (own[column],) + row[column + 1:]
                                for row, own in zip(module.NODES_SHARED, nominal.NODES_SHARED))
    return Schedule(module)


@pytest.mark.slow
@pytest.mark.parametrize("stiffness", STIFFNESS)
@pytest.mark.parametrize("payload_kg", [0.0, 300.0])
def test_at_40_m_the_strain_gauge_sensitivity_is_the_limit_the_estimate_lifts(tmp_path, monkeypatch, payload_kg,
                                                                             stiffness):
    """At 40 m the committed tables without the on-line estimate miss 5x under +-10 % stiffness
    (docs/controller.md section 5); tables of the identified stiffness (`ladder tables generate
    --params`) restore it, and so does the estimate (the controller as committed); correcting the
    model's frequencies alone does not: the strain gauge's sensitivity is what the observer lacks."""
    plant = Scenario(length_m=40.0, payload_kg=payload_kg, stiffness_factor=stiffness)
    adapted = improvement(plant)
    monkeypatch.setattr(scenario_module, "ControllerConfig", functools.partial(ControllerConfig, adaptation=False))
    assert scenario_module.controller_config(plant).adaptation is False  # the patch reaches the loops
    committed = improvement(plant)
    identified = improvement(Scenario(length_m=40.0, payload_kg=payload_kg,
                                      params_path=identified_params(tmp_path, stiffness)))
    schedule = frequencies_only(stiffness)
    monkeypatch.setattr(loop, "design_schedule", lambda scenario: schedule)
    frequencies = improvement(plant)
    print(f"  adapted {adapted:.2f}x; without the estimate: committed tables {committed:.2f}x, identified "
          f"stiffness {identified:.2f}x, frequencies only {frequencies:.2f}x")
    assert adapted >= REQUIRED
    assert identified >= REQUIRED
    assert committed < REQUIRED
    assert frequencies < REQUIRED
