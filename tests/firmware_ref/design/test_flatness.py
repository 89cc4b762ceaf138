"""Feedforward inversion and the k3 design rule (firmware_ref.design.flatness)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from firmware_ref.design.flatness import (
    K3_TARGET_DAMPING,
    design_k3,
    error_cubic_damping,
    feedforward_rate,
    reference_base_angle,
)
from firmware_ref.design.trajectory import TS_S, TrajectoryGenerator

TAU = 1 / (2 * math.pi * 3)


@pytest.mark.parametrize(("f0_hz", "notes_k3"), [(1.016, 109), (0.659, 62), (0.466, 44), (0.317, 31)])
def test_k3_rule_reproduces_the_notes_gains_for_damping_0_44(f0_hz, notes_k3):
    k3 = design_k3(2 * math.pi * f0_hz, TAU, target_damping=0.44)
    assert error_cubic_damping(k3, 2 * math.pi * f0_hz, TAU) == pytest.approx(0.44, abs=1e-9)
    assert k3 == pytest.approx(notes_k3, rel=0.06)


@pytest.mark.parametrize("f0_hz", [1.016, 0.738, 0.659, 0.466, 0.317])
def test_k3_rule_meets_the_target_damping_with_the_smallest_gain(f0_hz):
    omega0 = 2 * math.pi * f0_hz
    k3 = design_k3(omega0, TAU)
    assert error_cubic_damping(k3, omega0, TAU) == pytest.approx(K3_TARGET_DAMPING, abs=1e-9)
    assert error_cubic_damping(0.98 * k3, omega0, TAU) < K3_TARGET_DAMPING


def test_k3_is_capped_at_the_best_damping_where_the_target_is_out_of_reach():
    omega0 = 2 * math.pi * 1.75  # 12 m, empty cage
    k3 = design_k3(omega0, TAU)
    best = error_cubic_damping(k3, omega0, TAU)
    assert best < K3_TARGET_DAMPING
    for other in (0.9 * k3, 1.1 * k3):
        assert error_cubic_damping(other, omega0, TAU) < best


def test_feedforward_on_the_reference_moves_the_design_model_without_sway():
    """ZOH u_ff (evaluated mid-cycle) on the exact design model (actuator lag +
    undamped mode): the tip deflection follows v0_ref = kappa0 z3 and the flat
    output follows y~_ref; nothing swings once the reference is at rest."""
    omega0, kappa0, ka = 2 * math.pi * 0.317, -14.749, 0.05
    l_eff = -kappa0 * omega0**2
    # x = [phi, dphi, v, dv]; dv' = -w^2 v - L_eff ddphi (design model, eq. 4)
    a = np.array([[0, 1, 0, 0], [0, -1 / TAU, 0, 0], [0, 0, 0, 1], [0, l_eff / TAU, -omega0**2, 0]])
    b = np.array([0, ka / TAU, 0, -l_eff * ka / TAU])
    block = np.zeros((5, 5))
    block[:4, :4], block[:4, 4] = a, b
    step = scipy.linalg.expm(block * TS_S)
    generator = TrajectoryGenerator(math.radians(3.0), -1.0, 2.0)
    x = np.array([1.1345, 0.0, 0.0, 0.0])
    worst_v, worst_y, peak_v, residual = 0.0, 0.0, 0.0, 0.0
    for k in range(1200):
        ref = generator.step(1000 if k < 200 else 0, x[0])
        u = feedforward_rate(ref.z_mid, ref.nu, TAU, 1 / omega0**2) / ka
        worst_v = max(worst_v, abs(x[2] - kappa0 * ref.z[2]))
        worst_y = max(worst_y, abs(x[0] + x[2] / l_eff - ref.z[0]))
        peak_v = max(peak_v, abs(x[2]))
        if ref.at_rest:
            residual = max(residual, abs(x[2]))
        x = step[:4, :4] @ x + step[:4, 4] * u
    assert peak_v > 0.1  # the reference does bend the ladder (quasi-statically)
    assert worst_v < 2e-4 * peak_v and residual < 2e-4 * peak_v
    assert worst_y < 1e-5


def test_reference_base_angle_is_the_flat_output_minus_the_quasistatic_deflection():
    assert reference_base_angle((1.0, 0.0, 0.5, 0.0), 0.25) == pytest.approx(1.125)
