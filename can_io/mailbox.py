"""Receive-side mailboxes: the latest valid raw values of each input message.

A :class:`Mailboxes` bank holds one :class:`Mailbox` per message a node receives.
``receive(frame_id, data, t_us)`` runs the E2E checks (length, CRC, alive-counter
sequence) and stores accepted values with their reception time; ``latch(now_us)``
gives the snapshot one ECU cycle works on. Times are integer microseconds of the
caller's clock (simulated or monotonic); frames must be received in time order.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Final

from can_io.codec import Codec, Decoded, MessageCodec
from can_io.e2e import E2EStatus, check_counter

DEFAULT_TIMEOUT_CYCLES: Final = 3
_OK: Final = E2EStatus.OK  # an Enum member look-up costs ~0.1 us
_DLC: Final = E2EStatus.DLC
_REPEATED: Final = E2EStatus.REPEATED


@dataclass
class ErrorCounts:
    """Rejected or suspicious frames of one message, by kind, since start.

    ``counter_skip`` counts frames accepted after a gap; ``frames_lost`` sums the
    gaps (jump - 1, modulo 16, so an outage of 16 frames or more is undercounted).
    """

    dlc: int = 0
    crc: int = 0
    counter_repeat: int = 0
    counter_skip: int = 0
    frames_lost: int = 0


class Mailbox:
    """Latest valid frame of one message: raw values, counter, reception time (us).

    ``timeout_us``: a mailbox is fresh while its last accepted frame is at most this
    old (default ``DEFAULT_TIMEOUT_CYCLES`` cycle times from the DBC).
    """

    def __init__(self, codec: MessageCodec, timeout_us: int | None = None) -> None:
        self.codec = codec
        self.signal_names: tuple[str, ...] = codec.signal_names
        self._decode: Callable[[bytes], Decoded] = codec.decode
        self.timeout_us: int = DEFAULT_TIMEOUT_CYCLES * codec.cycle_time_us if timeout_us is None else timeout_us
        if self.timeout_us <= 0:
            raise ValueError(f"{codec.name}: timeout {self.timeout_us} us must be positive")
        self.values: tuple[int, ...] | None = None
        self.counter: int | None = None
        self.received_us: int | None = None
        self.accepted = 0
        self.errors = ErrorCounts()

    def receive(self, data: bytes, t_us: int) -> E2EStatus:
        """Check one payload received at ``t_us``; store its values if accepted."""
        last_us = self.received_us
        if last_us is not None and t_us < last_us:
            raise ValueError(
                f"{self.codec.name}: frame at t={t_us} us is older than the last one "
                f"({last_us} us); feed frames in time order"
            )
        status, counter, values = self._decode(data)
        if status is not _OK or counter is None:  # a wrong length has no counter
            if status is _DLC:
                self.errors.dlc += 1
            else:
                self.errors.crc += 1
            return status
        status, jump = check_counter(self.counter, counter)
        if status is not _OK:
            if status is _REPEATED:
                self.errors.counter_repeat += 1
                return status
            self.errors.counter_skip += 1
            self.errors.frames_lost += jump - 1
        self.values, self.counter, self.received_us = values, counter, t_us
        self.accepted += 1
        return status

    def age_us(self, now_us: int) -> int | None:
        """Age of the stored frame at ``now_us`` (None before the first valid frame)."""
        received_us = self.received_us
        return None if received_us is None else self._age(now_us, received_us)

    def _age(self, now_us: int, received_us: int) -> int:
        age = now_us - received_us
        if age < 0:
            raise ValueError(
                f"{self.codec.name}: latch at t={now_us} us is before the last reception "
                f"({received_us} us); latch after receiving"
            )
        return age

    def is_fresh(self, now_us: int) -> bool:
        """True when a valid frame is stored and at most ``timeout_us`` old."""
        received_us = self.received_us
        return received_us is not None and self._age(now_us, received_us) <= self.timeout_us


@dataclass(frozen=True)
class Snapshot:
    """What one ECU cycle sees at ``t_us``.

    ``values``: signal name -> raw int from the latest valid frame of each message
    (messages never received are absent); ``fresh``: message name -> valid and within
    its timeout; ``counters`` / ``ages_us``: message name -> alive counter and age of
    the latched frame (None before the first valid frame).
    """

    t_us: int
    values: Mapping[str, int]
    fresh: Mapping[str, bool]
    counters: Mapping[str, int | None]
    ages_us: Mapping[str, int | None]

    @property
    def all_fresh(self) -> bool:
        """True when every input is valid and within its timeout."""
        return all(self.fresh.values())


class Mailboxes:
    """Mailboxes of the messages one node receives, with the bank-level counters.

    ``names``: the input messages (see :meth:`for_node`); ``timeout_cycles``: each
    mailbox's timeout in cycle times of its message. ``unknown_id`` counts frames whose
    id is not in the DBC; ``ignored`` counts DBC frames this node does not receive
    (for instance its own, echoed back by the bus).
    """

    def __init__(self, codec: Codec, names: Iterable[str], timeout_cycles: int = DEFAULT_TIMEOUT_CYCLES) -> None:
        if timeout_cycles < 1:
            raise ValueError(f"timeout of {timeout_cycles} cycles: must be at least 1")
        self.codec = codec
        self.boxes: dict[str, Mailbox] = {
            name: Mailbox(codec[name], timeout_cycles * codec[name].cycle_time_us) for name in names
        }
        self._by_id = {box.codec.frame_id: box for box in self.boxes.values()}
        self._known_ids = codec.known_ids
        self.unknown_id = 0
        self.ignored = 0

    @classmethod
    def for_node(cls, codec: Codec, node: str, timeout_cycles: int = DEFAULT_TIMEOUT_CYCLES) -> Mailboxes:
        """Mailboxes of every message whose signals list ``node`` as a receiver in the DBC."""
        names = [message.name for message in codec if node in message.receivers]
        if not names:
            raise ValueError(f"node {node!r} receives no message in the DBC")
        return cls(codec, names, timeout_cycles)

    def receive(self, frame_id: int, data: bytes, t_us: int) -> E2EStatus | None:
        """Route one frame to its mailbox; None (and counted) when it is not an input here."""
        box = self._by_id.get(frame_id)
        if box is not None:
            return box.receive(data, t_us)
        if frame_id in self._known_ids:
            self.ignored += 1
        else:
            self.unknown_id += 1
        return None

    def latch(self, now_us: int) -> Snapshot:
        """Snapshot of all inputs at ``now_us`` for one ECU cycle."""
        values: dict[str, int] = {}
        fresh: dict[str, bool] = {}
        counters: dict[str, int | None] = {}
        ages: dict[str, int | None] = {}
        for name, box in self.boxes.items():  # one pass: the ECU latches every 10 ms
            stored, received_us = box.values, box.received_us
            if stored is None or received_us is None:
                ages[name] = None
                fresh[name] = False
            else:
                age = ages[name] = box._age(now_us, received_us)
                values.update(zip(box.signal_names, stored))
                fresh[name] = age <= box.timeout_us
            counters[name] = box.counter
        return Snapshot(now_us, values, fresh, counters, ages)
