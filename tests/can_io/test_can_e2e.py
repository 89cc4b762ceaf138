"""CRC-8 SAE J1850, the E2E frame CRC, and the alive-counter sequence check."""
from __future__ import annotations

import crccheck.crc
import pytest
from hypothesis import given
from hypothesis import strategies as st

from can_io.e2e import E2EConfig, E2EStatus, check_counter, crc8_sae_j1850


def bitwise_crc8(data: bytes, polynomial: int = 0x1D, initial: int = 0xFF, final_xor: int = 0xFF) -> int:
    """Textbook MSB-first CRC, one bit at a time: an independent reference."""
    register = initial
    for byte in data:
        for bit in range(7, -1, -1):
            feedback = ((register >> 7) ^ (byte >> bit)) & 1
            register = ((register << 1) & 0xFF) ^ (polynomial if feedback else 0)
    return register ^ final_xor


def test_crc8_sae_j1850_check_value() -> None:
    assert crc8_sae_j1850(b"123456789") == 0x4B
    assert crc8_sae_j1850(b"") == 0x00  # init 0xFF, nothing fed, xor 0xFF


@given(st.binary(max_size=64))
def test_crc8_matches_two_independent_implementations(data: bytes) -> None:
    assert crc8_sae_j1850(data) == bitwise_crc8(data) == crccheck.crc.Crc8SaeJ1850.calc(data)


@given(st.integers(0, 0xFFFF), st.integers(1, 8).flatmap(lambda n: st.tuples(st.binary(min_size=n, max_size=n),
                                                                             st.integers(0, n - 1))))
def test_frame_crc_covers_data_id_low_high_then_the_other_bytes(data_id: int, frame: tuple[bytes, int]) -> None:
    data, crc_byte = frame
    config = E2EConfig(data_id, len(data), crc_byte)
    stream = data_id.to_bytes(2, "little") + data[:crc_byte] + data[crc_byte + 1:]
    assert config.crc(data) == bitwise_crc8(stream)


def test_frame_crc_vector() -> None:
    # HandLever (Data ID 0x0204): counter 3, deadman pressed, position +0.5 (raw 500 = 0x01F4)
    config = E2EConfig(0x0204, 4, 0)
    payload = bytes([0x00, 0x13, 0xF4, 0x01])
    assert config.crc(payload) == bitwise_crc8(bytes([0x04, 0x02, 0x13, 0xF4, 0x01])) == 0xC4
    assert config.check(bytes([config.crc(payload)]) + payload[1:]) is E2EStatus.OK


def test_every_single_bit_error_is_detected() -> None:
    config = E2EConfig(0x0101, 8, 0)
    body = bytes(range(1, 8))
    frame = bytes([config.crc(bytes(1) + body)]) + body
    assert config.check(frame) is E2EStatus.OK
    as_int = int.from_bytes(frame, "little")
    for bit in range(64):
        corrupted = (as_int ^ (1 << bit)).to_bytes(8, "little")
        assert config.check(corrupted) is E2EStatus.CRC, bit


def test_wrong_length_is_a_dlc_error() -> None:
    config = E2EConfig(0x0101, 8, 0)
    assert config.check(bytes(7)) is E2EStatus.DLC
    assert config.check(bytes(9)) is E2EStatus.DLC


def test_data_id_must_be_16_bit() -> None:
    with pytest.raises(ValueError, match="Data ID"):
        E2EConfig(0x10000, 8, 0)
    with pytest.raises(ValueError, match="CRC byte"):
        E2EConfig(1, 4, 4)


@pytest.mark.parametrize(
    ("previous", "received", "status", "jump"),
    [
        (None, 9, E2EStatus.OK, 1),
        (4, 5, E2EStatus.OK, 1),
        (15, 0, E2EStatus.OK, 1),
        (7, 7, E2EStatus.REPEATED, 0),
        (4, 6, E2EStatus.SKIPPED, 2),
        (14, 2, E2EStatus.SKIPPED, 4),
        (5, 4, E2EStatus.SKIPPED, 15),
    ],
)
def test_counter_sequence(previous: int | None, received: int, status: E2EStatus, jump: int) -> None:
    assert check_counter(previous, received) == (status, jump)


def test_accepted_flags() -> None:
    assert E2EStatus.OK.accepted and E2EStatus.SKIPPED.accepted
    for rejected in (E2EStatus.DLC, E2EStatus.CRC, E2EStatus.REPEATED):
        assert not rejected.accepted
