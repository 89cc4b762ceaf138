"""The plant node: the emulated ladder as the sensor, lever and valve nodes of the bus.

It plays LEVER, ENCODER, STRAIN, GYRO and LENGTHLOAD (transmitters) and VALVE
(the receiver of ValveCommand):

- every sensor message is sampled at ``phase_us + n * cycle`` (its DBC cycle time)
  and transmitted ``jitter`` later, the jitter drawn uniformly from 0..``jitter_us``
  per frame (seeded; the task latency of the sending node). Messages that share a
  sampling instant share one sample of the sensors, and only the channels their
  frames carry are computed (``plant_emulator.sensors.sample_raw``);
- HandLever carries the scripted lever profile at its sampling instant;
- a ValveCommand is applied at its reception time (the plant is integrated up to
  it, then the command changes); the valve amplifier closes (command 0) when no
  valid command arrived within its timeout (3 cycles, checked at every activation);
- the truth (angle, rate, tip deflection, applied command) is recorded every
  ``record_every_us`` at ``k * record_every_us``.

Fault injection (:class:`FrameFault`): within a time window a sensor message can
carry a wrong CRC, a wrong DLC, a repeated or a skipped alive counter, go silent, or
lose each frame with a probability (``loss``: its own random stream per message, seeded).

The node knows no clock and no bus: ``next_activation()`` says when it wants to run,
``activate(t_us)`` returns the frames to send with their transmission times and
``receive(key, data, t_us)`` takes a received frame.
"""
from __future__ import annotations

import heapq
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, Literal

import numpy as np

from can_io.codec import Codec, MessageCodec
from can_io.contract import INPUT_NAMES, dbc_positions, signals_of
from can_io.e2e import COUNTER_MODULUS, E2EStatus
from can_io.mailbox import DEFAULT_TIMEOUT_CYCLES, Mailboxes
from can_io.nodes.controller import VALVE_FULL_RAW
from can_io.nodes.frames import Frame, base_frame
from plant_emulator.lever import LeverProfile, LeverState
from plant_emulator.plant import Plant
from plant_emulator.sensors import CHANNELS, sample_raw

#: the messages the plant node sends, in the order it schedules them (can_io.contract)
SENT_MESSAGES = INPUT_NAMES
VALVE_MESSAGE = "ValveCommand"
FaultKind = Literal["crc", "dlc", "repeat", "skip", "silent", "loss"]
FAULT_KINDS: tuple[FaultKind, ...] = ("crc", "dlc", "repeat", "skip", "silent", "loss")
DEFAULT_RECORD_EVERY_US = 10_000
#: mailbox verdicts whose values are used (E2EStatus.accepted, without its flag arithmetic)
_ACCEPTED: Final = (E2EStatus.OK, E2EStatus.SKIPPED)


@dataclass(frozen=True)
class TxTiming:
    """Schedule of one message: sampled at ``phase_us + n * cycle`` (us), sent up to
    ``jitter_us`` later (uniform, seeded)."""

    phase_us: int
    jitter_us: int = 0


#: Default schedule (derived, our choice): the sensor nodes sample on a common clock
#: 1 ms before the ECU's latch (at 9 ms of each 10 ms ECU cycle), the lever 2 ms before
#: it. A shared sampling instant costs one sensor sample; spread the phases to model
#: independent node clocks.
DEFAULT_TIMING: Mapping[str, TxTiming] = MappingProxyType({
    "TipGyro": TxTiming(9_000), "StrainGauge": TxTiming(9_000), "AngleEncoder": TxTiming(9_000),
    "HandLever": TxTiming(8_000), "LengthLoad": TxTiming(9_000),
})


