"""Decoding blocks of frames into per-signal numpy columns, one message at a time.

Every signal is a (shift, mask, sign bit) triple on the payload read as one
little-endian (Motorola signals: big-endian) 64-bit word, the same layout as
:mod:`can_io.codec`; the E2E CRC-8 runs as one table look-up per payload byte over
all frames of a message at once. Values are the raw integers the firmware sees;
physical values are ``raw * factor + offset`` with the DBC's factor and offset.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from can_io.e2e import CRC8_FINAL_XOR, CRC8_TABLE
from tools.trace.dbc import SignalLayout, TraceCodec, TraceMessage, as_trace_codec
from tools.trace.frames import CLASSIC_DATA_BYTES, FrameBlock

if TYPE_CHECKING:
    from can_io.codec import Codec

_CRC8_TABLE = np.array(CRC8_TABLE, np.uint8)
_EXTENDED_KEY = 1 << 32
UNKNOWN = -1
#: a CAN FD frame with the identifier of a classic DBC message: not that message (docs/can.md)
FD_NOT_DATA = -2
#: a classic data frame of a simulation-only message (the lock-step protocol, node HILSIM): known, never data
SIMULATION = -3


@dataclass(frozen=True)
class BitField:
    """Where a signal sits in the payload word: ``(word >> shift) & mask``, sign-extended."""

    shift: int
    mask: int
    sign_bit: int
    big_endian: bool

    @classmethod
    def of(cls, signal: SignalLayout, length_bytes: int) -> BitField:
        """The field of a signal in a ``length_bytes`` payload."""
        if signal.byte_order == "big_endian":
            msb_from_top = (signal.start // 8) * 8 + 7 - signal.start % 8
            shift = 8 * length_bytes - msb_from_top - signal.length
        else:
            shift = signal.start
        sign_bit = 1 << (signal.length - 1) if signal.is_signed else 0
        return cls(shift, (1 << signal.length) - 1, sign_bit, signal.byte_order == "big_endian")

    def extract(self, little: np.ndarray, big: np.ndarray | None) -> np.ndarray:
        """int64 raw values from the uint64 payload words."""
        word = big if self.big_endian else little
        raw = ((word >> np.uint64(self.shift)) & np.uint64(self.mask)).astype(np.int64)
        return (raw ^ self.sign_bit) - self.sign_bit if self.sign_bit else raw


@dataclass(eq=False)
class MessageSlice:
    """The frames of one message in one block.

    ``time_us`` (int64) of every data frame with the message's ID, ``length_ok`` for
    each; for the frames of the right length only: ``timestamp`` (float64 s),
    ``crc_ok``, alive ``counter`` and ``raw`` columns (int64) by signal name, and
    ``rows``, their positions in the block (int64, ascending).
    ``remote`` counts remote frames with the ID.
    """

    time_us: np.ndarray
    length_ok: np.ndarray
    timestamp: np.ndarray
    crc_ok: np.ndarray
    counter: np.ndarray
    raw: dict[str, np.ndarray]
    remote: int
    rows: np.ndarray


class MessageDecoder:
    """Vectorised E2E check and raw decoding of one DBC message (a message without E2E, ``codec.e2e``
    None: every frame passes, counter 0)."""

    def __init__(self, codec: TraceMessage) -> None:
        self.codec = codec
        self.length = codec.length
        signals = codec.signals
        self.fields = {name: BitField.of(signals[name], self.length) for name in codec.signal_names}
        self.counter = BitField.of(signals[codec.counter_name], self.length) if codec.counter_name else None
        self.scaling = {name: (float(signals[name].scale), float(signals[name].offset)) for name in codec.signal_names}
        self.units = {name: signals[name].unit or "" for name in codec.signal_names}
        self._needs_big = any(f.big_endian for f in (*self.fields.values(), *([self.counter] if self.counter else [])))

    def decode(self, data: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """(crc_ok, counter, raw columns) of payloads ``data`` (rows, >= 8 bytes, zero beyond the length)."""
        little = np.ascontiguousarray(data[:, :CLASSIC_DATA_BYTES]).view("<u8")[:, 0]
        big = (little.byteswap() >> np.uint64(8 * (CLASSIC_DATA_BYTES - self.length))) if self._needs_big else None
        raw = {name: bit_field.extract(little, big) for name, bit_field in self.fields.items()}
        e2e = self.codec.e2e
        if e2e is None or self.counter is None:
            return np.ones(len(data), bool), np.zeros(len(data), np.int64), raw
        register = np.full(len(data), e2e.start_register, np.uint8)
        for index in e2e.protected_bytes:
            register = _CRC8_TABLE[register ^ data[:, index]]
        crc_ok = (register ^ CRC8_FINAL_XOR) == data[:, e2e.crc_byte]
        return crc_ok, self.counter.extract(little, big), raw

    def physical(self, name: str, raw: np.ndarray) -> np.ndarray:
        """float64 physical values of signal ``name`` (DBC factor and offset)."""
        factor, offset = self.scaling[name]
        return raw * factor + offset


class TraceDecoder:
    """Splits blocks by message and decodes each message's frames."""

    def __init__(self, codec: Codec | TraceCodec) -> None:
        codec = as_trace_codec(codec)
        self.messages = tuple(MessageDecoder(message) for message in codec)
        keys = np.array([_key(m.frame_id, m.is_extended_frame) for m in codec], np.int64)
        self._order = np.argsort(keys)
        self._sorted_keys = keys[self._order]
        self._sorted_fd = np.array([m.is_fd for m in codec], bool)[self._order]
        self._simulation_ids = np.array(sorted(codec.simulation.values()), np.int64)

    def message_index(self, block: FrameBlock) -> np.ndarray:
        """Index into ``messages`` of every frame, :data:`UNKNOWN` for other IDs (the 29-bit
        frame 0x00000110 is not the 11-bit message 0x110) and error frames,
        :data:`FD_NOT_DATA` for a CAN FD frame with the ID of a classic message,
        :data:`SIMULATION` for a classic data frame of a simulation-only message."""
        keys = _key(block.arbitration_id.astype(np.int64), block.is_extended)
        position = np.minimum(np.searchsorted(self._sorted_keys, keys), len(self._sorted_keys) - 1)
        known = (self._sorted_keys[position] == keys) & ~block.is_error
        index = np.where(known, self._order[position], UNKNOWN)
        index = np.where(known & block.is_fd & ~self._sorted_fd[position], FD_NOT_DATA, index)
        simulated = np.isin(keys, self._simulation_ids) & ~block.is_error & ~block.is_fd & ~block.is_remote
        return np.where(simulated, SIMULATION, index)

    def split(self, block: FrameBlock, index: np.ndarray) -> list[MessageSlice | None]:
        """The slice of every message in ``block`` (None where it has no frame)."""
        slices: list[MessageSlice | None] = []
        for number, decoder in enumerate(self.messages):
            rows = np.flatnonzero(index == number)
            if not len(rows):
                slices.append(None)
                continue
            remote = block.is_remote[rows]
            rows = rows[~remote]
            length_ok = block.dlc[rows] == decoder.length
            good = rows[length_ok]
            crc_ok, counter, raw = decoder.decode(block.data[good])
            slices.append(MessageSlice(block.time_us[rows], length_ok, block.timestamp[good], crc_ok, counter, raw,
                                       int(remote.sum()), good))
        return slices


