"""The ECU node: the MCU's 10 ms cycle around a controller cycle.

``receive(key, data, t_us)`` files every frame into the ECU's mailboxes (E2E
checks, error counters; see ``can_io.mailbox``). ``run_cycle(t_us)`` is cycle k:

1. latch the mailboxes at ``t_us`` (the start of the cycle);
2. step the controller cycle on the snapshot;
3. return the cycle's frames, all with alive counter k mod 16, in priority order:
   ValveCommand (Q15 command, low 16 bits of k, alive counters of the latched input
   frames), EcuStatus (control law, state machine state, observer variant, per-input
   timeout bits from the latch, schedule clamp, saturation flag and count, the fault
   code bits, low 16 bits of k), EcuDiagObserver, EcuDiagReference, EcuDiagControl
   (the controller's diagnostics, saturated to the signals' bits; 0 where it gives none).

Which value goes into which signal is the bus contract, ``can_io.contract``; the node
checks at start that the DBC has exactly the contract's signals, in any order.

The node knows no clock and no bus: the lock-step scheduler, the real-time loop or
a test calls it. Frames that are not inputs of the ECU (error, remote, 29-bit and FD
frames, unknown ids, its own frames echoed back) are counted by kind, never fatal, and
never reach a mailbox; nothing a frame contains can crash the node.

:class:`IdentificationCycle` is the ECU's identification mode (Status_Mode 3,
``--mode identify``): a controller cycle around another one whose valve command it replaces
by the identification experiment's (firmware_ref.identification).
"""
from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from can_io.codec import Codec, MessageCodec
from can_io.contract import DIAGNOSTICS, DIAGNOSTIC_MESSAGES, INPUT_NAMES, dbc_positions, outputs_of
from can_io.e2e import COUNTER_MODULUS, E2EStatus
from can_io.mailbox import DEFAULT_TIMEOUT_CYCLES, Mailboxes, Snapshot
from can_io.nodes.controller import STATE_CODES, VALVE_RAW_RANGE, ControllerCycle, CycleOutputs, Scalings
from can_io.nodes.frames import Frame, base_frame
from firmware_ref.fixed.state_machine import FAULT_BITS
from firmware_ref.identification import ExperimentConfig, IdentifyMode, experiment_words

NODE = "ECU"
#: the values ``run_cycle`` computes per cycle, in this order, by their contract source
#: (``can_io.contract.OutputSignal``: source, item); each message picks its signals from them
CYCLE_VALUES = (("valve_command", ""), ("cycle", ""), *[("counter", name) for name in INPUT_NAMES],
                ("mode", ""), ("state", ""), ("observer", ""), *[("timeout", name) for name in INPUT_NAMES],
                ("schedule_clamped", ""), ("saturated", ""), ("saturation_count", ""),
                *[("fault_code", name) for name in FAULT_BITS])

#: Status_Mode of the identification mode (dbc/ladder.dbc: 3 "Identify")
IDENTIFY_MODE_CODE = 3
#: the lever counts as at rest within this many raw steps of 0 (0.001 each: 5 % of full lever);
#: beyond, the operator is moving it and the experiment stops
LEVER_REST_RAW = 50


class Latched(Protocol):
    """Where a cycle's snapshot comes from (:class:`~can_io.mailbox.Mailboxes`)."""

    def latch(self, now_us: int) -> Snapshot: ...


@dataclass(frozen=True)
class CycleRecord:
    """What cycle ``k`` latched at ``t_us`` and what the controller returned."""

    k: int
    t_us: int
    snapshot: Snapshot
    outputs: CycleOutputs


def _picker(message: MessageCodec) -> operator.itemgetter:
    """Picks the message's signals, in the DBC's order, from the :data:`CYCLE_VALUES` row."""
    signals = outputs_of(message.name)
    positions = dbc_positions(message.name, message.signal_names, tuple(signal.signal for signal in signals))
    return operator.itemgetter(*[CYCLE_VALUES.index((signals[i].source, signals[i].item)) for i in positions])


