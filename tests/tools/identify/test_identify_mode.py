"""The ECU's identification mode on the emulator (lock-step HIL, no real time): the recorded
trace identifies; a release of the deadman, a moved lever or a fault ramps the valve to 0
without a jump; the C ECU refuses the mode."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from can_io.nodes.ecu import IDENTIFY_MODE_CODE, EcuNode, IdentificationCycle
from can_io.nodes.plant import FrameFault
from firmware_ref.identification import RAMP_STEP
from plant_emulator.lever import LeverProfile, profile_from_seconds
from tools import cli
from tools.core.nodes import HilResult, run_hil
from tools.core.scenario import Scenario
from tools.hil.output import lockstep_trace
from tools.identify.core import identify
from tools.identify.experiment import plant_truth
from tools.identify.signals import recording_from_trace
from tools.trace.analyse import decode_trace

#: a plant off the committed file (stiffer, lighter, less damped), at one length and load
PERTURBED = Scenario(length_m=40.0, payload_kg=0.0, lever="identify", mode="identify", seed=3,
                     stiffness_factor=1.12, mass_factor=0.93, damping_factor=0.88)


def test_a_trace_of_the_identification_mode_identifies(tmp_path: Path) -> None:
    path = tmp_path / "identify.log"
    with lockstep_trace(path) as (_, on_frame):
        result = run_hil(PERTURBED, on_delivery=on_frame)
    truth = plant_truth(result.plant.plant, 0.0)  # the bias is not judged here
    modes = identify(recording_from_trace(path)).modes
    assert abs(modes.freq_hz[0].value / truth.freq_hz[0] - 1.0) < 0.02
    assert abs(modes.damping[0].value / truth.damping[0] - 1.0) < 0.10
    cycle = identification_cycle(result)
    assert (cycle.mode.runs, cycle.mode.completed) == (1, 1)
    status = decode_trace(path)["EcuStatus"]
    assert np.all(status.raw["Status_Mode"] == IDENTIFY_MODE_CODE) and len(status.raw["Status_Mode"]) == 5100


def identification_cycle(result: HilResult) -> IdentificationCycle:
    """The run's ECU node's controller: the identification mode."""
    assert isinstance(result.ecu, EcuNode) and isinstance(result.ecu.controller, IdentificationCycle)
    return result.ecu.controller


def commands(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, IdentificationCycle]:
    """(cycle times in s, valve words, the mode) of a lock-step run of ``scenario``."""
    result = run_hil(scenario, keep_history=True)
    cycle = identification_cycle(result)
    assert isinstance(result.ecu, EcuNode)
    history = result.ecu.history
    assert {record.outputs.mode for record in history} == {IDENTIFY_MODE_CODE}
    return (np.array([record.t_us * 1e-6 for record in history]),
            np.array([record.outputs.valve_command for record in history]), cycle)


def profile(points: list[tuple[float, float, bool]]) -> LeverProfile:
    return profile_from_seconds("test", [(0.0, 0.0, False), (0.5, 0.0, True), *points], 7.0, 60.0)


#: the first valve step (+0.5 from 2 s after the press, 1 s) is cut at 3.0 s by each of these;
#: the state machine's state at the end
STOPS = {
    "deadman released": (profile([(3.0, 0.0, False)]), (), "STANDBY"),
    "lever moved": (profile([(3.0, 0.0, True), (3.01, 0.3, True), (3.5, 0.3, True), (3.51, 0.0, True)]), (), "ACTIVE"),
    "gyro frames lost": (profile([]), (FrameFault("TipGyro", "silent", 3_000_000, 3_300_000),), "FAULT"),
}


@pytest.mark.parametrize("name", STOPS)
def test_a_stop_ramps_the_valve_to_zero_and_holds_it(name: str) -> None:
    lever, faults, state = STOPS[name]
    t_s, words, cycle = commands(Scenario(length_m=40.0, payload_kg=0.0, lever=lever, mode="identify",
                                          faults=faults, seed=1))
    running = np.flatnonzero(words == words.max())
    assert words.max() == 2 ** 14 and t_s[running[0]] == pytest.approx(2.51, abs=0.011)
    stop = running[-1]  # the step's last cycle: the ramp follows
    assert t_s[stop] < 3.1, "the step was cut short"
    ramp = words[stop:]
    assert np.abs(np.diff(ramp)).max() <= RAMP_STEP and np.all(np.diff(ramp) <= 0)  # no jump, down to 0
    assert not ramp[-100:].any() and cycle.mode.runs == 1 and cycle.mode.completed == 0  # 0 held, no restart
    assert cycle.state == state


def test_a_new_press_runs_the_experiment_again() -> None:
    t_s, words, cycle = commands(Scenario(length_m=40.0, payload_kg=0.0, lever=profile(
        [(3.0, 0.0, False), (4.0, 0.0, True)]), mode="identify", seed=1, duration_s=6.6))
    assert cycle.mode.runs == 2
    again = t_s[np.flatnonzero(words == words.max())]
    assert again[-1] == pytest.approx(6.59, abs=0.011) and again[0] < 3.0  # the second run's first step from ~6 s


@pytest.mark.parametrize("argv, message", [
    (["hil", "--mode", "identify", "--controller", "c-ecu", "--duration", "1"],
     "the C ECU node (firmware_ref/c/ecu) has no identification mode"),
    (["ecu", "--mode", "identify", "--firmware", "/bin/true"], "--mode identify cannot be used with --firmware"),
])
def test_the_c_ecu_refuses_the_identification_mode(argv: list[str], message: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
