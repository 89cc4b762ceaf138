"""CRC-15 and exact bit stuffing against the CRC catalogue, a frame derived by hand and a literal reference."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tools.trace.bitstuff import crc15, exact_bits, frame_bits, unstuffed_bits, worst_case_bits
from trace_helpers import literal_stuffed_length

CAN_CRC_DIVISOR = (1 << 15) | 0x4599  # x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1


def crc_by_division(bits: list[int]) -> int:
    """Remainder of the message times x^15 divided by the generator, by long division on an int."""
    remainder = int("".join(map(str, bits)) or "0", 2) << 15
    for power in range(remainder.bit_length() - 1, 14, -1):
        if remainder >> power & 1:
            remainder ^= CAN_CRC_DIVISOR << (power - 15)
    return remainder


def test_crc15_check_value_of_the_catalogue() -> None:
    # CRC-15/CAN in the CRC RevEng catalogue: poly 0x4599, init 0, check 0x059E for "123456789"
    bits = np.unpackbits(np.frombuffer(b"123456789", np.uint8))
    assert crc15(bits) == 0x059E
    assert crc_by_division(bits.tolist()) == 0x059E


def test_all_zero_frame_derived_by_hand() -> None:
    # ID 0x000, data frame, DLC 0: SOF, 11 ID bits, RTR, IDE, r0 and 4 DLC bits are 19 zeros; the CRC of
    # all-zero bits from register 0 is 0, so 34 zeros are stuffed: a 1 after every 5 zeros -> 6 stuff
    # bits (the last 4 zeros need none). 47 + 6 = 53 bits on the wire.
    bits = frame_bits(0, False, False, 0, b"")
    assert bits.tolist() == [0] * 34
    assert exact_bits(np.array([0]), np.array([False]), np.array([False]), np.array([0]),
                      np.zeros((1, 8), np.uint8)).tolist() == [53]


def test_alternating_frame_derived_by_hand() -> None:
    # ID 0x555 = 101 0101 0101: SOF 0, then alternating bits, RTR IDE r0 = 000, DLC 1 = 0001, data 0x00:
    # 0 10101010101 000 0001 00000000, then the CRC. Up to the CRC two stuff bits: RTR, IDE, r0 and the
    # DLC's three leading zeros are 6 zeros (a stuff bit after the 5th); the DLC's 1 is followed by the
    # 8 zero data bits (a stuff bit after the 5th).
    bits = frame_bits(0x555, False, False, 1, b"\x00")
    assert bits[:27].tolist() == [0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0]
    crc = crc_by_division(bits[:27].tolist())
    assert bits[27:].tolist() == [(crc >> (14 - k)) & 1 for k in range(15)]
    assert literal_stuffed_length(bits[:27].tolist()) == 27 + 2
    expected = unstuffed_bits(False, 1) + literal_stuffed_length(bits.tolist()) - len(bits)
    assert exact_bits(np.array([0x555]), np.array([False]), np.array([False]), np.array([1]),
                      np.zeros((1, 8), np.uint8)).tolist() == [expected]


def test_frame_length_formulas() -> None:
    assert unstuffed_bits(False, 8) == 111 and unstuffed_bits(True, 8) == 131
    assert worst_case_bits(False, 8) == 111 + (34 + 64 - 1) // 4 == 135
    assert worst_case_bits(True, 0) == 67 + (54 - 1) // 4


frames = st.tuples(
    st.booleans(), st.integers(0, (1 << 29) - 1), st.booleans(), st.integers(0, 8),
    st.binary(min_size=8, max_size=8) | st.sampled_from([b"\x00" * 8, b"\xff" * 8, b"\x0f" * 8, b"\xf0" * 8]),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(frames, min_size=1, max_size=40))
def test_vectorised_lengths_equal_a_literal_transmitter(batch: list[tuple[bool, int, bool, int, bytes]]) -> None:
    extended = np.array([frame[0] for frame in batch])
    frame_id = np.array([frame[1] if frame[0] else frame[1] & 0x7FF for frame in batch])
    remote = np.array([frame[2] for frame in batch])
    dlc = np.array([frame[3] for frame in batch])
    data = np.frombuffer(b"".join(frame[4] for frame in batch), np.uint8).reshape(-1, 8).copy()
    data[np.arange(8) >= np.where(remote, 0, dlc)[:, None]] = 0
    got = exact_bits(frame_id, extended, remote, dlc, data)
    for row, (is_extended, _, is_remote, code, payload) in enumerate(batch):
        size = 0 if is_remote else code
        bits = frame_bits(int(frame_id[row]), is_extended, is_remote, code, payload[:size]).tolist()
        header = 39 if is_extended else 19
        assert crc_by_division(bits[:-15]) == int("".join(map(str, bits[-15:])), 2)
        assert len(bits) == header + 8 * size + 15
        assert got[row] == literal_stuffed_length(bits) + 13
        assert unstuffed_bits(is_extended, size) <= got[row] <= worst_case_bits(is_extended, size)
