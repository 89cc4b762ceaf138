"""Identification from lock-step HIL traces (the real bus path: the ECU's identification mode,
the frames' time stamps at their reception): the sensors are sampled before the ECU latches
them and the valve frame goes after it, so each sensor's delay to the command taking effect
is measured from the trace and modelled; every identified value within issue 16's bounds of
the plant's true values (2 % on frequencies, 10 % on damping and gains)."""
from __future__ import annotations

import functools
from pathlib import Path

import pytest

from can_io.codec import load_codec
from plant_emulator.params import load_params
from tools.core.nodes import run_hil
from tools.core.scenario import TS_US, Scenario
from tools.hil.output import lockstep_trace
from tools.identify.core import Identification, identify
from tools.identify.experiment import (
    PERTURBED, PlantTruth, identification_valve, perturbed_params, plant_truth, recording_frames, run_open_loop,
)
from tools.identify.params_fit import write_params
from tools.identify.signals import IdentifyError, Recording, recording_from_trace
from tools.trace.synth import write_candump

LENGTHS_M, LOADS_KG, SEEDS = (53.2, 40.0, 30.0), (0.0, 300.0), (1, 2)
CASES = [(length, load, seed) for length in LENGTHS_M for load in LOADS_KG for seed in SEEDS]


def plant_file(folder: Path, seed: int) -> Path:
    """The plant of ``perturbed_params(seed)`` as a parameter file (a scenario's plant is a file)."""
    plant = perturbed_params(seed)
    values: dict[str, object] = {key: getattr(getattr(plant, key.partition(".")[0]), key.partition(".")[2])
                                 for key in PERTURBED}
    values["damping.ratios"] = list(plant.damping.ratios)
    path = folder / f"plant_seed{seed}.toml"
    write_params(values, [f"perturbed_params({seed}): the test's plant"], path)
    assert load_params(path) == plant
    return path


@functools.lru_cache(maxsize=None)
def bus_round_trip(folder: Path, length_m: float, payload_kg: float, seed: int
                   ) -> tuple[Recording, PlantTruth, Identification]:
    """The identification mode's lock-step trace on the plant of ``seed`` (the experiment from
    the committed file, as the ECU's tables), read back and identified with the committed prior."""
    scenario = Scenario(length_m=length_m, payload_kg=payload_kg, lever="identify", mode="identify", seed=seed,
                        params_path=plant_file(folder, seed), tables="committed")
    path = folder / f"L{length_m:g}_{payload_kg:g}kg_seed{seed}.log"
    with lockstep_trace(path) as (_, on_frame):
        result = run_hil(scenario, on_delivery=on_frame)
    recording = recording_from_trace(path)
    return recording, plant_truth(result.plant.plant, 0.0), identify(recording)  # the bias is not judged here


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("bus_traces")


def relative_error(estimate: float, truth: float) -> float:
    return abs(estimate / truth - 1.0)


@pytest.mark.parametrize("length_m,payload_kg,seed", CASES)
def test_a_bus_trace_identifies_within_the_issues_bounds(folder: Path, length_m: float, payload_kg: float,
                                                          seed: int) -> None:
    recording, truth, found = bus_round_trip(folder, length_m, payload_kg, seed)
    modes, actuator = found.modes, found.actuator
    for i in range(2):
        assert relative_error(modes.freq_hz[i].value, truth.freq_hz[i]) < 0.02, f"f{i}"
        for name, estimate, true in (("D", modes.damping[i], truth.damping[i]),
                                     ("b", modes.strain_gain[i], truth.strain_gain[i]),
                                     ("g", modes.gyro_gain[i], truth.gyro_gain[i])):
            assert relative_error(estimate.value, true) < 0.10, f"{name}{i}"
            assert estimate.determined(0.1), f"{name}{i}: not determined"
    assert relative_error(actuator.tau_s.value, truth.tau_s) < 0.10
    for gain, angle in zip(actuator.gains_rad_s, actuator.angles_rad):
        assert relative_error(gain.value, truth.params.actuator.gain_rad_s(angle)) < 0.10


def test_the_delays_are_measured_from_the_time_stamps(folder: Path) -> None:
    """Each sensor's delay: from its frame's reception (the sensors sample 1 ms before the
    ECU's latch, their frames follow each other on the bus) to the valve frame's (0.5 ms after
    the latch, plus its time on the bus): between 1 and 1.5 ms + a frame, in the order the
    frames win the bus (gyro 0x100, strain 0x101, encoder 0x108: the later, the shorter)."""
    recording = bus_round_trip(folder, 40.0, 0.0, 1)[0]
    delays = (recording.gyro_delay_s, recording.strain_delay_s, recording.angle_delay_s)
    assert 1e-3 < delays[2] < delays[1] < delays[0] < 2e-3 < TS_US * 1e-6


def test_a_sensor_slower_than_the_ecus_cycle_says_what_to_record(tmp_path: Path) -> None:
    """A tip gyro sending every third cycle only: its frames come a cycle or more before most
    valve frames, so its readings are not the cycle's: refused, saying what to record."""
    recording = run_open_loop(load_params(), 40.0, 0.0, 60.0, identification_valve(load_params(), 40.0, 0.0, 60.0))[0]
    gyro_id, every = load_codec()["TipGyro"].frame_id, 3
    counts: dict[int, int] = {}

    def keep(frame_id: int) -> bool:
        counts[frame_id] = counts.get(frame_id, -1) + 1
        return frame_id != gyro_id or counts[frame_id] % every == 0

    trace = write_candump(tmp_path / "slow_gyro.log", (frame for frame in recording_frames(recording) if keep(frame[1])))
    with pytest.raises(IdentifyError, match=r"the tip gyro frames come 1\d\.\d ms before the valve frames, not within the "
                                            "ECU's cycle of 10 ms; record the bus with the sensors sending every ECU cycle"):
        recording_from_trace(trace)
