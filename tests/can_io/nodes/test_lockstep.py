"""Lock-step runs: the bus model's arbitration and timing, and the same trajectory to the
bit over every transport (memory, virtual bus, udp_multicast in one and in two processes)."""
from __future__ import annotations

import numpy as np
import pytest
from lockstep_support import recorded_run, run_against_ecu_process, same_run

from can_io.bus import open_bus
from can_io.codec import load_codec
from can_io.mailbox import receive_key
from can_io.nodes.controller import FixedCycle
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import BitTiming, Frame
from can_io.nodes.lockstep import EcuAtCycles, LockstepError, ScriptedFrames, run_lockstep
from can_io.nodes.plant import TxTiming
from tools.core.nodes import run_hil, run_plant_lockstep
from tools.core.scenario import Scenario

TIMING = BitTiming()
SCENARIO = Scenario(duration_s=3.0, jitter_us=300, seed=3)


class Listener:
    """A node that only records what it receives."""

    def __init__(self) -> None:
        self.received: list[tuple[int, int]] = []

    def next_activation(self) -> int:
        return 1 << 62

    def activate(self, t_us: int) -> list:
        return []

    def receive(self, frame_id: int, data: bytes, t_us: int) -> None:
        self.received.append((t_us, frame_id))


def test_arbitration_lowest_identifier_first_and_frames_back_to_back() -> None:
    frames = [Frame(0x300, bytes(6)), Frame(0x100, bytes(4)), Frame(0x101 << 18, bytes(8), extended=True),
              Frame(0x101, bytes(5))]
    listener = Listener()
    stats = run_lockstep([ScriptedFrames([(1000, frame) for frame in frames]), listener], 100_000)
    order = [Frame(0x100, bytes(4)), Frame(0x101, bytes(5)), frames[2], frames[0]]  # base before extended
    expected, t = [], 1000
    for frame in order:
        t += TIMING.duration_us(frame)
        expected.append((t, receive_key(frame.frame_id, frame.extended)))  # a 29-bit id carries its flag
    assert listener.received == expected
    assert stats.frames == 4 and stats.busy_us == t - 1000


def test_a_busy_bus_delays_and_a_later_urgent_frame_overtakes() -> None:
    long, urgent, slow = Frame(0x400, bytes(8)), Frame(0x001, bytes(1)), Frame(0x200, bytes(1))
    listener = Listener()
    run_lockstep([ScriptedFrames([(0, long), (10, slow), (20, urgent)]), listener], 100_000)
    end_long = TIMING.duration_us(long)
    assert listener.received == [(end_long, 0x400), (end_long + TIMING.duration_us(urgent), 0x001),
                                 (end_long + TIMING.duration_us(urgent) + TIMING.duration_us(slow), 0x200)]


def test_a_frame_ending_at_the_latch_is_latched() -> None:
    codec = load_codec()
    gyro = Frame(0x100, codec["TipGyro"].encode([42], 5))
    ecu = EcuNode(codec, FixedCycle(codec), keep_history=True)
    hand_over = 10_000 - TIMING.duration_us(gyro)
    run_lockstep([ScriptedFrames([(hand_over, gyro)]), EcuAtCycles(ecu)], 20_001)
    first, second = ecu.history[1].snapshot, ecu.history[2].snapshot
    assert first.t_us == 10_000 and first.counters["TipGyro"] == 5 and first.ages_us["TipGyro"] == 0
    assert second.fresh["TipGyro"] is True


@pytest.fixture(scope="module")
def in_memory():
    return recorded_run(SCENARIO)


def test_virtual_bus_run_is_the_memory_run_to_the_bit(in_memory, bus_pair) -> None:
    virtual = recorded_run(SCENARIO, bus_pair("virtual"))
    assert same_run(virtual, in_memory)
    result = virtual[0]
    assert len(result.trajectory) == 300 and result.ecu.frame_counts()["accepted"] == 1230  # 41 input frames a 100 ms


def test_udp_multicast_in_one_process_is_the_memory_run_to_the_bit(in_memory, bus_pair, udp_port) -> None:
    assert same_run(recorded_run(SCENARIO, bus_pair("udp_multicast", port=udp_port)), in_memory)


def test_ecu_in_another_process_is_the_memory_run_to_the_bit(in_memory, udp_port) -> None:
    run, out = run_against_ecu_process(SCENARIO, ["-i", "udp_multicast", "--bus-kwargs", f"port={udp_port}"],
                                       lambda: open_bus("udp_multicast", port=udp_port), 60, 30)
    assert same_run(run, in_memory)
    assert "300 cycles" in out


def test_the_seed_decides_the_run() -> None:
    short = Scenario(duration_s=1.0, jitter_us=300)
    first, again, other = (run_hil(Scenario(**{**short.__dict__, "seed": seed})) for seed in (1, 1, 2))
    assert first.trajectory.identical(again.trajectory)
    assert not np.array_equal(first.trajectory.v, other.trajectory.v)


def test_jittered_frames_leave_within_their_jitter(in_memory) -> None:
    _, delivered = in_memory
    gyro_times = np.array([t for t, frame in delivered if frame.frame_id == 0x100])
    sampled = 9_000 + 10_000 * np.arange(len(gyro_times))  # sampled at 9 ms of each cycle
    latency = gyro_times - sampled
    assert latency.min() >= TIMING.duration_us(Frame(0x100, bytes(4))) - 10  # at least the frame time (+-stuffing)
    assert latency.max() <= 300 + 2 * 260 + 200  # jitter, a frame in the way, its own frame
    assert len(set(latency.tolist())) > 50  # the jitter is there


def test_phases_place_the_sampling_instants() -> None:
    delivered: list[tuple[int, Frame]] = []
    scenario = Scenario(duration_s=0.5, timing={"TipGyro": TxTiming(1_500), "HandLever": TxTiming(2_000)})
    run_hil(scenario, on_delivery=lambda t, frame: delivered.append((t, frame)))
    gyro = {t % 10_000 for t, frame in delivered if frame.frame_id == 0x100}
    lever = {t % 10_000 for t, frame in delivered if frame.frame_id == 0x110}
    assert min(gyro) > 1_500 and max(gyro) < 1_500 + 400 and min(lever) > 2_000 and max(lever) < 2_000 + 400


def test_a_missing_ecu_process_is_a_clear_error(udp_port) -> None:
    with open_bus("udp_multicast", port=udp_port) as bus, pytest.raises(LockstepError, match="start `ladder ecu`"):
        run_plant_lockstep(Scenario(duration_s=0.1), bus, connect_timeout_s=0.3)
