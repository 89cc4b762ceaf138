"""The DBC as the trace tools see it: any DBC, its E2E and cycle times where it has them, as plain data.

:func:`can_io.codec.load_codec` (the ECU's raw codec) takes only DBCs whose every message
carries the ladder's E2E pair (CRC-8 and alive counter) and a ``GenMsgCycleTime``. A trace
may come from any bus: :func:`load_trace_codec` returns a :class:`TraceCodec` of every message
of any DBC, a :class:`TraceMessage` each: the E2E layout and alive counter of a message that
fits the ECU codec, none for another (``e2e`` None; its cycle time where the DBC gives one).
Bus statistics (timing, load, unknown IDs) work on both; E2E figures are null for plain
messages, jitter and gaps for messages without a cycle time.

A :class:`TraceCodec` is plain data (no cantools object): :func:`load_trace_codec` keeps it as
JSON in the user cache folder (``platformdirs.user_cache_dir("ladder-ecu")/trace-dbc``, e.g.
``~/.cache/ladder-ecu/trace-dbc``), keyed by the DBC file's SHA-256 and that of the code that reads
it (:data:`CACHE_SOURCES`: a new project version that changes it invalidates the cache), so
that a trace tool run against a DBC it has seen before imports neither cantools nor the ECU
codec (0.1-0.2 s of start-up). A cache file that cannot be read or written is ignored: the DBC
is then parsed as before, and a DBC that cantools refuses is never cached.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can_io
from can_io.dbc import resolve_dbc_path
from can_io.e2e import E2EConfig
from can_io.errors import DbcError
from tools.cache import cache_folder

if TYPE_CHECKING:
    from cantools.database.can import Message, Signal

    from can_io.codec import Codec, MessageCodec

US_PER_MS = 1000
#: the layout of the cache files; a file of another format is parsed again
CACHE_FORMAT = 1
CACHE_FOLDER = "trace-dbc"
#: the code that makes a :class:`TraceCodec` from a DBC: a cache file made by other code is parsed again
CACHE_SOURCES = (Path(__file__), Path(can_io.__file__).with_name("codec.py"))


@dataclass(frozen=True)
class SignalLayout:
    """Where a signal sits and how it scales, the fields of a cantools ``Signal`` the trace tools read."""

    name: str
    start: int
    length: int
    byte_order: str
    is_signed: bool
    scale: float
    offset: float
    unit: str

    @classmethod
    def of(cls, signal: Signal) -> SignalLayout:
        return cls(signal.name, signal.start, signal.length, signal.byte_order, bool(signal.is_signed),
                   float(signal.scale), float(signal.offset), signal.unit or "")


@dataclass(frozen=True, eq=False)
class TraceMessage:
    """One DBC message as the trace tools read it: the fields of :class:`can_io.codec.MessageCodec`
    they use. ``e2e`` and ``counter_name`` are None for a message without the ladder's E2E pair,
    ``cycle_time_us`` None without a cycle time; ``signal_names`` are the decoded signals (E2E pair
    excluded; of a plain message the integer signals: float and multiplexed signals are not decoded);
    ``signals`` the layout of these and of the alive counter, by name."""

    name: str
    frame_id: int
    is_extended_frame: bool
    is_fd: bool
    length: int
    cycle_time_us: int | None
    signal_names: tuple[str, ...]
    signals: dict[str, SignalLayout]
    e2e: E2EConfig | None = None
    counter_name: str | None = None

    @classmethod
    def of(cls, message: Message) -> TraceMessage:
        """The message with its E2E pair when it fits the ECU codec, else a plain one."""
        from can_io.codec import MessageCodec

        try:
            codec = MessageCodec(message)
        except DbcError:
            names = tuple(signal.name for signal in message.signals
                          if not signal.is_float and not signal.is_multiplexer and signal.multiplexer_ids is None)
            return cls._of(message, names, None, int(message.cycle_time * US_PER_MS) if message.cycle_time else None,
                           None)
        return cls.of_codec(codec)

    @classmethod
    def of_codec(cls, codec: MessageCodec) -> TraceMessage:
        """The message of an ECU codec."""
        return cls._of(codec.message, codec.signal_names, codec.counter_name, codec.cycle_time_us, codec.e2e)

    @classmethod
    def _of(cls, message: Message, names: tuple[str, ...], counter: str | None, cycle_us: int | None,
            e2e: E2EConfig | None) -> TraceMessage:
        signals = {signal.name: SignalLayout.of(signal) for signal in message.signals
                   if signal.name in names or signal.name == counter}
        return cls(message.name, message.frame_id, message.is_extended_frame, bool(message.is_fd), message.length,
                   cycle_us, names, signals, e2e, counter)

    def to_json(self) -> dict[str, Any]:
        document = {name: getattr(self, name) for name in self.__dataclass_fields__}
        document["signals"] = [asdict(signal) for signal in self.signals.values()]
        document["e2e"] = None if self.e2e is None else [self.e2e.data_id, self.e2e.length, self.e2e.crc_byte]
        return document

    @classmethod
    def from_json(cls, document: dict[str, Any]) -> TraceMessage:
        signals = {signal["name"]: SignalLayout(**signal) for signal in document.pop("signals")}
        e2e = document.pop("e2e")
        names = tuple(document.pop("signal_names"))
        return cls(**document, signal_names=names, signals=signals, e2e=None if e2e is None else E2EConfig(*e2e))


class TraceCodec:
    """The messages of a DBC (simulation-only ones apart): iteration, ``simulation`` (name -> frame id
    of the messages of the lock-step protocol, never data) and ``baudrate`` as :class:`can_io.codec.Codec`
    has them."""

    def __init__(self, messages: tuple[TraceMessage, ...], simulation: dict[str, int], baudrate: int | None) -> None:
        self.messages, self.simulation, self.baudrate = messages, simulation, baudrate

    def __iter__(self) -> Iterator[TraceMessage]:
        return iter(self.messages)

    def to_json(self) -> dict[str, Any]:
        return {"messages": [message.to_json() for message in self.messages], "simulation": self.simulation,
                "baudrate": self.baudrate}

    @classmethod
    def from_json(cls, document: dict[str, Any]) -> TraceCodec:
        return cls(tuple(TraceMessage.from_json(message) for message in document["messages"]),
                   dict(document["simulation"]), document["baudrate"])


def as_trace_codec(codec: Codec | TraceCodec) -> TraceCodec:
    """``codec`` as a :class:`TraceCodec` (an ECU codec's messages converted)."""
    if isinstance(codec, TraceCodec):
        return codec
    return TraceCodec(tuple(TraceMessage.of_codec(message) for message in codec), dict(codec.simulation),
                      codec.baudrate)


def load_trace_codec(path: str | os.PathLike[str] | None = None) -> TraceCodec:
    """Every message of the DBC at ``path`` (default ``dbc/ladder.dbc``), from the cache when this DBC
    (same bytes, same code reading it) was read before; DbcError for a file that is no readable DBC."""
    resolved = resolve_dbc_path(path)
    try:
        content = resolved.read_bytes()
    except OSError as error:
        raise DbcError(f"cannot read DBC file {resolved}: {error.strerror}; check its permissions") from None
    cache = cache_file(hashlib.sha256(content).hexdigest())
    try:
        key = {"format": CACHE_FORMAT, "code": code_version()}
    except OSError:  # sources that cannot be read (a zipped install): no cache
        return parse_trace_codec(resolved)
    with contextlib.suppress(OSError, ValueError, KeyError, TypeError, AttributeError):
        document = json.loads(cache.read_bytes())
        if {name: document.get(name) for name in key} == key:
            return TraceCodec.from_json(document["codec"])
    codec = parse_trace_codec(resolved)
    _store(cache, {**key, "dbc": str(resolved), "codec": codec.to_json()})
    return codec


def parse_trace_codec(path: str | os.PathLike[str] | None = None) -> TraceCodec:
    """:func:`load_trace_codec` without the cache: the DBC parsed by cantools."""
    from can_io.codec import SIMULATION_NODE
    from can_io.dbc import load_database

    database = load_database(path)  # a file that is no readable DBC: refused with its own error
    simulated = {m.name: m.frame_id for m in database.messages if list(m.senders) == [SIMULATION_NODE]}
    messages = tuple(TraceMessage.of(m) for m in database.messages if m.name not in simulated)
    return TraceCodec(messages, simulated, database.buses[0].baudrate if database.buses else None)


def cache_file(dbc_sha256: str) -> Path:
    """The cache file of the DBC whose content has the hex SHA-256 ``dbc_sha256``."""
    return cache_folder(CACHE_FOLDER) / f"{dbc_sha256}.json"


def code_version() -> str:
    """Hex SHA-256 of :data:`CACHE_SOURCES`: what invalidates the cache besides the DBC (any change of
    the code that reads the DBC, a new project version's included; importlib.metadata would cost
    0.02 s of start-up)."""
    digest = hashlib.sha256()
    for source in CACHE_SOURCES:
        digest.update(source.read_bytes())
    return digest.hexdigest()


def _store(cache: Path, document: dict[str, Any]) -> None:
    """Write ``document`` to ``cache`` whole (a temporary file renamed), or not at all if it cannot."""
    with contextlib.suppress(OSError):
        cache.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=cache.parent, prefix=f".{cache.name}.", suffix=".tmp")
        try:
            with os.fdopen(handle, "w", encoding="utf-8") as out:
                json.dump(document, out)
            os.replace(temporary, cache)
        except BaseException:
            os.unlink(temporary)
            raise


def has_e2e(codec: Codec | TraceCodec) -> bool:
    """Whether any message of ``codec`` carries the E2E pair (CRC-8, alive counter)."""
    return any(message.e2e is not None for message in codec)