@dataclass(frozen=True)
class FrameFault:
    """Frames of ``message`` sampled in [start_us, end_us) (end None: to the end) are
    sent with a wrong CRC (``crc``), one byte short (``dlc``), the previous alive
    counter (``repeat``), the counter advanced by 2 (``skip``), not at all (``silent``), or
    lost on the bus with probability ``rate`` each (``loss``: the counter advances, as the
    frame was sent; the draws come from the message's own stream, seeded by the node's seed
    and the message's name, one draw a frame in the window, so a frame lost at a rate is
    lost at every higher rate). ``rate`` (0..1) is read for ``loss`` only."""

    message: str
    kind: FaultKind
    start_us: int
    end_us: int | None = None
    rate: float = 1.0

    def active(self, t_us: int) -> bool:
        return self.start_us <= t_us and (self.end_us is None or t_us < self.end_us)


@dataclass(frozen=True, eq=False)
class PlantTrajectory:
    """Truth every ``record_every_us``: t_us, phi (rad), dphi (rad/s), v (tip
    deflection, m), command (valve, -1..1, as applied), lever (-1..1), deadman."""

    t_us: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    v: np.ndarray
    command: np.ndarray
    lever: np.ndarray
    deadman: np.ndarray

    def __len__(self) -> int:
        return len(self.t_us)

    def identical(self, other: PlantTrajectory) -> bool:
        """True when both trajectories are equal to the bit."""
        return all(np.array_equal(getattr(self, name), getattr(other, name))
                   for name in ("t_us", "phi", "dphi", "v", "command", "lever", "deadman"))


def check_timing(codec: MessageCodec, timing: TxTiming) -> None:
    """Refuse a schedule outside the message's cycle (its DBC cycle time): the phase
    must lie in it, and the jitter below it so that frames keep their order. ValueError
    naming message, value and allowed range."""
    cycle_us = codec.cycle_time_us
    if not (isinstance(timing.phase_us, int) and 0 <= timing.phase_us < cycle_us):
        raise ValueError(f"{codec.name}: phase {timing.phase_us!r} us must be an integer in 0..{cycle_us - 1} "
                         f"(inside the message's {cycle_us} us cycle)")
    if not (isinstance(timing.jitter_us, int) and 0 <= timing.jitter_us < cycle_us):
        raise ValueError(f"{codec.name}: jitter {timing.jitter_us!r} us must be an integer in 0..{cycle_us - 1} "
                         f"(below the {cycle_us} us cycle, so frames stay in order)")


class _Source:
    """Transmission state of one message. Its signals, in the DBC's order, carry the
    plant values the bus contract names (``can_io.contract.InputSignal.plant_value``):
    ``channels``, sensor channels of ``plant_emulator.sensors``, or ``lever_fields``,
    positions in ``plant_emulator.lever.LeverState`` (the other one is None)."""

    def __init__(self, codec: Codec, name: str, timing: TxTiming, faults: Sequence[FrameFault], seed: int) -> None:
        self.codec = codec[name]
        self.name = name
        self.frame_id, self.encode = self.codec.frame_id, self.codec.encode
        signals = signals_of(name)
        values = [signals[i].plant_value for i in
                  dbc_positions(name, self.codec.signal_names, tuple(signal.signal for signal in signals))]
        self.channels: tuple[str, ...] | None = None
        self.lever_fields: tuple[int, ...] | None = None
        if all(value in CHANNELS for value in values):
            self.channels = tuple(values)
        elif all(value in LeverState._fields for value in values):
            self.lever_fields = tuple(LeverState._fields.index(value) for value in values)
        else:
            raise ValueError(f"{name}: the bus contract's plant values {values} are neither all sensor channels "
                             f"({', '.join(CHANNELS)}) nor all lever fields ({', '.join(LeverState._fields)})")
        self.cycle_us = self.codec.cycle_time_us
        check_timing(self.codec, timing)
        self.timing = timing
        self.faults = [fault for fault in faults if fault.message == name]
        self.loss = random.Random(f"ladder-plant-node-loss:{seed}:{name}")  # the loss draws of this message
        self.counter = 0
        self.next_us = timing.phase_us


