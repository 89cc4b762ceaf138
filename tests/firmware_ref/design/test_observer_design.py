"""Observer design: the paper's structured gain (notes' worked example), MIMO placement, ZOH."""
from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_ref.design.observer import (
    ModalNumbers,
    actuator_model_gains,
    continuous_poles,
    design_discrete_observer,
    mimo_gain,
    modal_model,
    output_matrix,
    structured_gain,
    zoh,
)

TS = 0.01
# notes section 3, L = 53.2 m, 500 kg (derived)
NUMBERS_53 = ModalNumbers(
    omega=(2 * math.pi * 0.317, 2 * math.pi * 1.530), damping=(0.02, 0.08),
    kappa=(-14.749, 0.06298), psi_ratio=6.537 / 1.393, sigma_ratio=-3.34,
)
PAPER_C = np.array([[1.0, 0, 0, 0, 0], [0, 1.0, 0, 1.0, 1.0]])  # paper eq. (14)


def sorted_eigs(matrix: np.ndarray) -> np.ndarray:
    values = np.linalg.eigvals(matrix)
    return values[np.lexsort((values.imag, values.real))]


def test_structured_gain_reproduces_the_notes_worked_example_at_53_2_m():
    a, _ = modal_model(NUMBERS_53)
    poles = continuous_poles(NUMBERS_53)
    np.testing.assert_allclose(poles[:2], [-2.79 + 2.84j, -2.79 - 2.84j], atol=0.01)
    np.testing.assert_allclose(poles[2:4], [-10.09 + 10.30j, -10.09 - 10.30j], atol=0.01)
    h = structured_gain(a, PAPER_C, poles)
    expected = np.array([[-5.497, 0], [-11.463, 0], [0.169, 1.341], [-3.704, -18.025], [15.167, -1.125]])
    np.testing.assert_allclose(h, expected, atol=2e-3)
    np.testing.assert_allclose(sorted_eigs(a + h @ PAPER_C), np.sort_complex(poles), atol=1e-9)


@pytest.mark.parametrize("variant", ["paper", "mimo"])
def test_discrete_observer_error_poles_are_exp_of_the_continuous_poles(variant):
    observer = design_discrete_observer(NUMBERS_53, variant, TS)
    wanted = np.exp(continuous_poles(NUMBERS_53) * TS)
    np.testing.assert_allclose(sorted_eigs(observer.error_matrix()), sorted_eigs(np.diag(wanted)), atol=1e-9)
    np.testing.assert_array_equal(observer.c, output_matrix(NUMBERS_53, variant))


def test_paper_gain_never_corrects_v0_from_the_gyro_and_mimo_models_the_leakage():
    paper = design_discrete_observer(NUMBERS_53, "paper", TS)
    assert np.all(paper.m[:2, 1] == pytest.approx(0.0, abs=1e-12))
    assert paper.c[0, 2] == 0.0
    mimo = design_discrete_observer(NUMBERS_53, "mimo", TS)
    assert mimo.c[0, 2] == pytest.approx(-3.34) and abs(mimo.m[0, 1]) > 1e-3


def test_mimo_gain_places_continuous_poles_too():
    a, _ = modal_model(NUMBERS_53)
    c = output_matrix(NUMBERS_53, "mimo")
    poles = continuous_poles(NUMBERS_53)
    np.testing.assert_allclose(sorted_eigs(a + mimo_gain(a, c, poles) @ c), np.sort_complex(poles), atol=1e-8)


def test_zoh_matches_a_fine_euler_integration_of_the_modal_model():
    a, b = modal_model(NUMBERS_53)
    ad, bd = zoh(a, b, TS)
    x, steps = np.array([0.1, -0.2, 0.01, 0.3, 0.05]), 20000
    fine = x.copy()
    for _ in range(steps):
        fine = fine + TS / steps * (a @ fine + b * 0.7)
    np.testing.assert_allclose(ad @ x + bd * 0.7, fine, rtol=0, atol=1e-6)


def test_unobservable_model_is_refused():
    numbers = ModalNumbers(omega=(2.0, 0.0), damping=(0.02, 0.08), kappa=(-1.0, 0.0), psi_ratio=1.0, sigma_ratio=0.0)
    a, _ = modal_model(numbers)
    with pytest.raises(ValueError, match="not observable"):
        structured_gain(a, PAPER_C, continuous_poles(NUMBERS_53))


def test_actuator_model_gains_place_both_error_poles():
    tau = 1 / (2 * math.pi * 3)
    gain_phi, gain_dphi = actuator_model_gains(tau, TS, (25.0, 40.0))
    decay = math.exp(-TS / tau)
    ad = np.array([[1.0, tau * (1 - decay)], [0.0, decay]])
    error = ad @ (np.eye(2) - np.array([[gain_phi], [gain_dphi]]) @ np.array([[1.0, 0.0]]))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(error).real), np.exp(-np.array([40.0, 25.0]) * TS), rtol=1e-9)
