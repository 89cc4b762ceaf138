"""Frame lengths on the wire: CRC-15, exact bit stuffing, bit rates; one implementation for
the bus model and the trace statistics; python-can messages of frames."""
from __future__ import annotations

import copy

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_io.nodes.frames import (
    BitTiming, Frame, crc15_bits, exact_frame_bits, exact_stuff_bits, frame_bits, stuff_bit_count,
)
from tools.trace import bitstuff


def stuffed(bits: list[int]) -> list[int]:
    """The transmitted stream: a complementary bit after every run of 5 (an independent writing)."""
    out: list[int] = []
    run = 0
    for bit in bits:
        out.append(bit)
        run = run + 1 if len(out) > 1 and out[-2] == bit else 1
        if run == 5:
            out.append(1 - bit)
            run = 1
    return out


def destuffed(stream: list[int]) -> list[int]:
    out: list[int] = []
    run, skip = 0, False
    for index, bit in enumerate(stream):
        if skip:
            skip, run = False, 1
            continue
        out.append(bit)
        run = run + 1 if index and stream[index - 1] == bit else 1
        if run == 5:
            skip = True
    return out


frames = st.builds(
    lambda extended, frame_id, data: Frame(frame_id & (0x1FFFFFFF if extended else 0x7FF), data, extended),
    st.booleans(), st.integers(0, 0x1FFFFFFF), st.binary(min_size=0, max_size=8),
)


def test_crc15_check_value() -> None:
    bits = [(byte >> (7 - i)) & 1 for byte in b"123456789" for i in range(8)]
    assert crc15_bits(bits) == 0x059E  # CRC-15/CAN check value


@settings(max_examples=400, deadline=None)
@given(frames)
def test_exact_stuffing_matches_the_bit_stream(frame: Frame) -> None:
    bits = frame_bits(frame.frame_id, frame.extended, False, len(frame.data), frame.data)
    stream = stuffed(bits)
    assert destuffed(stream) == bits
    assert all(len(set(stream[i:i + 6])) == 2 for i in range(len(stream) - 5)), "6 equal bits on the wire"
    assert exact_stuff_bits(frame) == stuff_bit_count(bits) == len(stream) - len(bits)


@settings(max_examples=200, deadline=None)
@given(frames)
def test_stuffing_modes_bound_each_other(frame: Frame) -> None:
    exact, worst, none = (BitTiming(500_000, mode).frame_bits(frame) for mode in ("exact", "worst", "none"))
    assert none == (67 if frame.extended else 47) + 8 * len(frame.data)
    assert none <= exact <= worst


def test_durations_follow_the_bit_rate() -> None:
    frame = Frame(0x0A0, bytes.fromhex("f4 34 00 c0 34 12 65 87"))
    bits = BitTiming(500_000).frame_bits(frame)
    assert bits == 111 + exact_stuff_bits(frame)
    assert BitTiming(500_000).duration_us(frame) == 2 * bits
    assert BitTiming(1_000_000).duration_us(frame) == bits
    assert BitTiming(125_000).duration_us(frame) == 8 * bits
    assert BitTiming(800_000).duration_us(frame) == -(-bits * 5 // 4)  # 1.25 us a bit, rounded up
    zeros = Frame(0x000, bytes(8))
    assert BitTiming(500_000).frame_bits(zeros) > BitTiming(500_000, "none").frame_bits(zeros)


@pytest.mark.parametrize(("bitrate", "stuffing"), [(5_000, "exact"), (500_000, "some")])
def test_bad_timing_is_refused(bitrate: int, stuffing: str) -> None:
    with pytest.raises(ValueError, match="bit rate|stuffing"):
        BitTiming(bitrate, stuffing)  # type: ignore[arg-type]


@settings(max_examples=100, deadline=None)
@given(st.lists(frames, min_size=1, max_size=30))
def test_trace_statistics_and_bus_model_count_the_same_bits(batch: list[Frame]) -> None:
    data = np.zeros((len(batch), 8), np.uint8)
    for row, frame in enumerate(batch):
        data[row, :len(frame.data)] = np.frombuffer(frame.data, np.uint8)
    lengths = exact_frame_bits(np.array([f.frame_id for f in batch]), np.array([f.extended for f in batch]),
                               np.zeros(len(batch), bool), np.array([len(f.data) for f in batch]), data)
    assert lengths.tolist() == [BitTiming().frame_bits(frame) for frame in batch]


@pytest.mark.parametrize(("trace_name", "frames_name"), [("exact_bits", "exact_frame_bits"), ("crc15", "crc15_bits"),
                                                         ("unstuffed_bits", "unstuffed_bits"),
                                                         ("worst_case_bits", "worst_case_bits")])
def test_tools_trace_uses_this_implementation(monkeypatch: pytest.MonkeyPatch, trace_name: str,
                                              frames_name: str) -> None:
    """tools.trace.bitstuff imports this module on first use (python-can): its functions call these."""
    from can_io.nodes import frames

    calls = []
    monkeypatch.setattr(frames, frames_name, lambda *args: calls.append(args) or "counted")
    assert getattr(bitstuff, trace_name)(*range(getattr(bitstuff, trace_name).__code__.co_argcount)) == "counted"
    assert len(calls) == 1


def test_a_frame_message_copies_into_an_independent_can_message() -> None:
    message = Frame(0x18FF0001, b"\x01\x02\x03", extended=True).to_message(1.25, "bus")
    duplicate = copy.deepcopy(message)  # what python-can's virtual bus does for each receiver
    assert type(duplicate) is can.Message and duplicate.equals(message, timestamp_delta=0.0, check_channel=True)
    assert duplicate.is_extended_id and duplicate.dlc == 3 and duplicate.data is not message.data
    duplicate.data[0] = 9
    assert message.data[0] == 1 and Frame.from_message(message) == Frame(0x18FF0001, b"\x01\x02\x03", True)
