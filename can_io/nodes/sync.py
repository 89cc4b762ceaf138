"""Lock-step across processes: the plant drives time, the ECU follows on the bus.

The plant process runs the scheduler (``can_io.nodes.lockstep``) with the bus model
and a :class:`RemoteEcu` standing for the ECU; the ECU process runs
:func:`serve_lockstep_ecu`. Both are on one python-can bus (udp_multicast between
processes, socketcan, ...). Two identifiers carry the protocol, declared in the DBC as
the messages of the simulation-only node ``HILSIM`` (no E2E, never ECU data; ids chosen
outside the ranges OBD-II/ISO 15765-4 and CANopen reserve, below the diagnostic 0x7xx
block, and after every data frame in priority):

``0x6C0 HilSync`` (plant -> ECU), 8 bytes: byte 0 kind, byte 1 count, bytes 2-7 the
simulated time t_us (uint48, little-endian):

- ``START``: the run begins (answers the ECU's HELLO);
- ``TIME t``: the frames that follow are received at t;
- ``CYCLE t, count``: run ECU cycle at t; ``count`` = frames sent to the ECU since
  the previous CYCLE, modulo 256 (the ECU checks that none was lost);
- ``END t``: the run is over.

``0x6C1 HilReply`` (ECU -> plant), 8 bytes: byte 0 kind, byte 1 the number of frames
the ECU sent in this cycle, byte 2 1 = every frame of the plant arrived, 0 = some were
lost, bytes 3-6 the cycle counter k (uint32):

- ``HELLO``: sent every 0.2 s by a waiting ECU until the plant starts;
- ``DONE``: cycle k is done; its frames were sent before this reply.

Per ECU cycle the plant sends TIME frames (one per distinct reception time) and
the data frames the scheduler delivers to the ECU, then CYCLE; the ECU latches, steps,
sends its frames and DONE; the plant hands those frames to the bus model at t + the
ECU's output delay. The ECU node sees the same frames at the same simulated times as
in a run in one process, so the trajectory is the same to the bit. A lost frame is
detected (counts) and stops the run with a clear error; udp_multicast echoes a
sender's own frames, which both sides drop by identifier.
"""
from __future__ import annotations

import enum
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from can_io.codec import SIMULATION_NODE, Codec
from can_io.defaults import DEFAULT_CONNECT_TIMEOUT_S, DEFAULT_ECU_OUTPUT_DELAY_US
from can_io.errors import LockstepError
from can_io.nodes.ecu import NODE as ECU_NODE
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import Frame
from can_io.mailbox import EXTENDED_FLAG, ID_MASK
from can_io.nodes.lockstep import DEFAULT_RECEIVE_TIMEOUT_S, _check_delay
from can_io.reception import BusErrors, message_key
from firmware_ref.period import TS_US

SYNC_ID = 0x6C0
REPLY_ID = 0x6C1
#: the DBC's declaration of the protocol: message name -> id
PROTOCOL_MESSAGES = {"HilSync": SYNC_ID, "HilReply": REPLY_ID}
HELLO_INTERVAL_S = 0.2
MAX_STANDARD_ID = 0x7FF
#: bytes of a HilSync and a HilReply frame
SYNC_LENGTH = 8


class Sync(enum.IntEnum):
    START = 0
    TIME = 1
    CYCLE = 2
    END = 3


class Reply(enum.IntEnum):
    HELLO = 0
    DONE = 1


def sync_frame(kind: Sync, t_us: int = 0, count: int = 0) -> Frame:
    return Frame(SYNC_ID, bytes((kind, count & 0xFF)) + t_us.to_bytes(6, "little"))


def reply_frame(kind: Reply, k: int = 0, sent: int = 0, complete: bool = True) -> Frame:
    return Frame(REPLY_ID, bytes((kind, sent, int(complete))) + (k & 0xFFFFFFFF).to_bytes(4, "little") + b"\0")


def check_protocol_ids(codec: Codec) -> None:
    """The DBC must declare the protocol's messages as simulation-only (``HILSIM``) at their ids."""
    for name, frame_id in PROTOCOL_MESSAGES.items():
        declared = codec.simulation.get(name)
        if declared != frame_id:
            where = "does not declare it" if declared is None else f"declares it at 0x{declared:X}"
            raise LockstepError(f"the two-process lock-step protocol sends {name} as 0x{frame_id:X}; the DBC {where}: "
                                f"declare {name} (sender {SIMULATION_NODE}) at 0x{frame_id:X} as dbc/ladder.dbc does")


