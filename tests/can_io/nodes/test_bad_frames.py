"""Bad frames in closed loop: the ECU never crashes, counts each kind, and the firmware's
state machine (firmware_ref/fixed/state_machine.py) reaches FAULT within its documented
number of cycles, the valve command ramping to 0 by its STOP_RAMP per cycle; the trace
alone shows when (EcuStatus: Status_State and the Status_Fault* bits)."""
from __future__ import annotations

import pytest

from can_io.codec import load_codec
from can_io.contract import FAULT_SIGNALS
from can_io.mailbox import DEFAULT_TIMEOUT_CYCLES
from can_io.nodes.frames import Frame
from can_io.nodes.plant import FrameFault
from firmware_ref.fixed import state_machine as sm
from firmware_ref.period import TS_US
from plant_emulator.lever import LeverPoint, LeverProfile
from tools.core.nodes import HilResult, run_hil
from tools.core.scenario import Scenario

CODEC = load_codec()
FAULT_AT_US = 2_000_000
MOVE = Scenario(lever="raise_full", duration_s=3.5)
STATE = sm.MODE_NAMES


def run(**changes) -> tuple[HilResult, list[tuple[int, Frame]]]:
    delivered: list[tuple[int, Frame]] = []
    scenario = Scenario(**{**MOVE.__dict__, **changes})
    return run_hil(scenario, on_delivery=lambda t, frame: delivered.append((t, frame)), keep_history=True), delivered


def first_cycle(result: HilResult, condition) -> int:
    return next(record.k for record in result.ecu.history if record.t_us >= FAULT_AT_US and condition(record))


def assert_ramps_to_zero(result: HilResult, from_cycle: int) -> None:
    """From the FAULT cycle on the valve word shrinks by STOP_RAMP a cycle to 0 and stays there."""
    commands = [record.outputs.valve_command for record in result.ecu.history[from_cycle:]]
    for before, after in zip(commands, commands[1:]):
        assert abs(after) == max(0, abs(before) - sm.STOP_RAMP) and after * before >= 0
    assert commands[-1] == 0 and abs(commands[0]) > sm.STOP_RAMP  # it was moving
    applied = result.trajectory.command[result.trajectory.t_us >= result.ecu.history[-1].t_us - 100_000]
    assert (applied == 0).all()  # the plant's valve got there too


def assert_fault_in_time(result: HilResult, message: str) -> int:
    """FAULT at most STALE_LIMIT_CYCLES + 1 cycles after the first latch that saw ``message``
    stale, which is at most its timeout + one cycle after its last valid frame."""
    stale = first_cycle(result, lambda record: not record.snapshot.fresh[message])
    fault = first_cycle(result, lambda record: record.outputs.state == "FAULT")
    assert stale < fault <= stale + sm.STALE_LIMIT_CYCLES + 1
    last_valid = result.ecu.history[stale].snapshot.ages_us[message]
    assert last_valid is None or last_valid <= DEFAULT_TIMEOUT_CYCLES * CODEC[message].cycle_time_us + TS_US
    assert result.ecu.history[-1].outputs.state == "FAULT"
    return fault


def status_bits(delivered: list[tuple[int, Frame]], signal: str) -> list[int]:
    status = CODEC["EcuStatus"]
    index = status.signal_names.index(signal)
    return [status.decode(frame.data).values[index] for t, frame in delivered if frame.frame_id == status.frame_id]


def traced_states(delivered: list[tuple[int, Frame]]) -> list[dict[str, int]]:
    """Every EcuStatus frame of the trace as signal -> raw value, in bus order."""
    status = CODEC["EcuStatus"]
    return [status.as_dict(status.decode(frame.data).values) for _, frame in delivered
            if frame.frame_id == status.frame_id]


