"""Mailboxes: latest valid values, freshness against 3 cycle times, error counts, latch."""
from __future__ import annotations

import pytest

from can_io.codec import load_codec
from can_io.e2e import E2EStatus
from can_io.mailbox import Mailbox, Mailboxes

CODEC = load_codec()
LEVER = CODEC["HandLever"]  # 10 ms
GYRO = CODEC["TipGyro"]  # 10 ms


def lever_frame(position: int, counter: int) -> bytes:
    return LEVER.encode([1, position], counter)


def test_ecu_receives_the_five_input_messages() -> None:
    boxes = Mailboxes.for_node(CODEC, "ECU")
    assert set(boxes.boxes) == {"HandLever", "AngleEncoder", "StrainGauge", "TipGyro", "LengthLoad"}
    assert set(Mailboxes.for_node(CODEC, "VALVE").boxes) == {"ValveCommand"}
    with pytest.raises(ValueError, match="receives no message"):
        Mailboxes.for_node(CODEC, "NOBODY")


def test_timeout_is_three_cycle_times_from_the_dbc() -> None:
    boxes = Mailboxes.for_node(CODEC, "ECU")
    assert boxes.boxes["HandLever"].timeout_us == 30_000
    assert boxes.boxes["TipGyro"].timeout_us == 30_000
    assert boxes.boxes["LengthLoad"].timeout_us == 300_000
    assert Mailboxes(CODEC, ["HandLever"], timeout_cycles=5).boxes["HandLever"].timeout_us == 50_000


def test_freshness_follows_the_age_of_the_last_valid_frame() -> None:
    box = Mailbox(LEVER)
    assert not box.is_fresh(0) and box.age_us(0) is None
    assert box.receive(lever_frame(100, 0), 1_000) is E2EStatus.OK
    assert box.values == (1, 100) and box.counter == 0 and box.received_us == 1_000
    assert box.is_fresh(31_000) and box.age_us(31_000) == 30_000
    assert not box.is_fresh(31_001)


def test_repeated_counter_is_rejected_and_does_not_refresh() -> None:
    box = Mailbox(LEVER)
    box.receive(lever_frame(100, 5), 0)
    assert box.receive(lever_frame(200, 5), 10_000) is E2EStatus.REPEATED
    assert box.values == (1, 100) and box.received_us == 0
    assert box.errors.counter_repeat == 1 and box.accepted == 1


def test_skipped_counter_is_accepted_and_counts_lost_frames() -> None:
    box = Mailbox(LEVER)
    box.receive(lever_frame(100, 14), 0)
    assert box.receive(lever_frame(300, 2), 40_000) is E2EStatus.SKIPPED  # 15, 0, 1 lost
    assert box.values == (1, 300) and box.counter == 2
    assert (box.errors.counter_skip, box.errors.frames_lost) == (1, 3)
    assert box.receive(lever_frame(301, 3), 50_000) is E2EStatus.OK
    assert box.accepted == 3


def test_crc_and_dlc_errors_are_counted_and_rejected() -> None:
    box = Mailbox(LEVER)
    box.receive(lever_frame(100, 0), 0)
    corrupted = bytearray(lever_frame(999, 1))
    corrupted[2] ^= 0x01
    assert box.receive(bytes(corrupted), 10_000) is E2EStatus.CRC
    assert box.receive(lever_frame(999, 1)[:3], 10_000) is E2EStatus.DLC
    assert box.receive(lever_frame(999, 1) + b"\x00", 10_000) is E2EStatus.DLC
    assert (box.errors.crc, box.errors.dlc) == (1, 2)
    assert box.values == (1, 100)
    assert box.receive(lever_frame(101, 1), 20_000) is E2EStatus.OK  # sequence continues after rejects


def test_frames_out_of_time_order_are_a_caller_error() -> None:
    box = Mailbox(LEVER)
    box.receive(lever_frame(100, 0), 5_000)
    with pytest.raises(ValueError, match="older than the last one"):
        box.receive(lever_frame(100, 1), 4_999)
    with pytest.raises(ValueError, match="before the last reception"):
        box.is_fresh(4_000)


def test_unknown_and_foreign_ids_are_ignored_and_counted() -> None:
    boxes = Mailboxes.for_node(CODEC, "ECU")
    assert boxes.receive(0x7FF, b"\x00", 0) is None
    valve = CODEC["ValveCommand"]
    assert boxes.receive(valve.frame_id, valve.encode([0] * 7, 0), 0) is None  # the ECU's own echo
    assert (boxes.unknown_id, boxes.ignored) == (1, 1)


def test_latch_gives_values_freshness_and_latched_counters() -> None:
    boxes = Mailboxes.for_node(CODEC, "ECU")
    boxes.receive(LEVER.frame_id, lever_frame(-400, 7), 1_000)
    for step, t_us in enumerate(range(0, 20_000, 5_000)):
        boxes.receive(GYRO.frame_id, GYRO.encode([step * 10], step), t_us)
    snapshot = boxes.latch(20_000)
    assert snapshot.t_us == 20_000
    assert snapshot.values == {"Lever_Deadman": 1, "Lever_Position": -400, "Gyro_PitchRate": 30}
    assert snapshot.counters == {"TipGyro": 3, "StrainGauge": None, "AngleEncoder": None, "HandLever": 7,
                                 "LengthLoad": None}
    assert snapshot.ages_us["HandLever"] == 19_000 and snapshot.ages_us["TipGyro"] == 5_000
    assert snapshot.fresh == {"TipGyro": True, "StrainGauge": False, "AngleEncoder": False, "HandLever": True,
                              "LengthLoad": False}
    assert not snapshot.all_fresh
    assert boxes.latch(31_000).fresh["HandLever"]  # last lever at 1 ms: exactly at its 30 ms timeout
    assert not boxes.latch(31_001).fresh["HandLever"] and boxes.latch(31_001).fresh["TipGyro"]
    assert boxes.latch(45_000).fresh["TipGyro"]  # last gyro at 15 ms: exactly at its 30 ms timeout
    assert not boxes.latch(45_001).fresh["TipGyro"]


def test_latch_is_all_fresh_when_every_input_arrived() -> None:
    boxes = Mailboxes.for_node(CODEC, "ECU")
    for box in boxes.boxes.values():
        codec = box.codec
        boxes.receive(codec.frame_id, codec.encode([0] * len(codec.signal_names), 0), 0)
    assert boxes.latch(10_000).all_fresh
