"""The fixed-point cycle in closed loop against the float design controller (issue 3, §2).

Same scenarios, plant, seed and timing (tools/core/loop.py: one loop, two controller adapters):
the tip deflection and the observer's v0 estimate stay within fixed_vs_float's bounds (Gap.within) of
the design run gated by the firmware's mode logic (both feed back from the same cycle),
and the acceptance figures of tools/core/metrics.py and tools/run/experiments.py agree. The
fixed cycle only moves the ladder with the deadman pressed (STANDBY otherwise), so
the design's lever-idle tip push is run with the deadman held. Figures print with -rP.
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.cycle import initial_state, step
from plant_emulator.beam import modal_set
from plant_emulator.lever import LeverPoint, LeverProfile, overtone_burst
from plant_emulator.params import load_params
from tools.bench import fixed_cycle as bench_fixed_cycle
from tools.core import fixed_vs_float, metrics
from tools.core.fixed_vs_float import GAP_BOUND_M, gap_of, largest_gap
from tools.core.loop import simulate, simulate_fixed
from tools.core.scenario import Scenario, with_changes
from tools.run import experiments

MAX_RATE = math.radians(3.0)
PAPER = fixed_vs_float.PAPER
HELD = LeverProfile("deadman_held", [LeverPoint(0, 0.0, True)], 12_000_000)
design_run = functools.lru_cache(maxsize=None)(simulate)
gated_design_run = functools.lru_cache(maxsize=None)(functools.partial(simulate, state_machine=True))
fixed_run = functools.lru_cache(maxsize=None)(simulate_fixed)


def push(length_m: float, payload_kg: float, lever=HELD, mode: str = "full") -> Scenario:
    return Scenario(length_m=length_m, payload_kg=payload_kg, lever=lever, mode=mode,
                    disturbances=(experiments.DEFAULT_PUSH,), duration_s=experiments.PUSH_RECORD_S)


def overtone(length_m: float, observer: str) -> Scenario:
    params = load_params()
    f1_hz = float(modal_set(params.beam, length_m, params.beam.cage_mass_kg + 300.0, 2).freq_hz[1])
    return Scenario(length_m=length_m, payload_kg=300.0, mode="off", observer=observer, lever=overtone_burst(f1_hz))


SCENARIOS = {
    "paper": PAPER, "paper_observer": with_changes(PAPER, observer="paper"),
    "paper_feedforward": with_changes(PAPER, mode="feedforward"), "paper_off": with_changes(PAPER, mode="off"),
    "raise_53m": Scenario(lever="raise_full"), "lower_20m_empty": Scenario(lever="lower_full", length_m=20.0,
                                                                           payload_kg=0.0),
    "lower_12m": Scenario(lever="lower_full", length_m=12.0), "end_stop": Scenario(lever="raise_full",
                                                                                   start_angle_deg=70.0),
    "soft_30m": Scenario(lever="raise_full", length_m=30.0, stiffness_factor=0.9),
    "light_45m": Scenario(lever="raise_full", length_m=45.0, mass_factor=1 / 1.21),
    "push_40m_empty": push(40.0, 0.0), "overtone_45m": overtone(45.0, "mimo"),
}


@pytest.mark.parametrize("name", SCENARIOS)
def test_deflection_and_estimate_stay_within_the_bound_of_the_gated_design_run(name: str) -> None:
    scenario = SCENARIOS[name]
    design, fixed = gated_design_run(scenario), fixed_run(scenario)
    found = gap_of(design, fixed)
    print(f"{name}: |v - v_design| <= {found.deflection_m * 1e3:.4f} mm at {found.peak_s:.2f} s "
          f"({found.peak_mode}), |v0_hat - design| <= {found.estimate_m * 1e3:.4f} mm, "
          f"peak {metrics.peak(fixed):.4f} m (design {metrics.peak(design):.4f} m), "
          f"largest valve step {np.max(np.abs(np.diff(fixed.valve)))} LSB")
    assert found.within(scenario)
    assert fixed.saturations[-1] == 0 and fixed.div_by_zero[-1] == 0
    assert sm.FAULT not in fixed.mode and sm.ACTIVE in fixed.mode
    assert np.max(np.abs(np.diff(fixed.valve))) < sm.SLEW_ACTIVE  # the rate limit never bends the design law
    assert metrics.is_stable(fixed) and fixed.end_stop_hits == design.end_stop_hits == 0


def test_the_gap_stays_within_the_bound_over_20_seeds_of_the_paper_move() -> None:
    deflection, estimate = largest_gap(PAPER, range(20))
    print(f"paper move, seeds 0..19: deflection gap {deflection.deflection_m * 1e3:.4f} mm at {deflection.peak_s:.2f} s "
          f"({deflection.peak_mode}), estimate gap {estimate.estimate_m * 1e3:.4f} mm")
    assert deflection.within(PAPER) and estimate.within(PAPER)
    assert deflection.peak_mode == "ACTIVE"  # no longer the start-up


def test_ungated_the_design_feeds_back_before_the_fixed_cycle_is_active() -> None:
    scenario = with_changes(PAPER, seed=3)  # the seed of issue 13's 3.7 mm
    fixed = fixed_run(scenario)
    ungated, gated = gap_of(design_run(scenario), fixed), gap_of(gated_design_run(scenario), fixed)
    print(f"paper move, seed 3: ungated gap {ungated.deflection_m * 1e3:.3f} mm at {ungated.peak_s:.2f} s "
          f"({ungated.peak_mode}), gated {gated.deflection_m * 1e3:.4f} mm")
    assert ungated.deflection_m > 1e-3 and ungated.peak_mode in ("INIT", "STANDBY")
    assert gated.deflection_m <= GAP_BOUND_M


def move_figures(runs: dict) -> dict[str, float]:
    off, ff, full = runs["off"], runs["feedforward"], runs["full"]
    return {
        "peak_full": metrics.peak(full) / metrics.peak(off), "peak_ff": metrics.peak(ff) / metrics.peak(off),
        "residual_full": metrics.residual(full) / metrics.residual(off),
        "residual_ff": metrics.residual(ff) / metrics.residual(off),
        "stop_s": metrics.reference_stop_time(full),
        "tracking_delay_s": metrics.half_move_delay(full, full.z_ref[:, 0]),
        "lever_delay_s": metrics.half_move_delay(full, metrics.lever_ideal_angle(full)),
        "rate": metrics.applied_rate(full),
    }


def test_paper_experiment_figures_match_the_design() -> None:
    modes = {"off": "paper_off", "feedforward": "paper_feedforward", "full": "paper"}
    fixed = move_figures({mode: fixed_run(SCENARIOS[name]) for mode, name in modes.items()})
    design = move_figures({mode: design_run(SCENARIOS[name]) for mode, name in modes.items()})
    print("paper experiment, fixed (design): " + ", ".join(
        f"{key} {fixed[key]:.4f} ({design[key]:.4f})" for key in fixed))
    for key in ("peak_full", "peak_ff", "residual_full", "residual_ff"):
        assert fixed[key] == pytest.approx(design[key], abs=1e-3), key
    for key in ("stop_s", "tracking_delay_s", "lever_delay_s"):
        assert fixed[key] == pytest.approx(design[key], abs=0.011), key
    assert fixed["peak_full"] <= 0.35 and fixed["residual_full"] <= 0.03
    assert fixed["residual_full"] < fixed["residual_ff"]  # the feedback's share
    assert fixed["rate"] <= MAX_RATE * (1 + 1e-6)


@pytest.mark.parametrize(("length_m", "payload_kg"), [(40.0, 0.0), (53.2, 300.0)])
def test_tip_push_with_the_deadman_held_settles_like_the_design(length_m: float, payload_kg: float) -> None:
    uncontrolled = metrics.peak(fixed_run(push(length_m, payload_kg, mode="off")))
    start_s = experiments.DEFAULT_PUSH.start_us * 1e-6
    settle = {}
    for label, runner in (("fixed", fixed_run), ("design", design_run)):
        controlled = runner(push(length_m, payload_kg))
        settle[label] = metrics.settling_time(controlled, 0.1 * uncontrolled, start_s) / controlled.period0_s
    print(f"push {length_m} m {payload_kg:.0f} kg: uncontrolled peak {uncontrolled:.4f} m, below 10 % after "
          f"{settle['fixed']:.3f} T0 (design {settle['design']:.3f} T0)")
    assert settle["fixed"] <= 1.0
    assert settle["fixed"] == pytest.approx(settle["design"], abs=0.02)


def test_with_the_deadman_released_the_valve_stays_shut_where_the_design_damps() -> None:
    scenario = push(40.0, 0.0, lever="idle")
    fixed, design = fixed_run(scenario), design_run(scenario)
    print(f"lever idle, deadman released: design valve up to {np.max(np.abs(design.u)):.3f}, fixed "
          f"{np.max(np.abs(fixed.u)):.3f}; modes {sorted(set(fixed.mode.tolist()))}")
    assert np.all(fixed.valve == 0) and set(fixed.mode.tolist()) == {sm.INIT, sm.STANDBY}
    assert np.max(np.abs(design.u)) > 0.01


def test_observer_separation_matches_the_design_at_45_m() -> None:
    factors = {}
    for observer in ("mimo", "paper"):
        for label, runner in (("fixed", fixed_run), ("design", design_run)):
            run, settle_s = runner(overtone(45.0, observer)), experiments.OBSERVER_SETTLE_S
            factors[label, observer] = (metrics.estimate_error(run, run.strain_deflection, settle_s)
                                        / metrics.estimate_error(run, run.v0_hat, settle_s))
    print("observer at 45 m, raw strain RMS / v0_hat RMS, fixed (design): " + ", ".join(
        f"{observer} {factors['fixed', observer]:.2f}x ({factors['design', observer]:.2f}x)"
        for observer in ("mimo", "paper")))
    for observer in ("mimo", "paper"):
        assert factors["fixed", observer] == pytest.approx(factors["design", observer], rel=0.02)
    assert factors["fixed", "mimo"] >= 5.0 > 2.5 > factors["fixed", "paper"]


def test_gyro_lost_mid_move_faults_and_the_valve_ramps_down_without_a_jump() -> None:
    lost_from = 200  # 2.0 s: full lever, the ladder moving

    def lose_gyro(k, inputs):
        return inputs._replace(gyro_fresh=0) if k >= lost_from else inputs

    run = simulate_fixed(PAPER, tamper=lose_gyro)
    fault = int(np.argmax(run.mode == sm.FAULT))
    steps = np.diff(run.valve[fault:])
    print(f"gyro lost at cycle {lost_from}: FAULT at cycle {fault}, valve {run.valve[fault]} -> 0 in "
          f"{int(np.argmax(run.valve[fault:] == 0))} cycles; rate at the end {math.degrees(run.dphi[-1]):.4f} deg/s")
    assert fault == lost_from + sm.STALE_LIMIT_CYCLES and run.fault_code[fault] == sm.GYRO_STALE
    assert run.valve[fault] > 0 and np.all((steps >= -sm.STOP_RAMP) & (steps <= 0))
    assert np.all(run.mode[fault:] == sm.FAULT) and run.valve[-1] == 0 and abs(run.dphi[-1]) < 1e-6
    assert run.saturations[-1] == 0


def test_a_strain_spike_is_counted_saturated_faults_and_never_jumps_the_valve() -> None:
    def spike(k, inputs):
        return inputs._replace(strain=8_000_000) if k == 250 else inputs

    run = simulate_fixed(PAPER, tamper=spike)
    print(f"strain spike at cycle 250: saturations {run.saturations[249]} -> {run.saturations[250]}, "
          f"causes {run.causes[250]:#06x}, modes after {sorted(set(run.mode[250:].tolist()))}")
    assert run.saturations[249] == 0 < run.saturations[250] and run.saturated[250] == 1
    assert run.causes[250] & sm.STRAIN_RANGE and np.all(run.mode[250:] == sm.FAULT)
    assert np.max(np.abs(np.diff(run.valve))) <= sm.SLEW_ACTIVE
    assert np.all(np.diff(run.valve[251:]) >= -sm.STOP_RAMP) and run.valve[-1] == 0


def test_replaying_the_recorded_raw_inputs_reproduces_the_run_to_the_bit() -> None:
    inputs = bench_fixed_cycle.recorded_inputs(PAPER)
    state, valves = initial_state(), []
    for cycle_inputs in inputs:
        state, out = step(state, cycle_inputs)
        valves.append(out.valve)
    assert valves == fixed_run(PAPER).valve.tolist()
    assert bench_fixed_cycle.cycles_per_second(inputs[:50], 1)[0] > 0