def _send(bus: can.BusABC, frame: Frame) -> None:
    bus.send(can.Message(arbitration_id=frame.frame_id, data=frame.data,
                         is_extended_id=frame.extended or frame.frame_id > MAX_STANDARD_ID))


class RemoteEcu:
    """Scheduler node standing for an ECU served by :func:`serve_lockstep_ecu` on ``bus``.

    Call :meth:`connect` before the run and :meth:`close` after it. Cycle k is at
    ``phase_us + k * 10 ms``; the ECU's frames are handed to the bus model
    ``output_delay_us`` after the latch. ``timeout_s``: the longest wait for a reply.
    """

    def __init__(self, bus: can.BusABC, codec: Codec, phase_us: int = 0,
                 output_delay_us: int = DEFAULT_ECU_OUTPUT_DELAY_US, timeout_s: float = DEFAULT_RECEIVE_TIMEOUT_S) -> None:
        check_protocol_ids(codec)
        _check_delay(output_delay_us)
        self.bus = bus
        self.phase_us = phase_us
        self.output_delay_us = output_delay_us
        self.timeout_s = timeout_s
        self.cycle = 0
        self._ecu_ids = frozenset(message.frame_id for message in codec if ECU_NODE in message.senders)
        self._announced: int | None = None
        self._sent = 0
        self._last_us = 0
        #: receive errors met (and survived) on the plant's side
        self.bus_errors = BusErrors()

    def _reply(self, timeout_s: float) -> tuple[int, bytes] | None:
        """(receive key, data) of the next message within ``timeout_s``; None on a timeout or a
        counted bus error. A frame of the protocol's id with another length is no reply."""
        message = self.bus_errors.recv(self.bus, timeout_s)
        if message is None:
            return None
        key = message_key(message)
        if key == REPLY_ID and len(message.data) != SYNC_LENGTH:
            key = -1
        return key, bytes(message.data)

    def connect(self, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> None:
        """Wait for the ECU's HELLO, then start the run."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            reply = self._reply(remaining)
            if reply is not None and reply[0] == REPLY_ID and reply[1][0] == Reply.HELLO:
                _send(self.bus, sync_frame(Sync.START))
                return
        raise LockstepError(f"no lock-step ECU answered within {timeout_s:g} s: start `ladder ecu` on the same "
                            "bus (same interface, channel and --bus-kwargs port)")

    def next_activation(self) -> int:
        return self.phase_us + self.cycle * TS_US

    def receive(self, key: int, data: bytes, t_us: int) -> None:
        if t_us != self._announced:
            _send(self.bus, sync_frame(Sync.TIME, t_us))
            self._announced = t_us
        _send(self.bus, Frame(key & ID_MASK, data, bool(key & EXTENDED_FLAG)))
        self._sent += 1
        self._last_us = t_us

    def activate(self, t_us: int) -> list[tuple[int, Frame]]:
        _send(self.bus, sync_frame(Sync.CYCLE, t_us, self._sent))
        self._sent = 0
        self._announced = self._last_us = t_us
        frames: list[Frame] = []
        deadline = time.monotonic() + self.timeout_s
        while True:
            remaining = deadline - time.monotonic()
            reply = self._reply(remaining) if remaining > 0 else None
            if reply is None:
                if time.monotonic() < deadline:
                    continue  # a bus error, counted
                raise LockstepError(f"the ECU did not finish cycle {self.cycle} (t = {t_us} us) within "
                                    f"{self.timeout_s:g} s: did `ladder ecu` stop, or were frames lost?")
            key, data = reply
            if key in self._ecu_ids:  # classic data frames only: their key is their id
                frames.append(Frame(key, data))
            elif key == REPLY_ID and data[0] == Reply.DONE:
                _, sent, complete = data[:3]
                if not complete:
                    raise LockstepError(f"frames from the plant to the ECU were lost on the bus before cycle "
                                        f"{self.cycle}; the lock-step run cannot be reproduced (udp_multicast "
                                        "on IPv4 loses frames: use the IPv6 group)")
                if sent != len(frames):
                    raise LockstepError(f"the ECU sent {sent} frames in cycle {self.cycle}, {len(frames)} arrived: "
                                        "frames lost on the bus")
                break
        self.cycle += 1
        send_us = t_us + self.output_delay_us
        return [(send_us, frame) for frame in frames]

    def close(self) -> None:
        """Tell the ECU the run is over."""
        _send(self.bus, sync_frame(Sync.END, self._last_us))


@dataclass
class ServedRun:
    """What a lock-step ECU did: cycles run, frames received and sent, end time (us), and
    the bus errors it met and survived."""

    cycles: int = 0
    received: int = 0
    sent: int = 0
    end_us: int = 0
    bus_errors: BusErrors = field(default_factory=BusErrors)


def serve_lockstep_ecu(bus: can.BusABC, ecu: EcuNode, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
                       idle_timeout_s: float = 10.0,
                       on_frame: Callable[[int, Frame], None] | None = None,
                       stop: threading.Event | None = None) -> ServedRun:
    """Run ``ecu`` in lock-step with a plant process (:class:`RemoteEcu`) until its END
    (or until ``stop`` is set: SIGINT/SIGTERM; what was served so far is returned).

    ``on_frame(t_us, frame)`` sees every data frame the ECU receives (at its reception
    time) and sends (at its cycle's latch time). Raises :class:`LockstepError` when no
    plant starts within ``connect_timeout_s`` or the plant goes quiet for ``idle_timeout_s``.
    Bus errors are counted in ``served.bus_errors`` and waited out (``can_io.reception``);
    frames are received by their receive key.
    """
    check_protocol_ids(ecu.codec)
    served = ServedRun()
    errors = served.bus_errors
    own_ids = ecu.tx_ids | {REPLY_ID}
    hello = reply_frame(Reply.HELLO)
    deadline = time.monotonic() + connect_timeout_s
    next_hello = 0.0
    now_us, received_since_cycle = 0, 0
    started = False
    heard = time.monotonic()  # when the plant last sent something
    while not (stop is not None and stop.is_set()):
        wall = time.monotonic()
        if not started:
            if wall >= deadline:
                raise LockstepError(f"no lock-step plant started within {connect_timeout_s:g} s: start `ladder "
                                    "plant` (or `ladder hil`) on the same bus (interface, channel, --bus-kwargs port)")
            if wall >= next_hello:
                _send(bus, hello)
                next_hello = wall + HELLO_INTERVAL_S
            message = errors.recv(bus, min(HELLO_INTERVAL_S, max(0.0, deadline - wall)))
        else:
            message = errors.recv(bus, max(0.0, heard + idle_timeout_s - wall))
            if message is None and time.monotonic() >= heard + idle_timeout_s:
                raise LockstepError(f"the plant sent nothing for {idle_timeout_s:g} s (t = {now_us} us, cycle "
                                    f"{ecu.cycle}): did `ladder plant` stop?")
        if message is None:
            continue
        heard = time.monotonic()
        key, data = message_key(message), bytes(message.data)
        if key == SYNC_ID and len(data) == SYNC_LENGTH:  # anything else is counted by the ECU's mailboxes
            kind, count, t_us = data[0], data[1], int.from_bytes(data[2:8], "little")
            started = True
            if kind == Sync.TIME:
                now_us = t_us
            elif kind == Sync.CYCLE:
                complete = (received_since_cycle & 0xFF) == count
                received_since_cycle = 0
                now_us = t_us
                k = ecu.cycle
                frames = ecu.run_cycle(t_us)
                for frame in frames:
                    _send(bus, frame)
                    if on_frame is not None:
                        on_frame(t_us, frame)
                _send(bus, reply_frame(Reply.DONE, k, len(frames), complete))
                served.cycles += 1
                served.sent += len(frames)
            elif kind == Sync.END:
                served.end_us = t_us
                return served
        elif not started or key in own_ids:
            continue  # before the run, or our own frames echoed back
        else:
            ecu.receive(key, data, now_us)
            if key & ~(ID_MASK | EXTENDED_FLAG) == 0:  # a data frame (the plant sends no other; a trace holds it)
                received_since_cycle += 1
                served.received += 1
                if on_frame is not None:
                    on_frame(now_us, Frame.from_message(message))
    served.end_us = now_us
    return served
