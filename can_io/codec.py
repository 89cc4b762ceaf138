"""Fast raw codec: CAN payload bytes <-> tuples of raw signal integers.

Prepared once from the DBC: every signal becomes a (shift, mask, sign bit) triple on
the payload read as one integer (``int.from_bytes``), and each message gets an
encoder and a decoder compiled from generated source with these numbers and the CRC
steps as constants, so a frame costs one conversion, a few shifts and table
look-ups, with nothing looked up per frame. Values are the raw integers the firmware
sees (no factor/offset, no choices): the same numbers as cantools'
``decode(..., scaling=False)``.

Each message must carry an E2E pair (see :mod:`can_io.e2e`): one 8-bit,
byte-aligned signal named ``*_Crc`` and one 4-bit unsigned signal named
``*_AliveCounter``, plus the message attributes ``E2EDataID`` and
``GenMsgCycleTime``. Encoding fills both; decoding checks length and CRC (the
counter's sequence is checked by :mod:`can_io.mailbox`, which keeps the state).

The one exception: messages sent by the DBC node :data:`SIMULATION_NODE` (the lock-step
protocol of the HIL runs, ``can_io.nodes.sync``) are declared so that no tool reports
them as unknown, carry no E2E and are never data: the codec lists them apart, in
``Codec.simulation``.
"""
from __future__ import annotations

import functools
import operator
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from can_io.dbc import load_database, resolve_dbc_path
from can_io.e2e import CRC8_FINAL_XOR, CRC8_TABLE, E2EConfig, E2EStatus
from can_io.errors import DbcError, EncodeError

if TYPE_CHECKING:
    from cantools.database.can import Database, Message, Signal

CRC_SUFFIX = "_Crc"
COUNTER_SUFFIX = "_AliveCounter"
COUNTER_BITS = 4
#: the DBC node of the simulation-only messages (docs/hil.md), never on a vehicle bus
SIMULATION_NODE = "HILSIM"


class Decoded(NamedTuple):
    """One decoded frame: ``status`` is ``OK``, ``CRC`` or ``DLC``.

    ``values`` are raw integers in ``MessageCodec.signal_names`` order (empty and
    ``counter`` None when the length is wrong; present but untrustworthy on ``CRC``).
    """

    status: E2EStatus
    counter: int | None
    values: tuple[int, ...]


class _Field(NamedTuple):
    name: str
    shift: int
    mask: int
    sign_bit: int
    big_endian: bool
    minimum: int
    maximum: int


