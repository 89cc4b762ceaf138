"""CAN frames as the nodes exchange them, and how long one occupies the bus.

A :class:`Frame` is identifier + payload (classical CAN, data frames). The nodes and
the lock-step scheduler pass frames around in memory; the bus transports turn them
into ``can.Message`` (:class:`can_io.bus.FrameMessage`) only at the bus boundary.

Frame lengths on the wire (ISO 11898-1, classical frames). In transmission order a
frame is SOF (0), identifier (11 bits; extended: 11 bits, SRR 1, IDE 1, 18 bits), RTR,
IDE 0 and r0 (extended: r1, r0), DLC (4 bits), data (8 bits a byte, MSB first), the
CRC-15 sequence, then CRC delimiter, ACK slot and delimiter, 7 EOF and 3 intermission
bits. From SOF to the end of the CRC the transmitter inserts a complementary stuff bit
after every 5 equal bits (the stuff bit counts towards the next run); the 13 bits after
the CRC are never stuffed. Unstuffed a frame is 47 + 8 n bits (extended 67 + 8 n); the
worst case adds (34 + 8 n - 1) // 4 stuff bits (extended (54 + 8 n - 1) // 4).

This module is the one implementation of CRC-15 and bit stuffing in the project: the
bus model (:class:`BitTiming`, one frame at a time) and the trace statistics
(:func:`exact_frame_bits`, numpy arrays of frames) run the same table-driven
computation, checked against the bit-by-bit references :func:`frame_bits`,
:func:`crc15_bits` and :func:`stuff_bit_count`.
"""
from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Final, NamedTuple, TypeAlias

import can
import numpy as np

from can_io.bus import FrameMessage
from can_io.defaults import STUFFING_CHOICES, Stuffing

#: bits after the CRC that are never stuffed: CRC delimiter, ACK slot and delimiter, EOF (7), IFS (3)
UNSTUFFED_TAIL_BITS: Final = 13
CRC15_POLYNOMIAL: Final = 0x4599  # x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1
CRC15_BITS: Final = 15
STUFF_RUN: Final = 5

_Count: TypeAlias = Any  # an int, or a numpy array of one value per frame


class Frame(NamedTuple):
    """One classical CAN data frame: 11-bit (or 29-bit when ``extended``) id and 0..8 data bytes."""

    frame_id: int
    data: bytes
    extended: bool = False

    def to_message(self, t_s: float = 0.0, channel: str | None = None) -> can.Message:
        """The python-can message of this frame, time-stamped ``t_s`` (s)."""
        return FrameMessage(timestamp=t_s, arbitration_id=self.frame_id, data=self.data,
                            is_extended_id=self.extended, channel=channel)

    @classmethod
    def from_message(cls, message: can.Message) -> Frame:
        return cls(message.arbitration_id, bytes(message.data), message.is_extended_id)


_new_tuple = tuple.__new__


def base_frame(frame_id: int, data: bytes) -> Frame:
    """``Frame(frame_id, data)``, without the NamedTuple's ``__new__`` (a Python function: a
    third of a microsecond, even called from compiled code)."""
    return _new_tuple(Frame, (frame_id, data, False))


# -- lengths without stuffing, and the worst case (ints or numpy arrays) -------------------------
def stuffed_region_bits(extended: _Count, data_bytes: _Count) -> _Count:
    """Bits from SOF to the end of the CRC: 34 + 8 n (extended 54 + 8 n)."""
    return 34 + 20 * extended + 8 * data_bytes


def unstuffed_bits(extended: _Count, data_bytes: _Count) -> _Count:
    """Frame length without stuff bits, intermission included: 47 + 8 n (extended 67 + 8 n)."""
    return stuffed_region_bits(extended, data_bytes) + UNSTUFFED_TAIL_BITS


def worst_case_bits(extended: _Count, data_bytes: _Count) -> _Count:
    """Frame length with the most stuff bits any content can cause."""
    region = stuffed_region_bits(extended, data_bytes)
    return region + UNSTUFFED_TAIL_BITS + (region - 1) // 4


