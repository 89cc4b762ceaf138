"""Lock-step runs: a discrete-event scheduler on a simulated clock (integer us).

Nodes (the plant node, the ECU, fault injectors, or a proxy of an ECU in another
process) implement ``next_activation() -> t_us``, ``activate(t_us) -> [(t_tx,
frame), ...]`` and ``receive(key, data, t_us)``. The scheduler models one
classical CAN bus:

- a frame handed over for transmission at ``t_tx`` contends for the bus from then
  on; whenever the bus is idle the contending frame with the highest priority (the
  lowest identifier; a base frame before an extended one with the same base id)
  is sent, and it occupies the bus for its :class:`~can_io.nodes.frames.BitTiming`
  duration (bits incl. stuffing and interframe space, at the bit rate);
- at the end of that time every other node receives it (``receive`` gets its receive key,
  ``can_io.mailbox.receive_key``: a 29-bit frame's id carries ``EXTENDED_FLAG``); the
  trace records it then;
- at equal times, deliveries come first, then activations (so a frame that ends
  exactly at the ECU's latch is latched), then hand-overs, then arbitration.

Everything is decided by the simulated clock, so a run is reproducible to the bit
from its seed. The *transport* only carries the bytes: none passes them in memory (the
direct run), :class:`BusTransport` sends every frame over a python-can bus (virtual,
udp_multicast, socketcan) and delivers the copy that came back, so runs over any
transport give the same trajectory bit for bit.
"""
from __future__ import annotations

import heapq
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final, Protocol

import can

from can_io.bus import FrameMessage
from can_io.defaults import DEFAULT_ECU_OUTPUT_DELAY_US
from can_io.errors import LockstepError
from can_io.mailbox import EXTENDED_FLAG
from can_io.nodes.frames import BitTiming, Frame
from firmware_ref.period import TS_US

#: "no further activation"
NEVER: Final = 1 << 62
#: default time from the ECU's latch until its frames are handed to the CAN controller (derived)
DEFAULT_RECEIVE_TIMEOUT_S: Final = 5.0


class Node(Protocol):
    def next_activation(self) -> int: ...

    def activate(self, t_us: int) -> Sequence[tuple[int, Frame]]: ...

    def receive(self, key: int, data: bytes, t_us: int) -> object: ...


class Transport(Protocol):
    def carry(self, sender: int, frame: Frame) -> Frame:
        """Carry ``frame`` sent by node ``sender``; return it as received."""
        ...