def _field(signal: Signal, length_bytes: int) -> _Field:
    if signal.byte_order == "big_endian":
        msb_from_top = (signal.start // 8) * 8 + 7 - signal.start % 8
        shift = 8 * length_bytes - msb_from_top - signal.length
    else:
        shift = signal.start
    mask = (1 << signal.length) - 1
    if signal.is_signed:
        sign_bit = 1 << (signal.length - 1)
        minimum, maximum = -sign_bit, sign_bit - 1
    else:
        sign_bit, minimum, maximum = 0, 0, mask
    return _Field(signal.name, shift, mask, sign_bit, signal.byte_order == "big_endian", minimum, maximum)


class MessageCodec:
    """Raw encoder/decoder of one message, with its E2E protection.

    ``encode(values, counter) -> bytes``: payload of ``length`` bytes from raw values
    in ``signal_names`` order, with alive counter (taken modulo 16) and CRC filled in;
    raises :class:`EncodeError` for a wrong count, a non-integer, or a value outside
    the signal's bits (``raw_ranges``). ``decode(data) -> Decoded``: raw values, alive
    counter and the stateless E2E status (length, CRC). Both are functions compiled
    once for this message (shifts, masks, CRC steps unrolled as constants).

    Attributes: ``name``, ``frame_id``, ``is_extended_frame``, ``length`` (DLC, bytes),
    ``cycle_time_us``, ``senders``, ``receivers``, ``signal_names`` (data signals in DBC order, CRC
    and alive counter excluded), ``raw_ranges`` (signal name -> (min, max) raw value
    its bits hold), ``counter_name``, ``crc_name``, ``e2e``
    (:class:`~can_io.e2e.E2EConfig`) and ``message`` (the cantools message, for
    scaling and choices).
    """

    encode: Callable[[Sequence[int], int], bytes]
    decode: Callable[[bytes], Decoded]

    def __init__(self, message: Message, source: str = "DBC") -> None:
        where = f"{source}, message {message.name} (0x{message.frame_id:X})"
        if message.is_container or any(s.multiplexer_ids or s.is_multiplexer for s in message.signals):
            raise DbcError(f"{where}: multiplexed and container messages are not supported by the raw codec")
        floats = [s.name for s in message.signals if s.is_float]
        if floats:
            raise DbcError(f"{where}: float signals {floats} are not supported by the raw codec")
        crc_signal = _one_signal(message, CRC_SUFFIX, where)
        counter_signal = _one_signal(message, COUNTER_SUFFIX, where)
        if crc_signal.length != 8 or crc_signal.is_signed or crc_signal.start % 8 != (
            7 if crc_signal.byte_order == "big_endian" else 0
        ):
            raise DbcError(f"{where}: {crc_signal.name} must be an unsigned, byte-aligned 8-bit signal")
        if counter_signal.length != COUNTER_BITS or counter_signal.is_signed:
            raise DbcError(f"{where}: {counter_signal.name} must be an unsigned {COUNTER_BITS}-bit signal")
        if not message.cycle_time:
            raise DbcError(f"{where}: no GenMsgCycleTime attribute (cycle time in ms); add one")
        data_id_attribute = message.dbc.attributes.get("E2EDataID") if message.dbc else None
        if data_id_attribute is None:
            raise DbcError(f"{where}: no E2EDataID attribute (16-bit E2E Data ID); add one")

        self.message = message
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.is_extended_frame: bool = message.is_extended_frame
        self.length: int = message.length
        self.cycle_time_us: int = int(message.cycle_time) * 1000
        self.senders: tuple[str, ...] = tuple(message.senders)
        self.receivers: frozenset[str] = frozenset(message.receivers)
        self.crc_name: str = crc_signal.name
        self.counter_name: str = counter_signal.name
        try:
            self.e2e = E2EConfig(int(data_id_attribute.value), message.length, crc_signal.start // 8)
        except ValueError as error:
            raise DbcError(f"{where}: {error}") from None
        data_signals = [s for s in message.signals if s is not crc_signal and s is not counter_signal]
        self.signal_names: tuple[str, ...] = tuple(s.name for s in data_signals)
        self._fields = tuple(_field(s, message.length) for s in data_signals)
        self.raw_ranges: dict[str, tuple[int, int]] = {f.name: (f.minimum, f.maximum) for f in self._fields}
        self._source = _codec_source(self._fields, _field(counter_signal, message.length), self.e2e)
        namespace = {
            "TABLE": CRC8_TABLE, "Decoded": Decoded, "OK": E2EStatus.OK, "CRC": E2EStatus.CRC,
            "DLC_RESULT": Decoded(E2EStatus.DLC, None, ()), "from_bytes": int.from_bytes,
            "index": operator.index, "new": tuple.__new__, "explain": self._encode_error,
        }
        exec(compile(self._source, f"<can_io.codec {self.name}>", "exec"), namespace)
        self.encode = namespace["encode"]
        self.decode = namespace["decode"]

    def __repr__(self) -> str:
        return f"MessageCodec({self.name!r}, 0x{self.frame_id:X}, {self.length} bytes, {self.signal_names})"

    def encode_dict(self, values: Mapping[str, int], counter: int) -> bytes:
        """``encode`` from a mapping signal name -> raw int covering exactly ``signal_names``."""
        if values.keys() != set(self.signal_names):
            missing = sorted(set(self.signal_names) - set(values))
            unknown = sorted(set(values) - set(self.signal_names))
            raise EncodeError(
                f"{self.name}: signals missing {missing}, unknown {unknown}; "
                f"give exactly {list(self.signal_names)} (CRC and alive counter are filled in)"
            )
        return self.encode([values[name] for name in self.signal_names], counter)

    def as_dict(self, values: Sequence[int]) -> dict[str, int]:
        """``values`` (in ``signal_names`` order) as a dict signal name -> raw int."""
        return dict(zip(self.signal_names, values))

    def _encode_error(self, values: object, counter: object) -> EncodeError:
        """The error explaining why ``encode(values, counter)`` failed its fast checks."""
        try:
            operator.index(counter)
        except TypeError:
            return EncodeError(f"{self.name}: alive counter {counter!r} is not an integer")
        if not isinstance(values, Sequence) or len(values) != len(self._fields):
            return EncodeError(
                f"{self.name}: expected a sequence of {len(self._fields)} raw values "
                f"{list(self.signal_names)}, got {values!r}"
            )
        for field, value in zip(self._fields, values):
            try:
                value = operator.index(value)
            except TypeError:
                return EncodeError(f"{self.name}.{field.name}: raw value {value!r} is not an integer")
            if not field.minimum <= value <= field.maximum:
                return EncodeError(
                    f"{self.name}.{field.name}: raw value {value} is outside "
                    f"{field.minimum}..{field.maximum}; saturate it before encoding"
                )
        return EncodeError(f"{self.name}: cannot encode {values!r}")


def _codec_source(fields: Sequence[_Field], counter: _Field, e2e: E2EConfig) -> str:
    """Python source of ``encode(values, counter)`` and ``decode(data)`` for one message.

    Field values are read from and written to the payload as one little-endian (and,
    for Motorola signals, one big-endian) integer; signed fields are sign-extended by
    ``((x & mask) ^ sign_bit) - sign_bit``.
    """
    length = e2e.length
    names = [f"v{i}" for i in range(len(fields))]
    payload = ", ".join(f"b{i}" for i in range(length))
    crc = str(e2e.start_register)
    crc_steps = []
    for byte in e2e.protected_bytes:
        crc_steps.append(f"    crc = TABLE[{crc} ^ b{byte}]")
        crc = "crc"
    crc_steps.append(f"    crc = {crc} ^ {CRC8_FINAL_XOR}")
    has_big = counter.big_endian or any(f.big_endian for f in fields)

    def read(field: _Field) -> str:
        word = "big" if field.big_endian else "little"
        raw = f"(({word} >> {field.shift}) & {field.mask})"
        return f"(({raw} ^ {field.sign_bit}) - {field.sign_bit})" if field.sign_bit else raw

    def write(field: _Field, name: str) -> str:  # after the range check only a negative value needs the mask
        return f"(({name} & {field.mask}) << {field.shift})" if field.sign_bit else f"({name} << {field.shift})"

    def packed(big_endian: bool) -> str:
        parts = [write(f, n) for f, n in zip(fields, names) if f.big_endian == big_endian]
        if counter.big_endian == big_endian:
            parts.append(f"(alive << {counter.shift})")
        return " | ".join(parts) or "0"

    in_range = " and ".join(f"{f.minimum} <= {n} <= {f.maximum}" for f, n in zip(fields, names)) or "True"
    index = e2e.crc_byte
    with_crc = " + ".join(
        part for part, present in (
            (f"data[:{index}]", index > 0), ("bytes((crc,))", True), (f"data[{index + 1}:]", index + 1 < length)
        ) if present
    )
    lines = [
        "def encode(values, counter):",
        "    try:",
        f"        [{', '.join(names)}] = values",
        *(f"        {n} = index({n})" for n in names),
        "        alive = index(counter) & 15",
        "    except (TypeError, ValueError):",
        "        raise explain(values, counter) from None",
        f"    if not ({in_range}):",
        "        raise explain(values, counter)",
        f"    little = {packed(False)}",
        *([f"    little |= from_bytes(({packed(True)}).to_bytes({length}, 'big'), 'little')"] if has_big else []),
        f"    data = little.to_bytes({length}, 'little')",
        f"    {payload}, = data",
        *crc_steps,
        f"    return {with_crc}",
        "",
        "def decode(data):",
        f"    if len(data) != {length}:",
        "        return DLC_RESULT",
        f"    {payload}, = data",
        *crc_steps,
        "    little = from_bytes(data, 'little')",
        *(["    big = from_bytes(data, 'big')"] if has_big else []),
        f"    values = ({', '.join(read(f) for f in fields)}{',' if fields else ''})",
        f"    return new(Decoded, (OK if crc == b{index} else CRC, {read(counter)}, values))",
    ]
    return "\n".join(lines) + "\n"


def _one_signal(message: Message, suffix: str, where: str) -> Signal:
    found = [signal for signal in message.signals if signal.name.endswith(suffix)]
    if len(found) != 1:
        raise DbcError(f"{where}: needs exactly one signal named '*{suffix}', found {[s.name for s in found]}")
    return found[0]


class Codec:
    """Raw codecs of all messages of a database, by name (``codec["HandLever"]``) and id.

    ``messages`` / ``by_id`` / iteration: the E2E-protected messages; ``simulation``: name ->
    frame id of the messages sent by :data:`SIMULATION_NODE` (no E2E, never data);
    ``known_ids``: the ids of both.
    """

    def __init__(self, database: Database, source: str = "DBC") -> None:
        simulated = [m for m in database.messages if list(m.senders) == [SIMULATION_NODE]]
        self.simulation: dict[str, int] = {m.name: m.frame_id for m in simulated}
        self.messages: tuple[MessageCodec, ...] = tuple(
            MessageCodec(m, source) for m in database.messages if m.name not in self.simulation)
        self.by_id: dict[int, MessageCodec] = {m.frame_id: m for m in self.messages}
        self.known_ids: frozenset[int] = frozenset(self.by_id) | frozenset(self.simulation.values())
        self._by_name = {m.name: m for m in self.messages}
        self.baudrate: int | None = database.buses[0].baudrate if database.buses else None

    def __getitem__(self, name: str) -> MessageCodec:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no message {name!r} in the DBC; known: {sorted(self._by_name)}") from None

    def __iter__(self) -> Iterator[MessageCodec]:
        return iter(self.messages)


def load_codec(path: str | os.PathLike[str] | None = None) -> Codec:
    """The raw codec of a DBC file (default ``dbc/ladder.dbc``), prepared once per file version."""
    resolved = resolve_dbc_path(path)
    return _prepared(resolved, resolved.stat().st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _prepared(resolved: Path, mtime_ns: int) -> Codec:
    """``mtime_ns`` is part of the cache key: an edited file is prepared again."""
    return Codec(load_database(resolved), source=str(resolved))