class PlantNode:
    """Plant emulator + scripted lever as bus nodes (see the module docstring).

    ``plant``: the emulator at its start state (disturbances already scheduled);
    ``timing``: message name -> :class:`TxTiming` (missing messages take
    :data:`DEFAULT_TIMING`); ``seed``: the jitter and loss streams; ``faults``: injected frame
    faults; ``valve_timeout_cycles``: ValveCommand cycles without a valid frame
    before the valve closes.
    """

    def __init__(self, plant: Plant, lever: LeverProfile, codec: Codec,
                 timing: Mapping[str, TxTiming] | None = None, seed: int = 0,
                 faults: Sequence[FrameFault] = (), valve_timeout_cycles: int = DEFAULT_TIMEOUT_CYCLES,
                 record_every_us: int = DEFAULT_RECORD_EVERY_US) -> None:
        timing = {**DEFAULT_TIMING, **(timing or {})}
        names = SENT_MESSAGES
        unknown = sorted(set(timing) - set(names))
        if unknown:
            raise ValueError(f"timing for {unknown}: the plant node sends only {', '.join(names)}")
        for fault in faults:
            if fault.message not in names:
                raise ValueError(f"fault on {fault.message!r}: the plant node sends only {', '.join(names)}")
            if fault.kind not in FAULT_KINDS:
                raise ValueError(f"fault kind {fault.kind!r}: choose one of {', '.join(FAULT_KINDS)}")
            if not 0.0 <= fault.rate <= 1.0:
                raise ValueError(f"fault on {fault.message!r}: loss rate {fault.rate!r} must lie in 0..1")
        if not (isinstance(record_every_us, int) and record_every_us > 0):
            raise ValueError(f"record_every_us = {record_every_us!r} must be a positive integer (us)")
        self.plant = plant
        self.lever = lever
        self.codec = codec
        self._sources = [_Source(codec, name, timing[name], faults, seed) for name in names]
        #: sources due together (indices in pop order) -> the channels to sample, and per
        #: source its positions in them (None: the lever)
        self._plans: dict[tuple[int, ...], tuple[tuple[str, ...], list[tuple[_Source, tuple[int, ...] | None]]]] = {}
        self._jitter = random.Random(f"ladder-plant-node-jitter:{seed}")
        self.valve = Mailboxes(codec, [VALVE_MESSAGE], valve_timeout_cycles)
        self._valve_id = codec[VALVE_MESSAGE].frame_id
        self._valve_box = self.valve.boxes[VALVE_MESSAGE]
        self._command_index = self._valve_box.codec.signal_names.index("Valve_Command")
        self.valve_closures = 0  # times the valve closed for want of a fresh command
        self.tx_ids = frozenset(source.codec.frame_id for source in self._sources)
        self._record_every_us = record_every_us
        self._next_record_us = 0
        self._records: list[tuple] = []
        self._events = [(source.next_us, index) for index, source in enumerate(self._sources)]
        heapq.heapify(self._events)

    # -- scheduling ---------------------------------------------------------------------
    def next_activation(self) -> int:
        """Time (us) of the node's next sampling or recording instant."""
        return min(self._events[0][0], self._next_record_us)

    def activate(self, t_us: int) -> list[tuple[int, Frame]]:
        """Run everything due at ``t_us``: record, sample, and return (transmission time, frame) pairs."""
        plant = self.plant
        if plant.command != 0.0 and not self._valve_box.is_fresh(t_us):
            self._advance_to(t_us)
            plant.set_command(0.0)
            self.valve_closures += 1
        if self._next_record_us <= t_us:
            self._advance_to(t_us)
            lever = self.lever.at(t_us)
            self._records.append((t_us, plant.phi, plant.dphi, plant.tip_deflection, plant.command,
                                  lever.position, lever.deadman))
            self._next_record_us += self._record_every_us
        events, all_sources = self._events, self._sources
        due = []  # a source more than a cycle late is due more than once (real-time catch-up)
        while events[0][0] <= t_us:
            index = events[0][1]
            source = all_sources[index]
            source.next_us += source.cycle_us
            heapq.heapreplace(events, (source.next_us, index))
            due.append(index)
        if not due:
            return []
        key = tuple(due)
        channels, sources = self._plans.get(key) or self._plan(key)
        if channels:
            self._advance_to(t_us)
            readings = sample_raw(plant, channels)
        out: list[tuple[int, Frame]] = []
        for source, positions in sources:
            if positions is None:
                lever = self.lever.at(t_us)
                frame = self._transmit(source, [int(lever[field]) for field in source.lever_fields or ()], t_us)
            else:
                frame = self._transmit(source, [readings[position] for position in positions], t_us)
            if frame is not None:
                jitter = source.timing.jitter_us
                out.append((t_us + self._jitter.randint(0, jitter) if jitter else t_us, frame))
        return out

    def _plan(self, due: tuple[int, ...]) -> tuple[tuple[str, ...], list[tuple[_Source, tuple[int, ...] | None]]]:
        """The channels the sources ``due`` need, and where each finds its values."""
        sources = [self._sources[index] for index in due]
        channels = tuple(dict.fromkeys([channel for source in sources for channel in source.channels or ()]))
        plan = channels, [(source, None if source.channels is None else tuple(map(channels.index, source.channels)))
                          for source in sources]
        self._plans[due] = plan
        return plan

    def _transmit(self, source: _Source, values: list[int], t_us: int) -> Frame | None:
        counter = source.counter
        if not source.faults:
            source.counter = (counter + 1) % COUNTER_MODULUS
            return base_frame(source.frame_id, source.encode(values, counter))
        active = next((f for f in source.faults if f.active(t_us)), None)
        if active is not None and active.kind == "loss":
            source.counter = (counter + 1) % COUNTER_MODULUS
            if source.loss.random() < active.rate:
                return None
            return base_frame(source.frame_id, source.encode(values, counter))
        fault = None if active is None else active.kind
        if fault == "silent":
            return None
        if fault == "repeat":
            counter = (counter - 1) % COUNTER_MODULUS
        else:
            source.counter = (counter + (2 if fault == "skip" else 1)) % COUNTER_MODULUS
        data = source.encode(values, counter)
        if fault == "crc":
            data = bytes((data[0] ^ 0x5A,)) + data[1:]
        elif fault == "dlc":
            data = data[:-1]
        return base_frame(source.frame_id, data)

    # -- reception ----------------------------------------------------------------------
    def receive(self, key: int, data: bytes, t_us: int) -> None:
        """A frame received at ``t_us`` by its receive key (``can_io.mailbox.receive_key``): a
        valid ValveCommand takes effect now."""
        if key != self._valve_id:
            self.valve.receive(key, data, t_us)  # counted by kind: ignored, unknown, extended, ...
            return
        self._advance_to(t_us)
        box = self._valve_box
        if box.receive(data, t_us) in _ACCEPTED and box.values is not None:
            self.plant.set_command(box.values[self._command_index] / VALVE_FULL_RAW)

    def _advance_to(self, t_us: int) -> None:
        dt = t_us - self.plant.t_us
        if dt > 0:
            self.plant.advance(dt)

    # -- results ------------------------------------------------------------------------
    def trajectory(self) -> PlantTrajectory:
        """The truth recorded so far."""
        columns = list(zip(*self._records)) or [()] * 7
        t_us, phi, dphi, v, command, lever, deadman = columns
        return PlantTrajectory(
            t_us=np.array(t_us, dtype=np.int64), phi=np.array(phi, dtype=float), dphi=np.array(dphi, dtype=float),
            v=np.array(v, dtype=float), command=np.array(command, dtype=float), lever=np.array(lever, dtype=float),
            deadman=np.array(deadman, dtype=bool),
        )
