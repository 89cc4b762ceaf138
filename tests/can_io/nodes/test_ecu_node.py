"""The ECU node: latch, frames of a cycle, counters, and frames that must not hurt it."""
from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_io.codec import load_codec
from can_io.contract import FAULT_SIGNALS
from can_io.e2e import E2EStatus
from can_io.mailbox import Snapshot, receive_key
from can_io.nodes.controller import CycleOutputs, FixedCycle
from can_io.nodes.ecu import EcuNode
from firmware_ref.fixed import state_machine as sm

CODEC = load_codec()
REPO = Path(__file__).resolve().parents[3]
INPUT_VALUES = {
    "HandLever": [1, 500], "AngleEncoder": [65_000], "StrainGauge": [-1234], "TipGyro": [77], "LengthLoad": [53_200, 3000],
}


class Recorder:
    """A controller cycle that records its snapshots and returns preset outputs."""

    def __init__(self, outputs: CycleOutputs) -> None:
        self.outputs = outputs
        self.snapshots: list[Snapshot] = []

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        self.snapshots.append(snapshot)
        return self.outputs


def decoded(frames, name: str) -> tuple[int, dict[str, int]]:
    message = CODEC[name]
    (data,) = [frame.data for frame in frames if frame.frame_id == message.frame_id]
    status, counter, values = message.decode(data)
    assert status is E2EStatus.OK
    return counter, message.as_dict(values)


def feed(ecu: EcuNode, t_us: int, counter: int, skip: tuple[str, ...] = ()) -> None:
    for name, values in INPUT_VALUES.items():
        if name not in skip:
            ecu.receive(CODEC[name].frame_id, CODEC[name].encode(values, counter), t_us)


def test_cycle_frames_carry_cycle_counters_latched_counters_and_timeouts() -> None:
    outputs = CycleOutputs(valve_command=-16384, mode=2, schedule_clamped=True, saturated=True,
                           saturation_count=70_000, diagnostics={"DiagObs_V0Hat": 12, "DiagCtl_UFb": -99})
    ecu = EcuNode(CODEC, Recorder(outputs))
    ecu.cycle = 0x12345F  # wraps of the 16-bit cycle fields
    feed(ecu, 1_000, counter=7)
    feed(ecu, 6_000, counter=8, skip=("TipGyro",))
    frames = ecu.run_cycle(10_000)
    assert [frame.frame_id for frame in frames] == [0x0A0, 0x200, 0x400, 0x401, 0x402]
    assert {CODEC.by_id[f.frame_id].decode(f.data).counter for f in frames} == {0x12345F % 16}
    _, valve = decoded(frames, "ValveCommand")
    assert valve["Valve_Command"] == -16384 and valve["Valve_EcuCycle"] == 0x345F
    assert valve["Valve_LatchedLeverCounter"] == 8 and valve["Valve_LatchedGyroCounter"] == 7
    _, status = decoded(frames, "EcuStatus")
    assert status["Status_EcuCycle"] == 0x345F and status["Status_SaturationCount"] == 70_000 % 256
    assert (status["Status_Mode"], status["Status_ScheduleClamped"], status["Status_Saturated"]) == (2, 1, 1)
    assert (status["Status_State"], status["Status_Observer"]) == (2, 0)  # ACTIVE, MIMO (the defaults)
    # the gyro frame is 9 ms old at the latch: within its 30 ms timeout
    assert [status[f"Status_{tag}Timeout"] for tag in ("Lever", "Encoder", "Strain", "Gyro", "LengthLoad")] == [0] * 5
    assert decoded(frames, "EcuDiagObserver")[1] == {"DiagObs_V0Hat": 12, "DiagObs_V1Hat": 0, "DiagObs_OffsetHat": 0}
    assert ecu.cycle == 0x123460


@pytest.mark.parametrize("fault_name", sorted(sm.FAULT_BITS))
def test_state_and_each_fault_code_bit_reach_their_status_signals(fault_name: str) -> None:
    code = sm.FAULT_BITS[fault_name] | sm.FAULT_BITS["angle_jump"]
    ecu = EcuNode(CODEC, Recorder(CycleOutputs(0, 1, state="FAULT", fault_code=code, observer=1)))
    _, status = decoded(ecu.run_cycle(0), "EcuStatus")
    assert (status["Status_State"], status["Status_Mode"], status["Status_Observer"]) == (3, 1, 1)
    raised = {name for name in FAULT_SIGNALS if status[name]}
    assert raised == {name for name, bit in FAULT_SIGNALS.items() if code & bit}
    assert len(raised) == (1 if fault_name == "angle_jump" else 2)