# -- bit-by-bit references (ints, or numpy arrays of frames of one ID format) --------------------
def header_bits(frame_id: _Count, extended: bool, dlc: _Count, remote: _Count = False) -> list[_Count]:
    """Bits from SOF to the DLC (inclusive), in transmission order (dominant = 0); for
    arrays of frames (all base or all extended), one array per bit."""
    def field(value: _Count, width: int) -> list[_Count]:
        return [(value >> (width - 1 - i)) & 1 for i in range(width)]

    rtr = 1 * remote
    if extended:
        return [0, *field(frame_id >> 18, 11), 1, 1, *field(frame_id & 0x3FFFF, 18), rtr, 0, 0, *field(dlc, 4)]
    return [0, *field(frame_id, 11), rtr, 0, 0, *field(dlc, 4)]


def _crc15_step(register: _Count, bit: _Count) -> _Count:
    """CRC-15 register after one more bit."""
    return ((register << 1) & 0x7FFF) ^ ((bit ^ (register >> 14)) * CRC15_POLYNOMIAL)


def crc15_bits(bits: Iterable[_Count], register: int = 0) -> int:
    """CAN CRC-15 (polynomial 0x4599) of a sequence of bits (ints or numpy integers), from
    ``register`` (0 for CAN)."""
    for bit in bits:
        register = _crc15_step(register, int(bit))
    return register


def stuff_bit_count(bits: Sequence[int]) -> int:
    """Stuff bits a transmitter inserts into ``bits``: one after every 5 equal bits,
    the stuff bit (complement) starting the next run. Bit-by-bit reference."""
    count, last, run = 0, -1, 0
    for bit in bits:
        if bit == last:
            run += 1
        else:
            last, run = bit, 1
        if run == STUFF_RUN:
            count += 1
            last, run = 1 - bit, 1
    return count


def frame_bits(frame_id: int, extended: bool, remote: bool, dlc: int, data: bytes) -> list[int]:
    """The stuffed region of a frame before stuffing, SOF .. end of CRC (bit-by-bit
    reference); a remote frame sends its DLC code but no data."""
    bits = header_bits(frame_id, extended, dlc, remote)
    bits += [(byte >> (7 - i)) & 1 for byte in (b"" if remote else data) for i in range(8)]
    return bits + [(crc15_bits(bits) >> (14 - i)) & 1 for i in range(CRC15_BITS)]


# -- table-driven exact stuffing: state = last bit * 8 + run length (1..4) ------------------------
def _stuff_step(state: int, bit: int) -> tuple[int, int]:
    """(stuff bits inserted, new state) after one bit."""
    last, run = state >> 3, state & 7
    run = run + 1 if bit == last else 1
    if run == STUFF_RUN:
        return 1, (1 - bit) * 8 + 1
    return 0, bit * 8 + run


