"""Beam model against the derived table of ladder-notes.md section 3 and physical checks."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant_emulator.beam import modal_set
from plant_emulator.params import load_params

BEAM = load_params().beam

# ladder-notes.md section 3, tip mass 500 kg:
# L, f0, f1, kappa0, kappa1, psi0 L, psi1 L, sigma1/sigma0
NOTES_TABLE_500KG = [
    (12.0, 1.608, 34.58, -0.1183, 0.00000, 1.019, 4.923, -3.00),
    (20.0, 1.016, 11.14, -0.4999, 0.00008, 1.063, 6.144, -1.63),
    (30.0, 0.659, 4.677, -1.8186, 0.00156, 1.147, 6.065, -1.81),
    (40.0, 0.466, 2.612, -4.9822, 0.01106, 1.251, 6.103, -2.35),
    (45.0, 0.398, 2.057, -7.7772, 0.02445, 1.313, 6.227, -2.75),
    (50.0, 0.345, 1.701, -11.591, 0.04516, 1.365, 6.430, -3.11),
    (53.2, 0.317, 1.530, -14.749, 0.06298, 1.393, 6.537, -3.34),
]
# L, f0, f1 at 200 kg; kappa0, kappa1 given at 53.2 m only
NOTES_TABLE_200KG = [(30.0, 0.738, 5.585), (40.0, 0.525, 3.017), (53.2, 0.360, 1.714)]


@pytest.mark.parametrize("row", NOTES_TABLE_500KG, ids=lambda row: f"L{row[0]}")
def test_modal_set_reproduces_the_notes_table_at_500kg(row):
    length, *expected = row
    modes = modal_set(BEAM, length, 500.0, 2)
    ours = [modes.freq_hz[0], modes.freq_hz[1], modes.kappa[0], modes.kappa[1],
            modes.psi[0] * length, modes.psi[1] * length, modes.sigma[1] / modes.sigma[0]]
    for name, value, reference in zip(["f0", "f1", "kappa0", "kappa1", "psi0L", "psi1L", "sigma ratio"], ours, expected):
        if abs(reference) < 1e-3:  # kappa1 printed as 0.00000 / 0.00008
            assert abs(value - reference) < 2e-5, name
        else:
            assert value == pytest.approx(reference, rel=0.015), name


@pytest.mark.parametrize("length, f0, f1", NOTES_TABLE_200KG)
def test_modal_set_reproduces_the_notes_frequencies_at_200kg(length, f0, f1):
    modes = modal_set(BEAM, length, 200.0, 2)
    assert modes.freq_hz[0] == pytest.approx(f0, rel=0.01)
    assert modes.freq_hz[1] == pytest.approx(f1, rel=0.01)


def test_kappa_at_full_length_empty_cage_matches_the_notes():
    modes = modal_set(BEAM, 53.2, 200.0, 2)
    assert modes.kappa[0] == pytest.approx(-11.59, rel=0.01)
    assert modes.kappa[1] == pytest.approx(0.0603, rel=0.01)


def test_stiffness_scale_scales_frequencies_by_its_square_root():
    stiff = dataclasses.replace(BEAM, stiffness_scale=1.1)
    nominal, scaled = modal_set(BEAM, 45.0, 400.0, 3), modal_set(stiff, 45.0, 400.0, 3)
    np.testing.assert_allclose(scaled.freq_hz, nominal.freq_hz * np.sqrt(1.1), rtol=1e-9)
    np.testing.assert_allclose(scaled.kappa, nominal.kappa / 1.1, rtol=1e-8)
    np.testing.assert_allclose(scaled.psi, nominal.psi, rtol=1e-8)
    np.testing.assert_allclose(scaled.sigma, nominal.sigma * 1.1, rtol=1e-8)


def test_short_stiff_ladder_turns_as_a_rigid_body_on_the_pivot_spring():
    # Huge EI: the ladder is rigid, mode 0 is the rotation on the base spring.
    rigid = dataclasses.replace(BEAM, ei_base_Nm2=1e14)
    length, tip_mass = 30.0, 500.0
    modes = modal_set(rigid, length, tip_mass, 1)
    starts = np.arange(6) * (length - 10.5) / 5
    masses = np.array(BEAM.section_masses_kg())
    inertia = np.sum(masses * ((starts + 10.5) ** 3 - starts**3) / (3 * 10.5)) + tip_mass * length**2
    assert modes.omega[0] == pytest.approx(np.sqrt(BEAM.base_spring_Nm_per_rad / inertia), rel=1e-5)
    assert modes.psi[0] * length == pytest.approx(1.0, rel=1e-5)  # slope = deflection / L
    # the spring's static rotation per ddphi_A is -1/omega0^2, so L_eff = L
    assert -modes.kappa[0] * modes.omega[0] ** 2 == pytest.approx(length, rel=1e-5)


def test_modal_parameters_vary_smoothly_with_length():
    # 10 cm grid across the section-end crossings (21, 23.6, 28, 36.75 m)
    lengths = np.linspace(12.0, 53.2, 413)
    sets = [modal_set(BEAM, L, 500.0, 2) for L in lengths]
    f = np.log([m.freq_hz for m in sets])
    kappa = np.log(np.abs([m.kappa for m in sets]))
    assert np.all(np.diff(f, axis=0) < 0)
    for curve in (f, kappa):
        bend = curve[1:-1] - 0.5 * (curve[:-2] + curve[2:])
        assert np.max(np.abs(bend)) < 2e-3


def test_modal_arrays_are_read_only_and_cached():
    first = modal_set(BEAM, 41.0, 350.0, 2)
    assert modal_set(BEAM, 41.0, 350.0, 2) is first
    with pytest.raises(ValueError):
        first.omega[0] = 1.0


@pytest.mark.parametrize("length, mass, n_modes, message", [
    (9.0, 500.0, 2, "outside what the 6 sections"),
    (64.0, 500.0, 2, "outside what the 6 sections"),
    (30.0, -1.0, 2, "tip mass"),
    (30.0, 500.0, 0, "n_modes"),
])
def test_modal_set_rejects_impossible_requests(length, mass, n_modes, message):
    with pytest.raises(ValueError, match=message):
        modal_set(BEAM, length, mass, n_modes)