class BusTransport:
    """Every frame goes over a python-can bus between the two sides of the run.

    ``buses``: one open bus per side (the plant's and the ECU's), both on the same
    channel; ``sides[i]``: the side (0 or 1) of node i. A frame is sent on its
    sender's side and read back on the other; frames read there that are not it (the
    side's own frames echoed by udp_multicast, foreign traffic) are skipped and
    counted in ``skipped``. A frame that does not arrive within ``timeout_s`` raises
    :class:`LockstepError`. Each side sends from one reused message (the bus copies or
    serializes it in ``send``); the frame read back is checked field by field.
    """

    def __init__(self, buses: tuple[can.BusABC, can.BusABC], sides: Sequence[int],
                 timeout_s: float = DEFAULT_RECEIVE_TIMEOUT_S) -> None:
        if len(buses) != 2 or not set(sides) <= {0, 1}:
            raise ValueError("a bus transport has two sides (one bus each); every node is on side 0 or 1")
        self.buses = tuple(buses)
        self.sides = list(sides)
        self.timeout_s = timeout_s
        self.skipped = 0
        outgoing = [FrameMessage(arbitration_id=0, data=b"") for _ in buses]
        #: per node: (send of its side, recv of the other side, the message its side sends)
        self._routes: list[tuple[Callable[[can.Message], None], Callable[[float], can.Message | None], FrameMessage]]
        self._routes = [(self.buses[side].send, self.buses[1 - side].recv, outgoing[side]) for side in self.sides]

    def carry(self, sender: int, frame: Frame) -> Frame:
        send, recv, message = self._routes[sender]
        frame_id, data, extended = frame
        message.arbitration_id, message.dlc, message.is_extended_id = frame_id, len(data), extended
        message.data = data  # type: ignore[assignment]  # bytes: the copy send makes has its own bytearray
        send(message)
        received = recv(0.0)  # in-process buses have delivered it already
        if (received is not None and received.arbitration_id == frame_id and received.data == data
                and received.is_extended_id == extended):
            return frame
        return self._wait_for(frame, recv, received)

    def _wait_for(self, frame: Frame, recv: Callable[[float], can.Message | None],
                  received: can.Message | None) -> Frame:
        """Skip what is not ``frame`` until it arrives (udp_multicast, echoes, foreign frames)."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            if received is not None:
                if Frame.from_message(received) == frame:
                    return frame
                self.skipped += 1
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LockstepError(
                    f"frame 0x{frame.frame_id:X} [{frame.data.hex(' ')}] sent on the bus did not arrive within "
                    f"{self.timeout_s:g} s (frames lost on the bus? udp_multicast on IPv4 loses frames: use the IPv6 "
                    "group); the lock-step run cannot continue")
            received = recv(remaining)


class CycledEcu(Protocol):
    """What the scheduler needs of an ECU node: :class:`~can_io.nodes.ecu.EcuNode`, or another
    implementation of it (the C ECU node, tools/core/c_ecu.py): its next cycle's number, its
    frame reception, its cycle."""

    cycle: int

    def receive(self, key: int, data: bytes, t_us: int) -> object: ...

    def run_cycle(self, t_us: int) -> list[Frame]: ...


class EcuAtCycles:
    """An ECU node (:class:`CycledEcu`) on the scheduler: cycle k at ``phase_us + k * 10 ms``,
    its frames handed to the CAN controller ``output_delay_us`` later."""

    def __init__(self, ecu: CycledEcu, phase_us: int = 0, output_delay_us: int = DEFAULT_ECU_OUTPUT_DELAY_US) -> None:
        _check_delay(output_delay_us)
        self.ecu = ecu
        self.phase_us = phase_us
        self.output_delay_us = output_delay_us
        self.receive = ecu.receive

    def next_activation(self) -> int:
        return self.phase_us + self.ecu.cycle * TS_US

    def activate(self, t_us: int) -> list[tuple[int, Frame]]:
        send_us = t_us + self.output_delay_us
        return [(send_us, frame) for frame in self.ecu.run_cycle(t_us)]


def _check_delay(output_delay_us: int) -> None:
    if not (isinstance(output_delay_us, int) and 0 <= output_delay_us < TS_US):
        raise ValueError(f"ECU output delay {output_delay_us!r} us must be an integer in 0..{TS_US - 1}")


class ScriptedFrames:
    """A node that sends given frames at given times (fault injection: unknown ids,
    bursts, a babbling node); it ignores what it receives."""

    def __init__(self, frames: Sequence[tuple[int, Frame]]) -> None:
        self._frames = sorted(frames, key=lambda item: item[0])
        self._next = 0
        if self._frames and self._frames[0][0] < 0:
            raise ValueError("scripted frames need times >= 0 us")

    def next_activation(self) -> int:
        return self._frames[self._next][0] if self._next < len(self._frames) else NEVER

    def activate(self, t_us: int) -> list[tuple[int, Frame]]:
        out = []
        while self._next < len(self._frames) and self._frames[self._next][0] <= t_us:
            out.append((t_us, self._frames[self._next][1]))
            self._next += 1
        return out

    def receive(self, key: int, data: bytes, t_us: int) -> None:
        pass


@dataclass
class BusStats:
    """What the modelled bus carried: frames, busy time (us), simulated end (us), and
    per identifier the frame count and the longest time from hand-over to the end of
    reception (us)."""

    frames: int = 0
    busy_us: int = 0
    end_us: int = 0
    count_by_id: dict[int, int] = field(default_factory=dict)
    max_latency_us: dict[int, int] = field(default_factory=dict)

    @property
    def load(self) -> float:
        """Bus load: busy time / simulated time."""
        return self.busy_us / self.end_us if self.end_us else 0.0


def _priority(frame: Frame) -> int:
    """Arbitration order (lower wins): the 11 base id bits, then the recessive SRR/IDE
    of an extended frame, then its 18 extension bits."""
    frame_id, _, extended = frame
    if extended:
        return ((frame_id >> 18) << 19) | (1 << 18) | (frame_id & 0x3FFFF)
    return frame_id << 19


def run_lockstep(nodes: Sequence[Node], end_us: int, timing: BitTiming = BitTiming(),
                 transport: Transport | None = None, on_delivery: Callable[[int, Frame], None] | None = None,
                 progress: Callable[[int], None] | None = None, stop: threading.Event | None = None) -> BusStats:
    """Run ``nodes`` on one modelled bus from 0 until ``end_us`` (exclusive).

    ``transport`` None passes frames in memory; ``on_delivery(t_us, frame)`` sees every
    frame at its reception time (the trace); ``progress(t_us)`` is called once per
    simulated second. When ``stop`` is set (SIGINT/SIGTERM) the run ends at the next
    simulated second and its statistics cover the time run (``end_us`` of the result).
    """
    if not (isinstance(end_us, int) and end_us > 0):
        raise ValueError(f"end time {end_us!r} us must be a positive integer")
    carry = None if transport is None else transport.carry
    receivers = [[node.receive for other, node in enumerate(nodes) if other != sender] for sender in range(len(nodes))]
    activations = [(node.next_activation(), index) for index, node in enumerate(nodes)]
    heapq.heapify(activations)
    handed: list[tuple[int, int, int, Frame]] = []  # (t_tx, order, sender, frame): handed over for later
    contending: list[tuple[int, int, int, int, Frame]] = []  # (priority, order, t_tx, sender, frame)
    flight_end, flight_tx, flight_sender, flight_frame = NEVER, 0, 0, Frame(0, b"")  # the frame on the bus
    order = 0
    next_progress = 1_000_000 if progress is not None or stop is not None else NEVER
    push, pop, replace = heapq.heappush, heapq.heappop, heapq.heapreplace
    by_id: dict[int, list[int]] = {}  # frame id -> [frames, worst latency]
    busy_us = 0
    while True:
        t = activations[0][0]
        if handed and handed[0][0] < t:
            t = handed[0][0]
        if flight_end < t:
            t = flight_end
        if t >= end_us:
            break
        if t >= next_progress:
            if stop is not None and stop.is_set():
                end_us = t
                break
            if progress is not None:
                progress(t)
            next_progress = (t // 1_000_000 + 1) * 1_000_000
        if flight_end == t:
            flight_end = NEVER
            frame = flight_frame if carry is None else carry(flight_sender, flight_frame)
            frame_id, data, extended = frame
            key = frame_id | EXTENDED_FLAG if extended else frame_id  # can_io.mailbox.receive_key
            for receive in receivers[flight_sender]:
                receive(key, data, t)
            if on_delivery is not None:
                on_delivery(t, frame)
            counts = by_id.get(frame_id)
            if counts is None:
                counts = by_id[frame_id] = [0, -1]
            counts[0] += 1
            if t - flight_tx > counts[1]:
                counts[1] = t - flight_tx
        while activations[0][0] == t:
            index = activations[0][1]
            node = nodes[index]
            for t_tx, frame in node.activate(t):
                if t_tx == t:
                    push(contending, (_priority(frame), order, t, index, frame))
                elif t_tx > t:
                    push(handed, (t_tx, order, index, frame))
                else:
                    raise ValueError(f"node {index} at {t} us handed over a frame for {t_tx} us, in the past")
                order += 1
            following = node.next_activation()
            if following <= t:
                raise ValueError(f"node {index} asks to run again at {following} us after running at {t} us")
            replace(activations, (following, index))
        while handed and handed[0][0] <= t:
            t_tx, position, sender, frame = pop(handed)
            push(contending, (_priority(frame), position, t_tx, sender, frame))
        if flight_end == NEVER and contending:
            _, _, flight_tx, flight_sender, flight_frame = pop(contending)
            length = timing.duration_us(flight_frame)
            flight_end = t + length
            busy_us += length
    stats = BusStats(end_us=end_us, busy_us=busy_us)
    for frame_id, (count, latency) in by_id.items():
        stats.count_by_id[frame_id], stats.max_latency_us[frame_id] = count, latency
        stats.frames += count
    return stats


def describe_stats(stats: BusStats, names: Mapping[int, str]) -> list[str]:
    """Report lines: bus load and, per message, frames and the worst hand-over-to-reception latency."""
    lines = [f"bus: {stats.frames} frames in {stats.end_us / 1e6:g} s simulated, load {100 * stats.load:.1f} %"]
    for frame_id in sorted(stats.count_by_id):
        name = names.get(frame_id, f"0x{frame_id:X}")
        lines.append(f"  {name:<18} {stats.count_by_id[frame_id]:>7} frames, worst latency "
                     f"{stats.max_latency_us[frame_id]} us")
    return lines
