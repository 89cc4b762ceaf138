"""Plant dynamics: exact discretization against solve_ivp, stops, rate limit, disturbances."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import plant_emulator.zoh as zoh_module
from plant_emulator.beam import modal_set
from plant_emulator.disturbances import LoadStep, Telescope, TipForce
from plant_emulator.lever import named_profile
from plant_emulator.params import load_params
from plant_emulator.plant import GRAVITY_M_S2, Plant

PARAMS = load_params()
RATE_MAX = math.radians(3.0)


def lever_like_command(t_s: float) -> float:
    """Smooth-ish operator move: ramp up 0.5 s, hold, ramp down, reversal, rest."""
    if t_s < 0.5:
        return 2 * t_s
    if t_s < 2.0:
        return 1.0
    if t_s < 2.5:
        return 1.0 - 4 * (t_s - 2.0)
    if t_s < 3.0:
        return -1.0
    return 0.0


def test_exact_discretization_matches_solve_ivp_over_a_realistic_move():
    plant = Plant(PARAMS, 53.2, 300.0, 65.0)
    gust = TipForce(start_us=3_500_000, duration_us=1_000_000, peak_n=400.0, shape="one_minus_cosine")
    plant.apply_disturbance(gust)
    a, b = plant.continuous_matrices()
    actuator = PARAMS.actuator
    state = plant.state
    worst = 0.0
    for k in range(600):  # 6 s, command held per 10 ms cycle
        t0 = k * 0.01
        u = lever_like_command(t0)
        rate = float(np.clip(actuator.gain_rad_s(state[0]) * u, -RATE_MAX, RATE_MAX))
        force = gust.force_n(1e6 * t0 + 5_000)  # the plant holds F at the sub-step midpoint
        solution = solve_ivp(lambda t, x: a @ x + b @ (rate, force), (0.0, 0.01), state,
                             method="DOP853", rtol=1e-11, atol=1e-13)
        state = solution.y[:, -1]
        plant.set_command(u)
        plant.advance(10_000)
        worst = max(worst, abs(plant.tip_deflection - state[2:4].sum()))
        assert plant.phi == pytest.approx(state[0], abs=1e-9)
    assert worst < 1e-6
    assert abs(plant.tip_deflection) > 0.05  # the move did excite sway


def test_splitting_an_interval_into_substeps_changes_nothing_for_a_linear_stretch():
    coarse, fine = (Plant(PARAMS, 45.0, 100.0, 30.0, max_substep_us=step) for step in (10_000, 1_000))
    for plant in (coarse, fine):
        plant.set_command(0.3)
        plant.advance(200_000)
    # k_A is re-evaluated more often in `fine`, so only nearly equal
    np.testing.assert_allclose(fine.state, coarse.state, rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("angle_deg", [30.0, 67.5, 74.0])
def test_steady_rate_is_k_a_times_command_clipped_to_3_deg_per_s(angle_deg):
    plant = Plant(PARAMS, 30.0, 0.0, angle_deg - 0.5)
    plant.set_command(1.0)
    plant.advance(500_000)  # 10 tau
    expected = min(PARAMS.actuator.gain_rad_s(plant.phi), RATE_MAX)
    assert plant.dphi == pytest.approx(expected, rel=2e-3)
    if angle_deg == 74.0:
        assert PARAMS.actuator.gain_rad_s(plant.phi) > RATE_MAX  # the clip is active there


def test_command_is_clipped_to_plus_minus_one():
    plant = Plant(PARAMS, 30.0, 0.0, 20.0)
    plant.set_command(-7.0)
    assert plant.command == -1.0
    with pytest.raises(ValueError, match="not a finite number"):
        plant.set_command(float("nan"))


def test_k_a_follows_the_cylinder_geometry():
    gain = PARAMS.actuator.gain_rad_s
    assert gain(math.radians(67.5)) == pytest.approx(math.radians(3.0))
    assert 0.049 < gain(math.radians(65.0)) < gain(math.radians(70.0)) < 0.056
    assert gain(math.radians(-12.0)) < 0.6 * gain(math.radians(67.5))


def test_upper_end_stop_clamps_zeroes_rate_counts_once_and_excites_sway():
    plant = Plant(PARAMS, 53.2, 0.0, 74.0)
    plant.set_command(1.0)
    for _ in range(300):
        plant.advance(10_000)
        assert plant.phi <= math.radians(75.0)
    assert plant.phi == math.radians(75.0)
    assert plant.dphi == 0.0
    assert plant.end_stop_hits == 1
    sway = []
    for _ in range(300):
        plant.advance(10_000)
        sway.append(plant.tip_deflection)
    assert plant.phi == math.radians(75.0) and plant.end_stop_hits == 1
    assert max(sway) - min(sway) > 0.05  # the impact rings the ladder
    plant.set_command(-1.0)
    plant.advance(500_000)
    assert plant.dphi < -0.04 and plant.phi < math.radians(75.0)


def test_lower_end_stop():
    plant = Plant(PARAMS, 20.0, 0.0, -11.5)
    plant.set_command(-1.0)
    plant.advance(2_000_000)
    assert plant.phi == math.radians(-12.0) and plant.dphi == 0.0 and plant.end_stop_hits == 1


def test_end_stop_impulse_matches_the_modal_equation():
    # a rate that drops to zero in one step gives dv_i += -kappa_i w_i^2 dphi
    plant = Plant(PARAMS, 40.0, 0.0, 74.99, max_substep_us=1_000)
    plant.set_command(1.0)
    while plant.end_stop_hits == 0:
        before = plant.state
        plant.advance(1_000)
    free = Plant(PARAMS, 40.0, 0.0, 0.0, max_substep_us=1_000)
    free._state[:] = before  # same state, no stop in the way (10 deg/s headroom)
    free._state[0] = math.radians(30.0)
    free.set_command(1.0)
    free.advance(1_000)
    modes = modal_set(PARAMS.beam, 40.0, 200.0, 2)
    expected = free.dv_modes - modes.kappa * modes.omega**2 * free.dphi
    np.testing.assert_allclose(plant.dv_modes, expected, rtol=1e-3, atol=1e-9)


def test_load_step_changes_the_modes_and_sags_the_tip_statically():
    plant = Plant(PARAMS, 50.0, 0.0, 60.0)
    plant.apply_disturbance(LoadStep(at_us=1_000_000, payload_kg=200.0))
    plant.advance(999_000)
    assert plant.tip_deflection == 0.0 and plant.tip_mass_kg == 200.0
    plant.advance(2_000)
    assert plant.tip_mass_kg == 400.0
    modes = modal_set(PARAMS.beam, 50.0, 400.0, 2)
    np.testing.assert_array_equal(plant.modes.omega, modes.omega)
    plant.advance(250_000_000)  # damp out (D0 = 0.02)
    force = -200.0 * GRAVITY_M_S2 * math.cos(math.radians(60.0))
    static = np.sum(modes.tip_force_gain * force / modes.omega**2)
    assert plant.tip_deflection == pytest.approx(static, rel=1e-4)
    assert static < -0.05


def test_tip_force_pulse_excites_the_fundamental():
    plant = Plant(PARAMS, 53.2, 300.0, 68.0)
    plant.apply_disturbance(TipForce(start_us=100_000, duration_us=500_000, peak_n=500.0))
    track = []
    for _ in range(1000):
        plant.advance(10_000)
        track.append(plant.tip_deflection)
    track = np.array(track)
    assert track[:10].max() == 0.0
    assert track.max() > 0.05
    # the free response after the pulse oscillates at f0
    tail = track[100:]
    crossings = np.flatnonzero(np.diff(np.sign(tail - tail.mean())) != 0)
    period_s = 2 * np.mean(np.diff(crossings)) * 0.01
    assert 1.0 / period_s == pytest.approx(plant.modes.freq_hz[0], rel=0.03)


def test_telescoping_moves_the_length_and_the_modes_follow():
    plant = Plant(PARAMS, 40.0, 100.0, 45.0)
    plant.apply_disturbance(Telescope(start_us=1_000_000, target_length_m=45.0, rate_m_s=0.5))
    plant.advance(6_000_000)
    assert plant.length_m == pytest.approx(42.5, abs=0.01)
    expected = modal_set(PARAMS.beam, 42.5, 300.0, 2)
    np.testing.assert_allclose(plant.modes.freq_hz, expected.freq_hz, rtol=3e-3)
    plant.advance(5_000_000)
    assert plant.length_m == 45.0
    np.testing.assert_array_equal(plant.modes.freq_hz, modal_set(PARAMS.beam, 45.0, 300.0, 2).freq_hz)


def test_three_modes_run_and_the_third_is_stable():
    params = load_params(overrides={"beam.mode_count": 3})
    plant = Plant(params, 53.2, 300.0, 65.0)
    plant.set_command(1.0)
    plant.advance(1_000_000)
    plant.set_command(0.0)
    plant.advance(60_000_000)
    assert len(plant.v_modes) == 3
    assert abs(plant.v_modes[2]) < 1e-6


def test_dynamics_are_deterministic_to_the_bit(monkeypatch):
    def run(params=PARAMS):
        plant = Plant(params, 47.3, 150.0, 50.0, seed=3)
        plant.apply_disturbance(TipForce(start_us=300_000, duration_us=700_000, peak_n=-250.0, shape="one_minus_cosine"))
        for k in range(300):
            plant.set_command(math.sin(0.05 * k))
            plant.advance(1_000 + k % 3)
            plant.advance(9_000 - k % 3)
        return plant.state
    monkeypatch.setattr(zoh_module, "_SHARED_STEPS", {})
    cold = run()  # computes every discretization; the runs after it find them in the shared cache
    stiffer = run(load_params(overrides={"beam.stiffness_scale": 1.1}))
    np.testing.assert_array_equal(run(), cold)
    assert not np.array_equal(stiffer, cold)  # its own matrices, its own discretizations


@pytest.mark.parametrize("make, message", [
    (lambda: Plant(PARAMS, 60.0, 0.0, 0.0), "initial ladder length 60.0 m is outside"),
    (lambda: Plant(PARAMS, 30.0, 400.0, 0.0), "initial payload 400.0 kg is outside"),
    (lambda: Plant(PARAMS, 30.0, 0.0, 80.0), "outside the end stops"),
    (lambda: Plant(PARAMS, 30.0, 0.0, 0.0).advance(1.5), "integer number of microseconds"),
    (lambda: Plant(PARAMS, 30.0, 0.0, 0.0).advance(-1), "integer number of microseconds"),
    (lambda: Plant(PARAMS, 30.0, 0.0, 0.0).apply_disturbance(LoadStep(0, 500.0)), "LoadStep.payload_kg"),
    (lambda: Plant(PARAMS, 30.0, 0.0, 0.0).apply_disturbance(Telescope(0, 70.0)), "Telescope.target_length_m"),
    (lambda: Plant(PARAMS, 30.0, 0.0, 0.0).apply_disturbance(TipForce(0, 0, 1.0)), "duration_us"),
])
def test_bad_arguments_are_refused_clearly(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_disturbance_in_the_past_is_refused():
    plant = Plant(PARAMS, 30.0, 0.0, 0.0)
    plant.advance(10_000)
    with pytest.raises(ValueError, match="not before the plant's time 10000 us"):
        plant.apply_disturbance(LoadStep(5_000, 100.0))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(min_value=-3.0, max_value=3.0), min_size=1, max_size=40),
       st.floats(min_value=-12.0, max_value=75.0))
def test_any_command_sequence_keeps_angle_and_rate_within_limits(commands, angle_deg):
    plant = Plant(PARAMS, 53.2, 300.0, angle_deg)
    for u in commands:
        plant.set_command(u)
        plant.advance(250_000)
        assert math.radians(-12.0) <= plant.phi <= math.radians(75.0)
        assert abs(plant.dphi) <= RATE_MAX * (1 + 1e-12)


def test_paper_profile_on_the_bare_valve_moves_the_ladder_by_the_lever_integral_times_k_a():
    lever = named_profile("paper_raise_65_71")
    plant = Plant(PARAMS, 53.2, 300.0, lever.start_angle_deg)
    integral_s = 0.0
    for k in range(lever.duration_us // 10_000):
        position = lever.at(k * 10_000).position
        integral_s += position * 0.01
        plant.set_command(position)
        plant.advance(10_000)
    rate_deg_s = math.degrees(min(PARAMS.actuator.gain_rad_s(math.radians(68.5)), RATE_MAX))  # mid-move
    assert math.degrees(plant.phi) - 65.0 == pytest.approx(integral_s * rate_deg_s, rel=0.02)


def test_a_zoh_step_sums_each_row_over_its_nonzero_entries_left_to_right():
    """[Ad | Bd] x: the same value to the bit as the row's products summed in column order
    (exact zeros left out, so whichever build runs gives these doubles), a row without a
    nonzero entry 0.0; the product of numpy to rounding."""
    rng = np.random.default_rng(5)
    matrix = rng.standard_normal((5, 7)) * (rng.random((5, 7)) < 0.6)
    matrix[2] = 0.0
    state, rate, force = rng.standard_normal(5).tolist(), 0.3, -120.0
    operands = [*state, rate, force]
    result = zoh_module.ZohStep(matrix.tolist())(state, rate, force)
    expected = []
    for row in matrix.tolist():
        terms = [entry * operand for entry, operand in zip(row, operands) if entry != 0.0]
        total = terms[0] if terms else 0.0
        for term in terms[1:]:
            total = total + term
        expected.append(total)
    assert result == expected and result[2] == 0.0
    np.testing.assert_allclose(result, matrix @ np.array(operands), rtol=1e-12, atol=1e-12)


def test_the_state_list_is_a_copy_of_the_state():
    plant = Plant(PARAMS, 40.0, 100.0, 50.0)
    plant.set_command(0.5)
    plant.advance(250_000)
    listed = plant.state_list
    assert listed == plant.state.tolist() and all(type(value) is float for value in listed)
    listed[0] = 99.0
    assert plant.phi != 99.0
