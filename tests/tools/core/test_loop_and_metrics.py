"""tools.core (loop, scenario, metrics): timing, result layout, user errors, metric edge cases."""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant_emulator.lever import LeverPoint, LeverProfile
from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools.core import metrics
from tools.errors import UserError
from firmware_ref.fixed import cycle
from firmware_ref.fixed.qformats import INPUTS
from plant_emulator.sensors import RAW_RANGES
from tools.core.loop import simulate, simulate_fixed
from tools.core.scenario import Scenario, with_changes

SHORT = Scenario(length_m=30.0, payload_kg=100.0, lever="raise_full", duration_s=3.0)


def test_result_has_one_entry_per_cycle_in_si_units():
    r = simulate(SHORT)
    n = 300
    assert r.t.shape == (n,) and r.t[1] == pytest.approx(0.01)
    assert r.z_ref.shape == (n, 4) and r.v_modes.shape == (n, 2)
    np.testing.assert_allclose(r.v, r.v_modes.sum(axis=1))
    assert r.angle[0] == pytest.approx(math.radians(30.0), abs=1e-7)
    assert r.period0_s == pytest.approx(1 / r.freq_hz[0])
    assert r.deadman.dtype == bool and r.reference_at_rest.dtype == bool


def test_the_fixed_loop_passes_the_inputs_make_inputs_would_accept():
    """FixedLoop builds the cycle's Inputs without make_inputs' check: the sensors and the
    lever saturate to RAW_RANGES, the words of the inputs, so each cycle's inputs are the
    ones make_inputs makes (and accepts) from the same integers, every frame fresh."""
    assert {name: entry.word_range for entry in INPUTS for name in RAW_RANGES if entry.name == name} == RAW_RANGES
    seen: list[cycle.Inputs] = []
    simulate_fixed(SHORT, tamper=lambda k, inputs: seen.append(inputs) or inputs)
    assert len(seen) == 300 and len({inputs.length for inputs in seen}) > 1
    for inputs in seen:
        assert inputs == cycle.make_inputs(*inputs[:7])
        assert all(type(value) is int for value in inputs)


def test_the_plant_gets_the_command_one_latency_after_the_sample():
    """u_k is applied from t_k + latency: with zero latency the same command acts 1 ms
    earlier, so the angle at t_{k+1} differs; the sensors at t_k never see u_k."""
    late, early = simulate(SHORT), simulate(with_changes(SHORT, latency_us=0))
    first_move = int(np.flatnonzero(late.u != 0.0)[0])
    assert late.phi[first_move] == early.phi[first_move]  # sampled before u_k acts
    assert early.phi[first_move + 1] > late.phi[first_move + 1]


@pytest.mark.parametrize(("changes", "message"), [
    ({"length_m": 80.0}, "ladder length"),
    ({"lever": "wiggle"}, "unknown lever profile 'wiggle'"),
    ({"mode": "auto"}, "mode 'auto' is unknown"),
    ({"observer": "ekf"}, "observer 'ekf' is unknown"),
    ({"stiffness_factor": 3.0}, "stiffness_factor"),
    ({"mass_factor": float("nan")}, "mass_factor"),
    ({"latency_us": 10_000}, "latency_us"),
    ({"duration_s": -1.0}, "duration_s"),
    ({"fixed_k3": 0.0}, "fixed_k3"),
])
def test_bad_scenarios_are_user_errors_saying_what_is_allowed(changes, message):
    with pytest.raises(UserError, match=message):
        simulate(with_changes(SHORT, **changes))


def test_a_missing_parameter_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="missing.toml"):
        simulate(with_changes(SHORT, params_path=tmp_path / "missing.toml"))


def test_another_parameter_file_gets_tables_generated_from_it(tmp_path):
    heavier = tmp_path / "heavier.toml"
    heavier.write_text(DEFAULT_PARAMS_PATH.read_text().replace("cage_mass_kg = 200.0", "cage_mass_kg = 260.0"))
    nominal, other = simulate(SHORT), simulate(with_changes(SHORT, params_path=heavier))
    assert other.freq_hz[0] < nominal.freq_hz[0]
    assert not np.array_equal(nominal.u_fb, other.u_fb)


def test_reference_stop_needs_the_reference_to_come_to_rest():
    r = simulate(with_changes(SHORT, duration_s=2.0))  # lever still full at the end
    with pytest.raises(UserError, match="does not stop within the run"):
        metrics.reference_stop_time(r)


def test_idle_lever_stops_at_once_and_has_no_first_swing():
    r = simulate(Scenario(lever="idle", duration_s=1.0))
    assert metrics.reference_stop_time(r) == 0.0
    with pytest.raises(ValueError, match="never moves"):
        metrics.first_swing(r)


def test_metrics_on_a_synthetic_decay():
    profile = LeverProfile("blip", [LeverPoint(0, 0.0, True), LeverPoint(100_000, 0.2, True),
                                    LeverPoint(200_000, 0.0, True)], 8_000_000, 40.0)
    r = simulate(Scenario(length_m=40.0, lever=profile, mode="off"))
    assert metrics.settling_time(r, 10.0, 0.0) == 0.0
    assert metrics.settling_time(r, 1e-9, 0.0) == math.inf
    assert 0.0 < metrics.settling_time(r, 0.5 * metrics.peak(r), 0.0) < r.t[-1]
    assert metrics.is_stable(r)
    assert metrics.residual(r) <= metrics.peak(r)


def test_spectral_peaks_find_two_tones_to_a_fraction_of_a_bin():
    t = np.arange(2000) * 0.01
    signal = np.sin(2 * np.pi * 0.317 * t) + 0.1 * np.sin(2 * np.pi * 1.53 * t)
    (f0, a0), (f1, a1) = metrics.spectral_peaks(signal, 0.01, (0.3, 1.5))
    assert f0 == pytest.approx(0.317, rel=2e-3) and f1 == pytest.approx(1.53, rel=2e-3)
    assert a1 / a0 == pytest.approx(0.1, rel=0.05)
    with pytest.raises(ValueError, match="cannot be resolved"):
        metrics.spectral_peaks(signal[:20], 0.01, (0.3,), padding=1)


def test_spectral_peaks_without_a_window_keep_a_transient_that_a_hann_window_weighs_down():
    t = np.arange(2500) * 0.01  # 25 s; the 1.53 Hz mode rings down in 1.3 s, the 0.317 Hz one in 25 s
    signal = (np.exp(-0.04 * t) * np.cos(2 * np.pi * 0.317 * t)
              + 0.3 * np.exp(-0.77 * t) * np.cos(2 * np.pi * 1.53 * t))
    relative = {}
    for window in (True, False):
        (_, slow), (_, fast) = metrics.spectral_peaks(signal, 0.01, (0.317, 1.53), padding=16, window=window)
        relative[window] = fast / slow
    assert relative[False] > 3.0 * relative[True]  # the Hann window's start weighs the fast decay ~100x down