def _stuff_tables(width: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(stuff bits, new state) after the ``width`` bits of ``value`` (MSB first), both
    flat tables indexed ``state << width | value``."""
    counts, states = [], []
    for state in range(16):
        for value in range(1 << width):
            count, current = 0, state
            for i in range(width - 1, -1, -1):
                inserted, current = _stuff_step(current, (value >> i) & 1)
                count += inserted
            counts.append(count)
            states.append(current)
    return tuple(counts), tuple(states)


def _stuff_steps(width: int) -> tuple[int, ...]:
    """Stuff steps of ``width`` bits: ``stuff bits << 16 | new state << 8``, indexed
    ``state << width | value``. A frame sums at most 10 steps; their state bits (at most
    15 << 8 each) never carry into bit 16, so the sum's bits 16 and up count the stuff bits."""
    return tuple(count << 16 | state << 8 for count, state in zip(*_stuff_tables(width)))


def _crc_by_position(crc: Sequence[int]) -> tuple[tuple[tuple[int, ...], ...], ...]:
    """Per data length n, the CRC-15 part of each data byte: ``[n][i][byte]`` is the
    register after byte ``byte`` at position i of n bytes, all other bits 0, from
    register 0. The CRC is linear with initial value 0, so a frame's register is the XOR
    of its header's part (the header's register after n zero bytes) and these parts."""
    after = [tuple(crc)]  # after[j][byte]: the byte followed by j zero bytes
    for _ in range(7):
        after.append(tuple(((r << 8) & 0x7FFF) ^ crc[r >> 7] for r in after[-1]))
    return tuple(tuple(after[n - 1 - i] for i in range(n)) for n in range(9))


class _Tables(NamedTuple):
    """CRC-15 register after 8 more bits (``crc[(r >> 7) ^ byte]``), the CRC parts of the
    data bytes by position (:func:`_crc_by_position`), the stuff tables of one bit
    (:func:`_stuff_tables`) and the stuff steps of 7 and 8 bits (:func:`_stuff_steps`)."""

    crc: Any
    crc_at: Sequence[Sequence[Any]]
    count1: Any
    state1: Any
    step7: Any
    step8: Any


_CRC_TABLE = tuple(crc15_bits([0] * 8, byte << 7) for byte in range(256))
_CRC_AT: Final = _crc_by_position(_CRC_TABLE)
_STEP7: Final = _stuff_steps(7)
_STEP8: Final = _stuff_steps(8)
_TABLES = _Tables(_CRC_TABLE, _CRC_AT, *_stuff_tables(1), _STEP7, _STEP8)
_ARRAY_TABLES = _Tables(np.array(_TABLES.crc, np.int64),
                        tuple(tuple(np.array(table, np.int64) for table in tables) for tables in _TABLES.crc_at),
                        *[np.array(table, np.int64) for table in _TABLES[2:]])

# The functions below run on ints (one frame, tuple tables) and on numpy arrays (frames of
# one ID format and data length, array tables) alike.


def _data_start(header: Sequence[_Count], data_bytes: int, tables: _Tables) -> tuple[_Count, _Count, _Count]:
    """State after the header bits SOF .. DLC for ``data_bytes`` data bytes: (the header's
    CRC part, i.e. its register after ``data_bytes`` zero bytes; stuff state << 8; stuff bits)."""
    crc: _Count = 0  # after SOF (dominant): CRC register 0, last bit 0, run 1
    state: _Count = 1
    count: _Count = 0
    count1, state1 = tables.count1, tables.state1
    for bit in header[1:]:
        crc = _crc15_step(crc, bit)
        index = (state << 1) | bit
        count = count + count1[index]
        state = state1[index]
    for _ in range(data_bytes):
        crc = ((crc << 8) & 0x7FFF) ^ tables.crc[crc >> 7]
    return crc, state << 8, count


def _stuff_bits(start: tuple[_Count, _Count, _Count], data: _Count, tables: _Tables) -> _Count:
    """Stuff bits of frames from :func:`_data_start`: the data bytes (bytes, or an array of
    byte columns), then the 15 CRC bits (the numpy path; one frame: :func:`_exact_bits`)."""
    crc, step, count = start
    step8 = tables.step8
    steps: _Count = 0
    for part, byte in zip(tables.crc_at[len(data)], data):
        crc = crc ^ part[byte]
        step = step8[(step & 0xF00) | byte]
        steps += step
    step = tables.step7[((step & 0xF00) >> 1) | (crc >> 8)]
    steps += step + step8[(step & 0xF00) | (crc & 0xFF)]
    return count + (steps >> 16)


@functools.lru_cache(maxsize=4096)
def _data_frame_start(frame_id: int, extended: bool, dlc: int) -> tuple[int, int, int]:
    """:func:`_data_start` of a data frame, with the frame's unstuffed length added to the
    stuff bits: the frame's exact length is then ``_stuff_bits`` of its data (:func:`_exact_bits`)."""
    crc, step, count = _data_start(header_bits(frame_id, extended, dlc), dlc, _TABLES)
    return crc, step, unstuffed_bits(extended, dlc) + count


@functools.lru_cache(maxsize=4096)
def _header_start(frame_id: int, extended: bool, dlc: int, remote: int, data_bytes: int) -> tuple[int, int, int]:
    """:func:`_data_start` of one frame header (on int tables), for :func:`exact_frame_bits`."""
    return _data_start(header_bits(frame_id, extended, dlc, remote), data_bytes, _TABLES)


def _exact_bits(frame: Frame) -> int:
    """Exact length of ``frame`` on the wire (bits, intermission included): :func:`_stuff_bits`
    for one frame, on int-typed tables (the bus model's per-frame path: compiled, it is C
    arithmetic; the generic function serves the numpy path)."""
    frame_id, data, extended = frame
    size = len(data)
    crc, step, count = _data_frame_start(frame_id, extended, size)
    parts = _CRC_AT[size]
    steps = 0
    for i in range(size):
        byte = data[i]
        crc ^= parts[i][byte]
        step = _STEP8[(step & 0xF00) | byte]
        steps += step
    step = _STEP7[((step & 0xF00) >> 1) | (crc >> 8)]
    steps += step + _STEP8[(step & 0xF00) | (crc & 0xFF)]
    return count + (steps >> 16)


def exact_stuff_bits(frame: Frame) -> int:
    """Stuff bits of ``frame`` (equals ``stuff_bit_count(frame_bits(...))``)."""
    return _exact_bits(frame) - unstuffed_bits(frame.extended, len(frame.data))


def exact_frame_bits(frame_id: np.ndarray, extended: np.ndarray, remote: np.ndarray, dlc: np.ndarray,
                     data: np.ndarray) -> np.ndarray:
    """Exact length on the wire (bits, intermission included) of classical frames, as an
    int64 array. ``data`` (frames x at least 8 bytes) holds the payloads; a remote frame
    sends its DLC code (0..8) but no data. Frames are grouped by ID format and data
    length and each group runs through the tables at once; the header's state is computed
    once per distinct (ID, DLC, RTR) (remembered)."""
    frame_id, dlc = np.asarray(frame_id, np.int64), np.asarray(dlc, np.int64)
    extended, remote = np.asarray(extended, bool), np.asarray(remote, bool)
    data_bytes = np.where(remote, 0, dlc)
    lengths = np.zeros(len(frame_id), np.int64)
    for is_extended in (False, True):
        chosen = extended == is_extended
        for size in np.unique(data_bytes[chosen]).tolist():
            rows = np.flatnonzero(chosen & (data_bytes == size))
            headers, inverse = np.unique((frame_id[rows] << 5) | (dlc[rows] << 1) | remote[rows], return_inverse=True)
            starts = np.array([_header_start(key >> 5, is_extended, (key >> 1) & 0xF, key & 1, size)
                               for key in headers.tolist()], np.int64).T
            start = (starts[0][inverse.ravel()], starts[1][inverse.ravel()], starts[2][inverse.ravel()])
            payload = np.asarray(data[rows, :size], np.int64).T
            lengths[rows] = unstuffed_bits(is_extended, size) + _stuff_bits(start, payload, _ARRAY_TABLES)
    return lengths


@dataclass(frozen=True)
class BitTiming:
    """Frame durations on a classical CAN bus: ``bitrate`` (bit/s), ``stuffing``
    (``exact`` | ``worst`` | ``none``). Durations are rounded up to whole microseconds."""

    bitrate: int = 500_000
    stuffing: Stuffing = "exact"

    def __post_init__(self) -> None:
        if not (isinstance(self.bitrate, int) and 10_000 <= self.bitrate <= 1_000_000):
            raise ValueError(f"bit rate {self.bitrate!r} bit/s: classical CAN runs at 10 000 .. 1 000 000 bit/s")
        if self.stuffing not in STUFFING_CHOICES:
            raise ValueError(f"stuffing {self.stuffing!r}: choose one of {', '.join(STUFFING_CHOICES)}")

    def frame_bits(self, frame: Frame) -> int:
        """Bits ``frame`` occupies the bus, interframe space and stuff bits included."""
        if self.stuffing == "exact":
            return _exact_bits(frame)
        if self.stuffing == "worst":
            return worst_case_bits(frame.extended, len(frame.data))
        return unstuffed_bits(frame.extended, len(frame.data))

    def duration_us(self, frame: Frame) -> int:
        """Time on the bus from the start of ``frame`` until the next frame may start (us)."""
        return -(-self.frame_bits(frame) * 1_000_000 // self.bitrate)
