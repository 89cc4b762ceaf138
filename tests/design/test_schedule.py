"""Gain schedule: interpolation, clamping, dense-grid stability (the generation: tests/tables/)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_ref.design.flatness import design_k3
from firmware_ref.design.observer import zoh
from firmware_ref.design.schedule import (
    CRUISE_MARGIN,
    OVERTONE_MODEL_MAX_HZ,
    SHARED_COEFFICIENTS,
    VARIANT_COEFFICIENTS,
    design_node,
    load_default,
)
from plant_emulator.params import load_params
from tools.tables.design import node_inputs

PARAMS = load_params()
SCHEDULE = load_default()
NAMES = SHARED_COEFFICIENTS + VARIANT_COEFFICIENTS
TS = 0.01


def coefficient(length_m: float, payload_kg: float, name: str, variant: str = "mimo") -> float:
    return SCHEDULE.coefficients(length_m, payload_kg, variant)[NAMES.index(name)]


def error_matrix(values: list[float]) -> np.ndarray:
    c = dict(zip(NAMES, values))
    ad = np.zeros((5, 5))
    ad[0, :2] = c["ad00"], c["ad01"]
    ad[1, :2] = c["ad10"], c["ad11"]
    ad[2, 2:4] = c["ad22"], c["ad23"]
    ad[3, 2:4] = c["ad32"], c["ad33"]
    ad[4, 4] = 1.0
    out = np.array([[1.0, 0, c["c_sigma"], 0, 0], [0, 1.0, 0, c["c_psi"], 1.0]])
    gain = np.array([[c[f"m{i}{j}"] for j in range(2)] for i in range(5)])
    return ad @ (np.eye(5) - gain @ out)


def test_axes_have_power_of_two_spacing_and_cover_the_plant_ranges():
    for axis, low, high in ((SCHEDULE.length_axis, 12000, 53200), (SCHEDULE.payload_axis, 0, 3000),
                            (SCHEDULE.angle_axis, -12000, 75000)):
        assert axis.shift >= 8
        assert axis.node_raw(0) <= low and axis.node_raw(axis.count - 1) >= high
        assert axis.node_raw(1) - axis.node_raw(0) == 1 << axis.shift


def test_interpolation_is_exact_at_nodes_and_clamps_outside_the_grid():
    axis, payload = SCHEDULE.length_axis, SCHEDULE.payload_axis
    length_m, payload_kg = axis.node_raw(5) / 1000, payload.node_raw(2) / 10
    node = design_node(node_inputs(PARAMS, length_m, payload_kg), PARAMS.actuator.tau_s,
                       PARAMS.sensors.strain_per_moment_microstrain_per_Nm, TS)
    values = SCHEDULE.coefficients(length_m, payload_kg, "paper")
    expected = [node[n] for n in SHARED_COEFFICIENTS] + [node[f"paper.{n}"] for n in VARIANT_COEFFICIENTS]
    np.testing.assert_allclose(values, expected, rtol=1e-11, atol=1e-14)
    assert SCHEDULE.coefficients(5.0, -40.0, "mimo") == SCHEDULE.coefficients(axis.node_raw(0) / 1000, 0.0, "mimo")
    top = (axis.node_raw(axis.count - 1) / 1000, payload.node_raw(payload.count - 1) / 10)
    assert SCHEDULE.coefficients(80.0, 900.0, "mimo") == SCHEDULE.coefficients(*top, "mimo")


@pytest.mark.parametrize("variant", ["mimo", "paper"])
def test_interpolated_observer_is_stable_on_a_dense_grid(variant):
    """Spectral radius of the interpolated Ad (I - M C) between the nodes, designed
    maximum exp(-0.5 Ts) = 0.99501 (the offset pole)."""
    worst = max(
        max(abs(np.linalg.eigvals(error_matrix(SCHEDULE.coefficients(length, payload, variant)))))
        for length in np.arange(12.0, 53.25, 0.1) for payload in (0.0, 75.0, 150.0, 225.0, 300.0)
    )
    assert worst < 0.999


def test_interpolated_gains_are_close_to_the_exact_design_between_nodes():
    """Measured worst cases on a 0.4 m grid: k3 7.2 % (at 19.6 m, 250 kg, where the
    damping target stops being reachable and k3 has a kink), kappa0 1.7 %, 1/w0^2 0.6 %."""
    tau, strain = PARAMS.actuator.tau_s, PARAMS.sensors.strain_per_moment_microstrain_per_Nm
    tolerances = {"k3": 0.08, "kappa0": 0.02, "inv_w0_sq": 0.01, "inv_l_eff": 0.01, "gyro_to_rate": 0.002,
                  "strain_to_deflection": 0.002}
    for length in np.arange(12.3, 53.2, 1.3):
        for payload in (25.0, 150.0, 275.0):
            exact = design_node(node_inputs(PARAMS, length, payload), tau, strain, TS)
            for name, tolerance in tolerances.items():
                assert coefficient(length, payload, name) == pytest.approx(exact[name], rel=tolerance), (name, length)


def test_k3_is_scheduled_on_length_and_mass():
    assert coefficient(20.0, 300.0, "k3") > 3.0 * coefficient(53.2, 300.0, "k3")
    assert coefficient(53.2, 0.0, "k3") > coefficient(53.2, 300.0, "k3")
    omega0 = float(node_inputs(PARAMS, 53.2, 300.0).omega[0])
    assert coefficient(53.2, 300.0, "k3") == pytest.approx(design_k3(omega0, PARAMS.actuator.tau_s), rel=0.01)


def test_overtone_model_is_clamped_where_it_cannot_be_sampled():
    """Short ladders (f1 > 10 Hz): the mode-1 block is the ZOH of a 10 Hz mode, the
    same at 12 m and 14 m, while the fundamental's block still changes."""
    short = node_inputs(PARAMS, 12.0, 300.0)
    assert short.omega[1] > 2 * math.pi * OVERTONE_MODEL_MAX_HZ
    omega1 = 2 * math.pi * OVERTONE_MODEL_MAX_HZ
    damping1 = PARAMS.damping.ratios[1]
    a = np.array([[0.0, 1.0], [-omega1**2, -2 * damping1 * omega1]])
    ad, _ = zoh(a, np.zeros(2), TS)
    node = SCHEDULE.length_axis.node_raw(0) / 1000
    for name, value in zip(("ad22", "ad23", "ad32", "ad33"), ad.ravel()):
        assert coefficient(node, 300.0, name) == pytest.approx(value, rel=1e-9)
        assert coefficient(node + 2.048, 300.0, name) == pytest.approx(value, rel=1e-9)
    assert coefficient(node, 300.0, "ad10") != coefficient(node + 2.048, 300.0, "ad10")


def test_angle_tables_follow_the_cylinder_kinematics_and_the_rate_limit():
    actuator = PARAMS.actuator
    for angle_deg in (-12.0, 10.0, 40.0, 67.5, 75.0):
        angle = math.radians(angle_deg)
        assert SCHEDULE.ka_at(angle) == pytest.approx(actuator.gain_rad_s(angle), rel=5e-3)
        cruise = SCHEDULE.cruise_at(angle) * SCHEDULE.max_rate_rad_s
        assert cruise <= CRUISE_MARGIN * min(actuator.max_rate_rad_s, actuator.gain_rad_s(angle)) * (1 + 5e-3)