def test_stale_inputs_set_their_timeout_bits() -> None:
    recorder = Recorder(CycleOutputs(0, 2))
    ecu = EcuNode(CODEC, recorder)
    feed(ecu, 0, counter=0)
    feed(ecu, 40_000, counter=1, skip=("TipGyro", "LengthLoad"))
    _, status = decoded(ecu.run_cycle(40_000), "EcuStatus")
    assert status["Status_GyroTimeout"] == 1 and status["Status_LengthLoadTimeout"] == 0  # 100 ms message
    assert recorder.snapshots[-1].fresh["TipGyro"] is False
    _, status = decoded(ecu.run_cycle(310_000), "EcuStatus")
    assert status["Status_LengthLoadTimeout"] == 1 and status["Status_LeverTimeout"] == 1


def test_diagnostics_saturate_and_bad_valve_commands_are_refused() -> None:
    ecu = EcuNode(CODEC, Recorder(CycleOutputs(0, 2, diagnostics={"DiagObs_V0Hat": 10**9, "DiagRef_Z2Ref": -10**9})))
    frames = ecu.run_cycle(0)
    assert decoded(frames, "EcuDiagObserver")[1]["DiagObs_V0Hat"] == 32767
    assert decoded(frames, "EcuDiagReference")[1]["DiagRef_Z2Ref"] == -32768
    for bad in (40_000, 0.5):
        with pytest.raises(ValueError, match="not a Q15 integer"):
            EcuNode(CODEC, Recorder(CycleOutputs(bad, 2))).run_cycle(0)  # type: ignore[arg-type]


def test_each_kind_of_bad_frame_is_counted() -> None:
    ecu = EcuNode(CODEC, Recorder(CycleOutputs(0, 2)))
    gyro = CODEC["TipGyro"]
    good = gyro.encode([5], 3)
    ecu.receive(gyro.frame_id, good, 0)
    ecu.receive(gyro.frame_id, good, 1)                                    # repeated counter
    ecu.receive(gyro.frame_id, gyro.encode([5], 6), 2)                     # skipped: 2 frames lost
    ecu.receive(gyro.frame_id, bytes([good[0] ^ 1]) + good[1:], 3)         # wrong CRC
    ecu.receive(gyro.frame_id, good + b"\0", 4)                            # wrong DLC
    ecu.receive(0x123, b"\1\2", 5)                                         # unknown id
    ecu.receive(CODEC["ValveCommand"].frame_id, bytes(8), 6)               # the ECU's own frame, echoed
    next_good = gyro.encode([9], 7)
    ecu.receive(receive_key(gyro.frame_id, error=True), next_good, 7)        # an error frame
    ecu.receive(receive_key(gyro.frame_id, remote=True), b"", 8)             # a remote frame
    ecu.receive(receive_key(gyro.frame_id, extended=True), next_good, 9)     # 0x00000100, 29-bit
    ecu.receive(receive_key(gyro.frame_id, fd=True), next_good, 10)          # CAN FD
    ecu.run_cycle(20)                                                      # the four inputs not sent: stale
    assert ecu.frame_counts() == {"accepted": 2, "error": 1, "remote": 1, "extended": 1, "fd": 1, "unknown_id": 1,
                                  "ignored": 1, "dlc": 1, "crc": 1, "counter_repeat": 1, "counter_skip": 1,
                                  "frames_lost": 2, "stale": 4}
    latched = ecu.controller.snapshots[-1]
    assert latched.values["Gyro_PitchRate"] == 5 and latched.counters["TipGyro"] == 6  # none of the four was data


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0x100, 0x101, 0x108, 0x110, 0x300, 0x0A0, 0x7FF, 0x1ABCDEF]),
                          st.binary(min_size=0, max_size=8)), max_size=40))
def test_no_frame_content_crashes_the_ecu(frames: list[tuple[int, bytes]]) -> None:
    ecu = EcuNode(CODEC, FixedCycle(CODEC))
    for t_us, (frame_id, data) in enumerate(frames):
        ecu.receive(frame_id, data, t_us * 100)
        if t_us % 10 == 9:
            ecu.run_cycle(t_us * 100)
    counts = ecu.frame_counts()
    assert sum(counts[kind] for kind in ("accepted", "dlc", "crc", "counter_repeat", "unknown_id", "ignored")) == len(frames)


def test_a_dbc_that_lacks_a_status_signal_the_node_fills_is_refused(tmp_path) -> None:
    text = (REPO / "dbc" / "ladder.dbc").read_text()
    changed = tmp_path / "no_observer.dbc"
    changed.write_text("".join(line for line in text.splitlines(keepends=True) if "Status_Observer" not in line))
    with pytest.raises(ValueError, match=r"EcuStatus lacks the signals \['Status_Observer'\] and has \[\] "
                                         r".* update dbc/ladder.dbc or can_io/contract.py"):
        EcuNode(load_codec(changed), Recorder(CycleOutputs(0, 2)))
