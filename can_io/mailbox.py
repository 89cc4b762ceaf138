"""Receive-side mailboxes: the latest valid raw values of each input message.

A :class:`Mailboxes` bank holds one :class:`Mailbox` per message a node receives.
``receive(key, data, t_us)`` runs the E2E checks (length, CRC, alive-counter
sequence) and stores accepted values with their reception time; ``latch(now_us)``
gives the snapshot one ECU cycle works on. Times are integer microseconds of the
caller's clock (simulated or monotonic); frames must be received in time order.

**Frame acceptance** (docs/can.md, "Frame acceptance"): a frame's *receive key* is its
identifier with the flag bits of its kind, SocketCAN's ``can_id`` layout (bit 31 29-bit
identifier, bit 30 remote, bit 29 error frame) plus bit 32 for CAN FD
(:func:`receive_key`). A mailbox is found by the key of its DBC message (a classic data
frame with the DBC's identifier), so a good frame costs one dict look-up and anything
else misses; a miss is counted by its first kind in :data:`REJECTED_KINDS` (error,
remote, extended, FD, unknown id, ignored) and never touches a mailbox. Frames that do
reach a mailbox meet the E2E checks (DLC, CRC, counter repeat / skip).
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

#: receive-key flag bits (SocketCAN's CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_ERR_FLAG; FD: bit 32, ours)
EXTENDED_FLAG: Final = 0x8000_0000
REMOTE_FLAG: Final = 0x4000_0000
ERROR_FLAG: Final = 0x2000_0000
FD_FLAG: Final = 0x1_0000_0000
#: the identifier bits of a receive key (11 bits of a base frame, 29 of an extended one)
ID_MASK: Final = 0x1FFF_FFFF
#: how a frame that reaches no mailbox is counted, in the order it is classified
REJECTED_KINDS: Final = ("error", "remote", "extended", "fd", "unknown_id", "ignored")


def receive_key(frame_id: int, extended: bool = False, remote: bool = False, error: bool = False,
                fd: bool = False) -> int:
    """The receive key of a frame: ``frame_id`` (the ``ID_MASK`` bits) with the flags of its kind."""
    return ((frame_id & ID_MASK) | (EXTENDED_FLAG if extended else 0) | (REMOTE_FLAG if remote else 0)
            | (ERROR_FLAG if error else 0) | (FD_FLAG if fd else 0))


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
        #: latches that found this mailbox not fresh (never received, or older than its timeout)
        self.stale_latches = 0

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

    ``latched``: message name -> the raw ints of its latest valid frame, in the DBC's
    signal order (``signal_names``; messages never received are absent); ``fresh``:
    message name -> valid and within its timeout; ``counters`` / ``ages_us``: message
    name -> alive counter and age of the latched frame (None before the first valid
    frame). :attr:`values` gives the latched ints by signal name.
    """

    t_us: int
    latched: Mapping[str, tuple[int, ...]]
    fresh: Mapping[str, bool]
    counters: Mapping[str, int | None]
    ages_us: Mapping[str, int | None]
    signal_names: Mapping[str, tuple[str, ...]]

    @property
    def values(self) -> dict[str, int]:
        """Signal name -> raw int of the latched frames (built on each call)."""
        values: dict[str, int] = {}
        for name, stored in self.latched.items():
            values.update(zip(self.signal_names[name], stored))
        return values

    @property
    def all_fresh(self) -> bool:
        """True when every input is valid and within its timeout."""
        return all(self.fresh.values())


class Mailboxes:
    """Mailboxes of the messages one node receives, with the bank-level counters.

    ``names``: the input messages (see :meth:`for_node`); ``timeout_cycles``: each
    mailbox's timeout in cycle times of its message. Frames that reach no mailbox are
    counted by kind (:data:`REJECTED_KINDS`, in this order): ``error_frames``, ``remote``,
    ``extended`` (a 29-bit frame of no DBC message: the ladder's are all 11-bit), ``fd`` (a
    CAN FD frame: the DBC's bus is classic), ``unknown_id`` (an id not in the DBC),
    ``ignored`` (a frame of a DBC message this node does not receive, for instance its own,
    echoed back by the bus).
    """

    def __init__(self, codec: Codec, names: Iterable[str], timeout_cycles: int = DEFAULT_TIMEOUT_CYCLES) -> None:
        if timeout_cycles < 1:
            raise ValueError(f"timeout of {timeout_cycles} cycles: must be at least 1")
        self.codec = codec
        self.boxes: dict[str, Mailbox] = {
            name: Mailbox(codec[name], timeout_cycles * codec[name].cycle_time_us) for name in names
        }
        self._signal_names = {name: box.signal_names for name, box in self.boxes.items()}
        self._by_key = {receive_key(box.codec.frame_id, box.codec.is_extended_frame): box
                        for box in self.boxes.values()}
        self._known_keys = frozenset([*(receive_key(message.frame_id, message.is_extended_frame) for message in codec),
                                      *(receive_key(frame_id, False) for frame_id in codec.simulation.values())])
        self.error_frames = 0
        self.remote = 0
        self.extended = 0
        self.fd = 0
        self.unknown_id = 0
        self.ignored = 0

    @classmethod
    def for_node(cls, codec: Codec, node: str, timeout_cycles: int = DEFAULT_TIMEOUT_CYCLES) -> Mailboxes:
        """Mailboxes of every message whose signals list ``node`` as a receiver in the DBC."""
        names = [message.name for message in codec if node in message.receivers]
        if not names:
            raise ValueError(f"node {node!r} receives no message in the DBC")
        return cls(codec, names, timeout_cycles)

    def receive(self, key: int, data: bytes, t_us: int) -> E2EStatus | None:
        """Route one frame (its :func:`receive_key`; a base data frame's key is its id) to its
        mailbox; None, counted by kind, when it is not an input here."""
        box = self._by_key.get(key)
        if box is not None:
            return box.receive(data, t_us)
        if key & ERROR_FLAG:
            self.error_frames += 1
        elif key & REMOTE_FLAG:
            self.remote += 1
        elif key in self._known_keys:  # only a frame of a DBC message has the key of one
            self.ignored += 1
        elif key & EXTENDED_FLAG:
            self.extended += 1
        elif key & FD_FLAG:
            self.fd += 1
        else:
            self.unknown_id += 1
        return None

    def rejected_counts(self) -> dict[str, int]:
        """Frames that reached no mailbox, by kind (:data:`REJECTED_KINDS`)."""
        return dict(zip(REJECTED_KINDS, (self.error_frames, self.remote, self.extended, self.fd, self.unknown_id,
                                         self.ignored)))

    def latch(self, now_us: int) -> Snapshot:
        """Snapshot of all inputs at ``now_us`` for one ECU cycle."""
        latched: dict[str, tuple[int, ...]] = {}
        fresh: dict[str, bool] = {}
        counters: dict[str, int | None] = {}
        ages: dict[str, int | None] = {}
        for name, box in self.boxes.items():  # one pass: the ECU latches every 10 ms
            stored, received_us = box.values, box.received_us
            if stored is None or received_us is None:
                ages[name] = None
                fresh[name] = False
                box.stale_latches += 1
            else:
                age = ages[name] = box._age(now_us, received_us)
                latched[name] = stored
                is_fresh = fresh[name] = age <= box.timeout_us
                if not is_fresh:
                    box.stale_latches += 1
            counters[name] = box.counter
        return Snapshot(now_us, latched, fresh, counters, ages, self._signal_names)