def _key(frame_id: np.ndarray | int, extended: np.ndarray | bool) -> np.ndarray | int:
    return frame_id + _EXTENDED_KEY * extended


@dataclass(eq=False)
class DecodedMessage:
    """Columns of one message over a whole trace: frames of the right length, in time order.

    ``timestamp`` float64 s; ``crc_ok`` bool (select ``crc_ok`` rows for trusted
    values); ``counter`` int64 alive counter; ``raw`` int64 and ``physical`` float64
    columns by signal name; ``units`` by signal name.
    """

    name: str
    frame_id: int
    timestamp: np.ndarray
    crc_ok: np.ndarray
    counter: np.ndarray
    raw: dict[str, np.ndarray]
    physical: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)


class ColumnCollector:
    """Gathers the slices of every message block after block into :class:`DecodedMessage` columns."""

    def __init__(self, decoder: TraceDecoder) -> None:
        self.decoder = decoder
        self._parts: list[list[MessageSlice]] = [[] for _ in decoder.messages]

    def add(self, slices: list[MessageSlice | None]) -> None:
        for parts, piece in zip(self._parts, slices):
            if piece is not None and len(piece.timestamp):
                parts.append(piece)

    def columns(self) -> dict[str, DecodedMessage]:
        """Every DBC message by name (empty columns for messages not in the trace)."""
        result = {}
        for decoder, parts in zip(self.decoder.messages, self._parts):
            raw = {name: _joined([p.raw[name] for p in parts], np.int64) for name in decoder.fields}
            result[decoder.codec.name] = DecodedMessage(
                name=decoder.codec.name,
                frame_id=decoder.codec.frame_id,
                timestamp=_joined([p.timestamp for p in parts], np.float64),
                crc_ok=_joined([p.crc_ok for p in parts], bool),
                counter=_joined([p.counter for p in parts], np.int64),
                raw=raw,
                physical={name: decoder.physical(name, values) for name, values in raw.items()},
                units=dict(decoder.units),
            )
        return result


def _joined(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype)