def assert_trace_shows_the_fault(result: HilResult, delivered: list[tuple[int, Frame]], fault_cycle: int,
                                 fault_signal: str) -> None:
    """The first EcuStatus with Status_State FAULT is the one of the fault cycle, with the cause's bit set;
    the fault bits stay latched from then on."""
    states = traced_states(delivered)
    first = next(index for index, status in enumerate(states) if status["Status_State"] == STATE.index("FAULT"))
    assert states[first]["Status_EcuCycle"] == fault_cycle & 0xFFFF == first  # one status frame per cycle from 0
    assert all(status[fault_signal] == 1 for status in states[first:])
    assert all(not any(status[name] for name in FAULT_SIGNALS) for status in states[:first])
    code = result.ecu.history[fault_cycle].outputs.fault_code
    assert {name for name in FAULT_SIGNALS if states[first][name]} == {
        name for name, bit in FAULT_SIGNALS.items() if code & bit}


def sensor_frames_after(delivered, name: str) -> int:
    return sum(1 for t, frame in delivered if frame.frame_id == CODEC[name].frame_id and t >= FAULT_AT_US)


@pytest.mark.parametrize(("message", "kind", "counter"), [
    ("StrainGauge", "crc", "crc"), ("TipGyro", "repeat", "counter_repeat"), ("AngleEncoder", "dlc", "dlc"),
    ("HandLever", "silent", None), ("LengthLoad", "crc", "crc"),
])
def test_a_bad_sensor_stream_leads_to_fault_and_the_valve_ramps_to_zero(message, kind, counter) -> None:
    result, delivered = run(faults=(FrameFault(message, kind, FAULT_AT_US),))
    counts = result.ecu.frame_counts()
    if counter is not None:
        assert counts[counter] == sensor_frames_after(delivered, message) > 0
    fault = assert_fault_in_time(result, message)
    assert_ramps_to_zero(result, fault)
    tag = {"StrainGauge": "Strain", "TipGyro": "Gyro", "AngleEncoder": "Encoder", "HandLever": "Lever",
           "LengthLoad": "LengthLoad"}[message]
    assert status_bits(delivered, f"Status_{tag}Timeout")[-1] == 1
    stale = {"StrainGauge": "Strain", "TipGyro": "Gyro", "AngleEncoder": "Angle", "HandLever": "Lever",
             "LengthLoad": "LengthLoad"}[message]
    assert_trace_shows_the_fault(result, delivered, fault, f"Status_Fault{stale}Stale")


def test_skipped_counters_are_counted_and_tolerated() -> None:
    result, delivered = run(faults=(FrameFault("TipGyro", "skip", FAULT_AT_US, FAULT_AT_US + 200_000),))
    counts = result.ecu.frame_counts()
    assert counts["counter_skip"] == 20 and counts["frames_lost"] == 20  # 200 ms of a 10 ms message
    assert {record.outputs.state for record in result.ecu.history[100:]} == {"ACTIVE"}
    assert {status["Status_State"] for status in traced_states(delivered)[100:]} == {STATE.index("ACTIVE")}


def test_unknown_identifiers_are_counted_and_change_nothing_else() -> None:
    foreign = tuple((FAULT_AT_US + 1000 * i, Frame(0x7F0 - i % 3, bytes([i % 256]) * 3)) for i in range(50))
    result, _ = run(injected=foreign)
    assert result.ecu.frame_counts()["unknown_id"] == 50 and result.plant.valve.unknown_id == 50
    assert {record.outputs.state for record in result.ecu.history[100:]} == {"ACTIVE"}


def test_a_low_priority_burst_of_10000_frames_is_counted_and_yields_to_the_sensors() -> None:
    burst = tuple((FAULT_AT_US, Frame(0x7FF, bytes(8))) for _ in range(10_000))
    result, _ = run(injected=burst, duration_s=6.0)  # the burst gets what the bus has left: about 3.3 s
    assert result.ecu.frame_counts()["unknown_id"] == 10_000
    assert {record.outputs.state for record in result.ecu.history[100:]} == {"ACTIVE"}
    assert result.bus.count_by_id[0x7FF] == 10_000