class EcuNode:
    """ECU node around ``controller`` (see the module docstring).

    ``timeout_cycles``: an input is stale after this many of its cycle times without
    a valid frame. ``keep_history``: keep a :class:`CycleRecord` of every cycle in
    ``history`` (for tests and analysis; memory grows with the run).
    """

    def __init__(self, codec: Codec, controller: ControllerCycle, timeout_cycles: int = DEFAULT_TIMEOUT_CYCLES,
                 keep_history: bool = False) -> None:
        self.codec = codec
        self.controller = controller
        self._mailboxes = Mailboxes.for_node(codec, NODE, timeout_cycles)
        #: what each cycle latches: the mailboxes (trace replay puts recorded latches here)
        self.inputs: Latched = self._mailboxes
        if set(self._mailboxes.boxes) != set(INPUT_NAMES):
            raise ValueError(f"the DBC routes {sorted(self._mailboxes.boxes)} to the {NODE}; the bus contract "
                             f"(can_io/contract.py) has exactly {sorted(INPUT_NAMES)}")
        self.tx_ids = frozenset(message.frame_id for message in codec if NODE in message.senders)
        self.cycle = 0
        self.keep_history = keep_history
        self.history: list[CycleRecord] = []
        valve, status = codec["ValveCommand"], codec["EcuStatus"]
        self._valve = (valve.frame_id, valve.encode, _picker(valve))
        self._status = (status.frame_id, status.encode, _picker(status))
        self._fault_bits = tuple(FAULT_BITS.values())
        self._no_faults = (0,) * len(FAULT_BITS)
        self._state_codes = dict(STATE_CODES)
        self._inputs = INPUT_NAMES
        self._saturation_count_mask = status.raw_ranges["Status_SaturationCount"][1]
        cycle_masks = {message.raw_ranges[signal.signal][1] for message in (valve, status)
                       for signal in outputs_of(message.name) if signal.source == "cycle"}
        if len(cycle_masks) != 1:
            raise ValueError("the DBC's cycle-number signals of ValveCommand and EcuStatus differ in width; "
                             "they carry the same low bits of k: give them the same length in dbc/ladder.dbc")
        self._cycle_mask = cycle_masks.pop()
        #: per diagnostic message: (frame id, encoder, [(signal, low, high)])
        self._diagnostics: list[tuple[int, Callable[[Sequence[int], int], bytes], list[tuple[str, int, int]]]] = []
        for message in [codec[name] for name in DIAGNOSTIC_MESSAGES]:
            dbc_positions(message.name, message.signal_names,  # the DBC and the contract name the same signals
                          tuple(diagnostic.signal for diagnostic in DIAGNOSTICS if diagnostic.message == message.name))
            self._diagnostics.append((message.frame_id, message.encode,
                                      [(name, *message.raw_ranges[name]) for name in message.signal_names]))

    def receive(self, key: int, data: bytes, t_us: int) -> E2EStatus | None:
        """One received frame at ``t_us`` (us), by its receive key (``can_io.mailbox.receive_key``:
        a classic data frame's is its 11-bit id); its E2E verdict, None when it is not an input."""
        return self._mailboxes.receive(key, data, t_us)

    def run_cycle(self, t_us: int) -> list[Frame]:
        """Cycle k at ``t_us``: latch, step, and the frames to send (in priority order)."""
        k = self.cycle
        snapshot = self.inputs.latch(t_us)
        out = self.controller.step(snapshot)
        fields: tuple[object, ...] = out  # a firmware bug can return anything: checked before use
        command = fields[0]  # valve_command
        low, high = VALVE_RAW_RANGE
        if not (isinstance(command, int) and low <= command <= high):
            raise ValueError(f"controller cycle {k}: valve command {command!r} is not a Q15 integer")
        self.cycle = k + 1
        if self.keep_history:
            self.history.append(CycleRecord(k, t_us, snapshot, out))
        alive = k % COUNTER_MODULUS
        counters, fresh, inputs = snapshot.counters, snapshot.fresh, self._inputs
        valve_id, valve_encode, valve_pick = self._valve
        status_id, status_encode, status_pick = self._status
        fault = out.fault_code
        faults = [1 if fault & bit else 0 for bit in self._fault_bits] if fault else self._no_faults
        row = (command, k & self._cycle_mask, *[counters[name] or 0 for name in inputs],  # CYCLE_VALUES
               out.mode, self._state_codes[out.state], out.observer, *[0 if fresh[name] else 1 for name in inputs],
               1 if out.schedule_clamped else 0, 1 if out.saturated else 0,
               out.saturation_count & self._saturation_count_mask, *faults)
        frames = [base_frame(valve_id, valve_encode(valve_pick(row), alive)),
                  base_frame(status_id, status_encode(status_pick(row), alive))]
        get = out.diagnostics.get
        for frame_id, encode, signals in self._diagnostics:  # each value saturated to its signal's bits
            frames.append(base_frame(frame_id, encode(
                [value if low <= (value := get(name, 0)) <= high else (low if value < low else high)
                 for name, low, high in signals], alive)))
        return frames

    def frame_counts(self) -> dict[str, int]:
        """Received frames by kind, in the order they are classified (docs/can.md, "Frame
        acceptance"): accepted; the frames that reached no mailbox (error, remote, extended,
        fd, unknown_id, ignored); the E2E verdicts summed over the inputs (dlc, crc,
        counter_repeat, counter_skip, frames_lost); stale: latches that found an input not
        fresh, summed over the inputs (an input never received counts from cycle 0)."""
        boxes = self._mailboxes.boxes.values()
        totals = {"accepted": sum([box.accepted for box in boxes])}
        totals.update(self._mailboxes.rejected_counts())
        for kind in ("dlc", "crc", "counter_repeat", "counter_skip", "frames_lost"):
            totals[kind] = sum([getattr(box.errors, kind) for box in boxes])
        totals["stale"] = sum([box.stale_latches for box in boxes])
        return totals


