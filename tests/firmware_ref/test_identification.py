"""The identification experiment's valve words and the identification mode's logic
(firmware_ref.identification)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_ref.identification import (
    ARMED, RAMP_STEP, RUNNING, STOPPING, VALVE_RAW, VALVE_STEP, WAIT_RELEASE, ExperimentConfig, IdentifyMode,
    experiment_words,
)
from plant_emulator.lever import IDENTIFY_HOLD_S, named_profile
from plant_emulator.params import load_params

#: the committed drive at 60 deg, at 20 deg (another k_A), a drive three times as strong, no overtone
ACTUATOR = load_params().actuator
CONFIGS = [ExperimentConfig(ACTUATOR.gain_rad_s(math.radians(angle)) * factor, ACTUATOR.max_rate_rad_s, overtone)
           for angle, factor, overtone in ((60.0, 1.0, 1.53), (20.0, 1.0, 12.0), (60.0, 3.0, 3.0), (60.0, 1.0, None))]


@pytest.mark.parametrize("config", CONFIGS)
def test_words_keep_the_commanded_rate_within_the_flow_limit_and_end_at_rest(config: ExperimentConfig) -> None:
    words = np.array(experiment_words(config))
    assert words.dtype.kind == "i" and VALVE_RAW[0] <= words.min() and words.max() <= VALVE_RAW[1]
    assert np.abs(words).max() * VALVE_STEP * config.ka_rad_s <= config.rate_margin * config.max_rate_rad_s
    assert words[0] == 0 and words[-1] == 0
    rest = int(round(config.rest_s / config.ts_s))
    assert not words[:rest].any() and words[rest] > 0  # the rest first (the gyro bias), then the first step up
    assert words.sum() == 0 or config.overtone_hz is not None  # opposite steps: the ladder ends where it started
    steps_s = config.rest_s + config.pairs * 2 * (config.step_s + config.decay_s)
    burst_s = 0.0 if config.overtone_hz is None else config.burst_s + config.burst_decay_s
    assert len(words) == int(round((steps_s + burst_s) / config.ts_s))
    assert config.duration_s() == pytest.approx(steps_s + burst_s)


@pytest.mark.parametrize("config", [c for c in CONFIGS if c.overtone_hz is not None])
def test_the_burst_switches_at_the_overtone(config: ExperimentConfig) -> None:
    words = np.array(experiment_words(config))
    start = int(round((config.rest_s + config.pairs * 2 * (config.step_s + config.decay_s)) / config.ts_s))
    burst = words[start:start + int(round(config.burst_s / config.ts_s))]
    assert np.all(burst != 0)
    switches = np.count_nonzero(np.diff(np.sign(burst)))
    assert config.overtone_hz is not None and abs(switches - 2 * config.overtone_hz * config.burst_s) <= 2  # 2 a period
    assert np.abs(burst).max() == round(config.amplitude_limit() / VALVE_STEP) or \
        np.abs(burst).max() == VALVE_RAW[1]  # the largest command within the flow limit


def test_the_steps_are_cut_to_the_flow_limit() -> None:
    strong = CONFIGS[2]  # k_A three times the committed: a third of the command gives the same rate
    assert strong.amplitude_limit() < strong.step_amplitude
    assert max(experiment_words(strong)) == round(strong.amplitude_limit() / VALVE_STEP)


def test_the_words_are_deterministic() -> None:
    assert experiment_words(CONFIGS[0]) == experiment_words(ExperimentConfig(**vars(CONFIGS[0])))


@pytest.mark.parametrize("changes, what", [({"ka_rad_s": 0.0}, "must be positive"),
                                           ({"overtone_hz": 60.0}, "Nyquist")])
def test_a_bad_configuration_is_refused(changes: dict[str, float], what: str) -> None:
    with pytest.raises(ValueError, match=what):
        ExperimentConfig(**{**vars(CONFIGS[0]), **changes})


def test_the_identify_lever_profile_holds_the_deadman_for_the_experiment() -> None:
    profile = named_profile("identify")
    pressed = [t_us for t_us in range(0, profile.duration_us, 10_000) if profile.at(t_us).deadman]
    held_s = (pressed[-1] - pressed[0]) * 1e-6
    assert held_s >= CONFIGS[0].duration_s() + 1.0  # the longest experiment (with the burst) and a margin
    assert held_s == pytest.approx(IDENTIFY_HOLD_S, abs=0.011)
    assert not profile.at(0).deadman and not profile.at(profile.duration_us).deadman
    assert all(profile.at(t_us).position == 0.0 for t_us in range(0, profile.duration_us, 100_000))


def run_mode(go: list[bool], deadman: list[bool], words: tuple[int, ...]) -> tuple[list[int], IdentifyMode]:
    mode = IdentifyMode()
    return [mode.step(g, d, lambda: words) for g, d in zip(go, deadman)], mode


WORDS = (0, 0, 20_000, 20_000, 20_000, -20_000, -20_000, 0, 0)


def test_the_experiment_runs_once_a_press() -> None:
    n = 30  # deadman released 2 cycles, then held for the rest: the words once, then 0 however long
    commands, mode = run_mode([False] * 2 + [True] * n, [False] * 2 + [True] * n, WORDS)
    assert commands[:2] == [0, 0] and tuple(commands[2:2 + len(WORDS)]) == WORDS
    assert not any(commands[2 + len(WORDS):]) and (mode.runs, mode.completed, mode.phase) == (1, 1, WAIT_RELEASE)
    again, mode = run_mode([True] * 3 + [False] + [True] * 12, [True] * 3 + [False] + [True] * 12, WORDS)
    assert again[:3] == [0, 0, 0]  # held since power-up: waits for a release
    assert tuple(again[4:4 + len(WORDS)]) == WORDS and mode.runs == 1


@pytest.mark.parametrize("deadman_held", [False, True])  # released, or held while go drops (a fault, the lever)
def test_losing_go_ramps_to_zero_and_holds_it_until_a_new_press(deadman_held: bool) -> None:
    stop = 4  # in the first step of 20000
    go = [False] + [True] * stop + [False] * 40 + [True] * 5
    deadman = [False] + [True] * stop + [deadman_held] * 40 + [True] * 5
    commands, mode = run_mode(go, deadman, WORDS)
    ramp = commands[stop:stop + 40]
    assert ramp[0] == 20_000 and max(abs(a - b) for a, b in zip(ramp, ramp[1:])) == RAMP_STEP
    assert all(b <= a for a, b in zip(ramp, ramp[1:])) and ramp[-1] == 0
    assert mode.completed == 0
    if deadman_held:  # go back with the deadman never released: no restart
        assert not any(commands[stop + 40:]) and mode.runs == 1
    else:  # released, then pressed: a new run
        assert tuple(commands[stop + 41:stop + 45]) == WORDS[:4] and mode.runs == 2


def test_the_phases() -> None:
    mode = IdentifyMode()
    phases = []
    for go, deadman in ((False, True), (False, False), (True, True), (False, True)):
        mode.step(go, deadman, lambda: WORDS)
        phases.append(mode.phase)
    assert phases == [WAIT_RELEASE, ARMED, RUNNING, WAIT_RELEASE]  # the 2nd step's word 0: no ramp needed
    mode = IdentifyMode()
    for go, deadman in ((False, False), (True, True), (True, True), (True, True), (False, True)):
        mode.step(go, deadman, lambda: WORDS)
    assert mode.phase == STOPPING and mode.command == 20_000 - RAMP_STEP