def test_a_high_priority_burst_starves_the_bus_into_fault_and_the_valve_closes() -> None:
    burst = tuple((FAULT_AT_US, Frame(0x001, bytes(8))) for _ in range(10_000))
    result, delivered = run(injected=burst, duration_s=5.0)
    assert result.ecu.frame_counts()["unknown_id"] == 10_000
    stale = first_cycle(result, lambda record: not record.snapshot.all_fresh)
    fault = first_cycle(result, lambda record: record.outputs.state == "FAULT")
    assert stale < fault <= stale + sm.STALE_LIMIT_CYCLES + 1
    assert_trace_shows_the_fault(result, delivered, fault, "Status_FaultGyroStale")
    # the valve frames are starved too: the valve amplifier closes on its own timeout
    assert result.plant.valve_closures >= 1
    assert result.trajectory.command[(result.trajectory.t_us > FAULT_AT_US + 50_000)
                                     & (result.trajectory.t_us < FAULT_AT_US + 1_000_000)].max() == 0.0


def test_releasing_the_deadman_stops_the_move_without_a_fault() -> None:
    points = [LeverPoint(0, 0.0, False), LeverPoint(500_000, 0.0, True), LeverPoint(1_000_000, 1.0, True),
              LeverPoint(FAULT_AT_US, 1.0, False)]
    result, delivered = run(lever=LeverProfile("release", points, 3_500_000, 30.0))
    release = first_cycle(result, lambda record: record.snapshot.values["Lever_Deadman"] == 0)
    standby = first_cycle(result, lambda record: record.outputs.state == "STANDBY")
    assert standby == release  # the transition is in the outputs of the cycle that latched it
    assert "FAULT" not in {record.outputs.state for record in result.ecu.history}
    traced = [status["Status_State"] for status in traced_states(delivered)]
    assert traced[standby - 1:standby + 1] == [STATE.index("ACTIVE"), STATE.index("STANDBY")]
    assert STATE.index("FAULT") not in traced
    assert_ramps_to_zero(result, standby + 1)


@pytest.mark.parametrize("rate", [20.0, 500.0])
def test_error_frames_at_a_rate_are_counted_by_the_ecu_and_the_move_goes_on(rate: float) -> None:
    from tools.core.nodes import ERROR_FRAME, error_frames

    scenario = Scenario(**{**MOVE.__dict__, "error_frames_per_s": rate, "seed": 7})
    frames = error_frames(scenario)
    assert frames == error_frames(Scenario(**{**scenario.__dict__})) != error_frames(
        Scenario(**{**scenario.__dict__, "seed": 8}))  # from the seed
    assert abs(len(frames) - rate * 3.5) < 5 * (rate * 3.5) ** 0.5  # a Poisson count of mean rate x 3.5 s
    result, delivered = run(error_frames_per_s=rate, seed=7)
    counts = result.ecu.frame_counts()
    assert counts["error"] == len(frames) == result.plant.valve.error_frames > 0
    assert sum(1 for _, frame in delivered if frame == ERROR_FRAME) == len(frames)
    assert {record.outputs.state for record in result.ecu.history[100:]} == {"ACTIVE"}
    assert counts["dlc"] == counts["crc"] == counts["counter_repeat"] == counts["frames_lost"] == 0
    clean, _ = run(seed=7)
    moved = result.trajectory.phi[-1] - result.trajectory.phi[0]
    assert moved == pytest.approx(clean.trajectory.phi[-1] - clean.trajectory.phi[0], rel=0.01)


def test_lost_gyro_frames_at_5_percent_are_counted_as_gaps_and_tolerated() -> None:
    result, delivered = run(faults=(FrameFault("TipGyro", "loss", FAULT_AT_US, None, 0.05),), seed=4)
    counts = result.ecu.frame_counts()
    received = sensor_frames_after(delivered, "TipGyro")
    sent = (int(MOVE.duration_s * 1e6) - FAULT_AT_US) // CODEC["TipGyro"].cycle_time_us
    assert 0 < sent - received == counts["frames_lost"]  # a gap of one or two frames: under 16, counted exactly
    assert {record.outputs.state for record in result.ecu.history[100:]} == {"ACTIVE"}