class IdentificationCycle:
    """The identification mode around ``inner``, a controller cycle run with the law off.

    Every cycle ``inner`` runs on the snapshot (its state machine: INIT, STANDBY, ACTIVE,
    FAULT; its estimators keep tracking), then :class:`~firmware_ref.identification.IdentifyMode`
    decides the valve word, which replaces ``inner``'s: the experiment runs while ``inner`` is
    ACTIVE (for the fixed-point cycle: the deadman pressed and no fault; an input timeout is a
    fault after its stale limit), the latched HandLever frame is fresh with the deadman
    pressed and the lever within :data:`LEVER_REST_RAW` of rest. The experiment starts at a
    deadman press, from ``plan(length_m, payload_kg, angle_deg)`` of the latched LengthLoad and
    AngleEncoder values (m, kg, deg). Its end, or any of these conditions lost, ramps the
    command to 0 (firmware_ref.identification.RAMP_STEP per cycle) and holds it there until the
    deadman is released and pressed again. The outputs are ``inner``'s (state, faults,
    diagnostics) with the valve word and Status_Mode :data:`IDENTIFY_MODE_CODE`.
    """

    def __init__(self, codec: Codec, inner: ControllerCycle,
                 plan: Callable[[float, float, float], ExperimentConfig]) -> None:
        self.inner = inner
        self.plan = plan
        self.mode = IdentifyMode()
        self._scalings = Scalings(codec)
        #: the experiment's configuration at its latest start (None before the first)
        self.config: ExperimentConfig | None = None
        self.label = f"identification mode around {getattr(inner, 'label', type(inner).__name__)}"

    @property
    def state(self) -> str:
        """The inner cycle's state machine state (a key of STATE_CODES)."""
        return str(getattr(self.inner, "state", "ACTIVE"))

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        """One cycle: ``inner``'s outputs with the identification mode's valve word."""
        out = self.inner.step(snapshot)
        values = snapshot.values
        deadman = snapshot.fresh["HandLever"] and values.get("Lever_Deadman", 0) == 1
        go = deadman and out.state == "ACTIVE" and abs(values.get("Lever_Position", 0)) <= LEVER_REST_RAW
        command = self.mode.step(go, deadman, lambda: self._start(values))
        return out._replace(valve_command=command, mode=IDENTIFY_MODE_CODE)

    def _start(self, values: dict[str, int]) -> tuple[int, ...]:
        physical = self._scalings.physical
        self.config = self.plan(physical(values, "LengthLoad_LadderLength"), physical(values, "LengthLoad_CageLoad"),
                                physical(values, "Encoder_RaiseAngle"))
        return experiment_words(self.config)
