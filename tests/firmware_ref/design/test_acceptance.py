"""Acceptance of the design controller in closed loop (issue 2; definitions in tools/core/metrics.py
and docs/controller.md). Every test prints its figures: run with ``-rP`` to see them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_ref.design.schedule import SHARED_COEFFICIENTS, load_default
from firmware_ref.design.trajectory import TS_S, WINDOWS
from plant_emulator.beam import modal_set
from plant_emulator.params import load_params
from plant_emulator.plant import TipForce
from tools.core import metrics
from tools.core.loop import simulate
from tools.core.scenario import Scenario, with_changes
from tools.run import experiments

PARAMS = load_params()
MAX_RATE = math.radians(3.0)
PAPER = Scenario(length_m=53.2, payload_kg=300.0, lever="paper_raise_65_71")


def modes(run, scenario):
    return {mode: run(with_changes(scenario, mode=mode)) for mode in ("off", "feedforward", "full")}


def test_paper_experiment_peak_and_residual_sway():
    move = experiments.lever_move(PAPER)
    off, ff, full = (move.runs[mode] for mode in ("off", "feedforward", "full"))
    print(f"paper 53.2 m 300 kg: uncontrolled peak {move.peak['off']:.3f} m, residual {move.residual['off']:.3f} m; "
          f"peak ff {move.peak_ratio('feedforward'):.1%} full {move.peak_ratio('full'):.1%}; "
          f"residual ff {move.residual_ratio('feedforward'):.2%} full {move.residual_ratio('full'):.2%}; "
          f"reference stops at {metrics.reference_stop_time(full):.2f} s; "
          f"cage behind the lever's ideal angle {move.lever_delay_s['full']:.2f} s")
    assert move.peak_ratio("full") <= 0.35
    assert move.residual_ratio("full") <= 0.03
    assert move.residual_ratio("full") < move.residual_ratio("feedforward")  # the feedback's share
    for r in (ff, full):
        assert r.end_stop_hits == 0 and metrics.applied_rate(r) <= MAX_RATE * (1 + 1e-6)
    # the reference's stop is after the lever's release, and the move is the paper's 65 -> 71 deg
    assert metrics.reference_stop_time(full) > 3.0
    assert math.degrees(full.phi[-1] - full.phi[0]) == pytest.approx(
        math.degrees(full.z_ref[-1, 0] - full.z_ref[0, 0]), abs=0.05)
    assert math.degrees(full.z_ref[-1, 0]) == pytest.approx(71.0, abs=0.1)
    # the cage behind the lever by the reference's own delay (half the windows' sum), the loop adding none
    assert abs(move.tracking_delay_s["full"]) < 0.1 < move.lever_delay_s["full"] < sum(WINDOWS) * TS_S / 2 + 0.05


@pytest.mark.parametrize("length_m", [40.0, 45.0, 53.2])
@pytest.mark.parametrize("payload_kg", [0.0, 300.0])
@pytest.mark.parametrize(("shape", "duration_us"), [("rectangle", 100_000), ("one_minus_cosine", 500_000)])
def test_tip_push_with_the_lever_idle_is_damped_within_one_period(length_m, payload_kg, shape, duration_us):
    push = TipForce(start_us=1_000_000, duration_us=duration_us, peak_n=1000.0, shape=shape)
    figures = experiments.tip_push(Scenario(length_m=length_m, payload_kg=payload_kg), push)
    print(f"push {shape} {length_m} m {payload_kg:.0f} kg: uncontrolled peak {figures.uncontrolled_peak:.3f} m, "
          f"below 10 % after {figures.settle_periods:.2f} T0")
    assert figures.settle_periods <= 1.0


def k3_at(length_m: float, payload_kg: float) -> float:
    return load_default().coefficients(length_m, payload_kg, "mimo")[SHARED_COEFFICIENTS.index("k3")]


def test_one_k3_does_not_damp_both_20_m_and_53_2_m():
    base = Scenario(length_m=20.0, payload_kg=300.0)
    scheduled = experiments.tip_push(base).settle_periods
    long_ladder_k3 = k3_at(53.2, 300.0)
    fixed = experiments.tip_push(with_changes(base, fixed_k3=long_ladder_k3)).settle_periods
    print(f"20 m push: scheduled k3 {k3_at(20.0, 300.0):.0f} settles in {scheduled:.2f} T0, "
          f"the 53.2 m k3 {long_ladder_k3:.0f} in {fixed:.2f} T0")
    assert scheduled <= 1.0 < 1.5 <= fixed


WORKSPACE = [(length, payload, lever) for length in (20.0, 30.0, 40.0, 53.2) for payload in (0.0, 300.0)
             for lever in ("raise_full", "lower_full")]


@pytest.mark.parametrize("stiffness", [1.0, 0.9, 1.1], ids=["nominal", "soft10", "stiff10"])
@pytest.mark.parametrize(("length_m", "payload_kg", "lever"), WORKSPACE)
def test_workspace_full_lever_moves(run, length_m, payload_kg, lever, stiffness):
    base = Scenario(length_m=length_m, payload_kg=payload_kg, lever=lever, stiffness_factor=stiffness)
    runs = modes(run, base)
    swing = metrics.first_swing(runs["off"])
    left = {mode: metrics.residual(r, r.period0_s) / swing for mode, r in runs.items() if mode != "off"}
    full = runs["full"]
    print(f"workspace {length_m} m {payload_kg:.0f} kg {lever} stiffness x{stiffness}: first swing {swing:.3f} m; "
          f"left after stop + T0: ff {left['feedforward']:.2%} full {left['full']:.2%}; "
          f"max rate {math.degrees(metrics.applied_rate(full)):.3f} deg/s")
    assert metrics.is_stable(full)
    assert left["full"] <= 0.03
    assert full.end_stop_hits == 0
    assert metrics.applied_rate(full) <= MAX_RATE * (1 + 1e-6)
    assert abs(math.degrees(full.phi[-1] - full.phi[0])) > 10.0  # it did move


@pytest.mark.parametrize("length_m", [40.0, 45.0, 53.2])
@pytest.mark.parametrize(("mass_factor", "required"), [(1.0, 5.0), (1 / 1.21, 3.0), (1 / 0.81, 3.0)],
                         ids=["nominal", "f+10%", "f-10%"])
def test_observer_removes_the_overtone_from_the_fundamental(length_m, mass_factor, required):
    """Overtone-rich lever excitation at the model's f1; the plant's frequencies are
    off by 10 % through its mass (its stiffness would also change the strain gauge's
    sensitivity, which the controller's tables would not know)."""
    figures = experiments.observer_separation(Scenario(length_m=length_m, payload_kg=300.0, mass_factor=mass_factor))
    r = figures.runs["mimo"]
    print(f"observer {length_m} m, plant f0 {r.freq_hz[0]:.3f} Hz f1 {r.freq_hz[1]:.3f} Hz: raw strain RMS error "
          f"{figures.rms_strain * 1000:.1f} mm, mimo {figures.improvement('mimo'):.1f}x better, "
          f"paper {figures.improvement('paper'):.1f}x")
    assert figures.improvement("mimo") >= required
    assert figures.improvement("paper") < 2.5  # the structured gain cannot remove the leaked overtone


def test_spectrum_of_the_uncontrolled_step_response(length_m: float = 53.2):
    """Paper Fig. 2 (53.2 m): peaks at f0 and f1 of the beam model; the gyro sees the overtone
    at a comparable amplitude, the strain gauge much less (docs/controller.md says why
    the amplitudes, not the spectral peak heights, are compared)."""
    figures = experiments.step_spectrum(Scenario(length_m=length_m, payload_kg=300.0))
    beam = modal_set(PARAMS.beam, length_m, 500.0, 2).freq_hz
    print(f"spectrum {length_m} m: beam {beam[0]:.4f} / {beam[1]:.4f} Hz; gyro peaks "
          f"{figures.gyro_peaks[0][0]:.4f} / {figures.gyro_peaks[1][0]:.4f} Hz, strain "
          f"{figures.strain_peaks[0][0]:.4f} / {figures.strain_peaks[1][0]:.4f} Hz; mode 1 / mode 0 amplitude: "
          f"gyro {figures.gyro_ratio:.3f}, strain {figures.strain_ratio:.3f}")
    for (found, _), expected in zip(figures.gyro_peaks + figures.strain_peaks, (*beam, *beam)):
        assert found == pytest.approx(expected, rel=0.02)
    assert figures.gyro_ratio >= 0.25  # of similar height: within a factor of 4
    assert figures.strain_ratio <= figures.gyro_ratio / 4.0  # clearly lower


def test_runs_are_reproducible_to_the_bit_from_the_seed(run):
    first, again = run(PAPER), with_changes(PAPER, duration_s=20.0)  # an equal but distinct scenario
    second = simulate(again)
    other = simulate(with_changes(PAPER, seed=7))
    for name in ("v", "u", "v0_hat", "gyro", "strain_deflection", "z_ref"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
    assert not np.array_equal(first.gyro, other.gyro)


@pytest.mark.parametrize(("lever", "start_deg", "stop_deg"), [("raise_full", 70.0, 75.0), ("lower_full", -8.0, -12.0)])
@pytest.mark.parametrize("mode", ["off", "feedforward", "full"])
def test_full_lever_towards_an_end_stop_halts_before_it(run, lever, start_deg, stop_deg, mode):
    r = run(Scenario(length_m=53.2, payload_kg=300.0, lever=lever, start_angle_deg=start_deg, mode=mode))
    reach = max(abs(math.degrees(phi) - start_deg) for phi in r.phi)
    print(f"end stop {lever} from {start_deg} deg, {mode}: travelled {reach:.2f} deg, "
          f"{abs(stop_deg - start_deg) - reach:.2f} deg short of the stop")
    assert r.end_stop_hits == 0
    assert 0.5 < abs(stop_deg - start_deg) - reach < 1.5  # stops at the 1 deg margin
