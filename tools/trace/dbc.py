"""The DBC as the trace tools see it: any DBC, its E2E and cycle times where it has them.

:func:`can_io.codec.load_codec` (the ECU's raw codec) takes only DBCs whose every message
carries the ladder's E2E pair (CRC-8 and alive counter) and a ``GenMsgCycleTime``. A trace
may come from any bus: :func:`load_trace_codec` returns that codec when the DBC fits it,
else a :class:`TraceCodec` holding the ECU codec of each message that fits and a
:class:`PlainMessage` (no E2E; cycle time where the DBC gives one) of every other. Bus
statistics (timing, load, unknown IDs) work on both; E2E figures are null for plain
messages, jitter and gaps for messages without a cycle time.
"""
from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass

from cantools.database.can import Message

from can_io.codec import SIMULATION_NODE, Codec, MessageCodec, load_codec
from can_io.dbc import load_database
from can_io.errors import DbcError

US_PER_MS = 1000


@dataclass(frozen=True, eq=False)
class PlainMessage:
    """A DBC message without the ladder's E2E pair: the fields of :class:`MessageCodec` the trace
    tools read, with ``e2e`` and ``counter_name`` None and ``cycle_time_us`` None without a cycle time.
    ``signal_names``: the integer signals (float and multiplexed signals are not decoded)."""

    message: Message
    name: str
    frame_id: int
    is_extended_frame: bool
    length: int
    cycle_time_us: int | None
    signal_names: tuple[str, ...]
    e2e: None = None
    counter_name: None = None

    @classmethod
    def of(cls, message: Message) -> PlainMessage:
        cycle_ms = message.cycle_time
        decodable = tuple(signal.name for signal in message.signals
                          if not signal.is_float and not signal.is_multiplexer and signal.multiplexer_ids is None)
        return cls(message, message.name, message.frame_id, message.is_extended_frame, message.length,
                   int(cycle_ms * US_PER_MS) if cycle_ms else None, decodable)


TraceMessage = MessageCodec | PlainMessage


class TraceCodec:
    """The messages of a DBC that :func:`load_codec` refuses: iteration, ``simulation`` and
    ``baudrate`` as :class:`can_io.codec.Codec` has them."""

    def __init__(self, messages: tuple[TraceMessage, ...], simulation: dict[str, int], baudrate: int | None) -> None:
        self.messages, self.simulation, self.baudrate = messages, simulation, baudrate

    def __iter__(self) -> Iterator[TraceMessage]:
        return iter(self.messages)


def load_trace_codec(path: str | os.PathLike[str] | None = None) -> Codec | TraceCodec:
    """The ECU's codec of the DBC at ``path`` (default ``dbc/ladder.dbc``) when every message fits
    it, else a :class:`TraceCodec`; DbcError for a file that is no readable DBC."""
    try:
        return load_codec(path)
    except DbcError:
        database = load_database(path)  # a file that is no readable DBC: refused with its own error
    simulated = {m.name: m.frame_id for m in database.messages if list(m.senders) == [SIMULATION_NODE]}
    messages = tuple(_message(m) for m in database.messages if m.name not in simulated)
    return TraceCodec(messages, simulated, database.buses[0].baudrate if database.buses else None)


def _message(message: Message) -> TraceMessage:
    """The ECU codec of ``message`` when it has the ladder's E2E pair and cycle time, else a plain one."""
    try:
        return MessageCodec(message)
    except DbcError:
        return PlainMessage.of(message)


def has_e2e(codec: Codec | TraceCodec) -> bool:
    """Whether any message of ``codec`` carries the E2E pair (CRC-8, alive counter)."""
    return any(message.e2e is not None for message in codec)
