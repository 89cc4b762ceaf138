"""The controller cycle the ECU node runs: latched raw inputs in, raw outputs out.

A :class:`ControllerCycle` is anything with ``step(snapshot) -> CycleOutputs``,
called once per 10 ms ECU cycle with the mailbox snapshot latched at the start of
the cycle (``can_io.mailbox.Snapshot``: raw signal integers of the latest valid
frames, freshness flags, latched alive counters). It returns the raw valve command
(Q15), the status fields it owns and the diagnostic signals in DBC raw units.

Two adapters:

- :class:`FixedCycle`: the bit-exact fixed-point firmware cycle
  ``firmware_ref.fixed.cycle.step(state, inputs) -> (state, outputs)`` on raw
  integers, with its state machine (INIT, STANDBY, ACTIVE, FAULT); what the ECU
  runs unless told otherwise.
- :class:`DesignCycle`: the floating-point design controller behind a raw ->
  physical conversion (the DBC's factor and offset), the valve command rounded to
  Q15. It has no state machine of its own, so the adapter supplies a minimal one in
  the firmware's vocabulary (:data:`DESIGN_GUARD_STATES`): INIT until every input has
  arrived and is fresh, ACTIVE while they are, FAULT when one goes stale (the valve
  command ramps to 0 at the design's off-ramp rate, full stroke in 0.2 s); the
  controller restarts as soon as all inputs are fresh again. It has no STANDBY and no
  fault code.

Which signal feeds which input, and which output goes into which diagnostic signal,
is the bus contract (``can_io.contract``); both adapters read it.
"""
from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, NamedTuple, Protocol

from can_io.codec import Codec
from can_io.contract import DIAGNOSTICS, INPUT_MESSAGES, INPUT_NAMES, INPUT_SIGNALS, dbc_positions, signals_of
from can_io.mailbox import Snapshot
from firmware_ref.design.controller import OFF_RAMP_PER_S, ControlOutput, ControllerConfig, DesignController, Measurements
from firmware_ref.design.schedule import Axis, Schedule
from firmware_ref.fixed import cycle as fixed_cycle
from firmware_ref.fixed.calibration import DEFAULT as DEFAULT_CALIBRATION
from firmware_ref.fixed.calibration import Calibration
from firmware_ref.fixed.ops import shr_round
from firmware_ref.fixed.state_machine import MODE_NAMES

VALVE_FULL_RAW = 1 << 15
VALVE_RAW_RANGE = (-VALVE_FULL_RAW, VALVE_FULL_RAW - 1)
#: Status_Mode values of the DBC: the control law
MODE_CODES: Mapping[str, int] = MappingProxyType({"off": 0, "feedforward": 1, "full": 2})
#: Status_State values of the DBC: the firmware state machine's modes (state_machine.MODE_NAMES)
STATE_CODES: Mapping[str, int] = MappingProxyType({"INIT": 0, "STANDBY": 1, "ACTIVE": 2, "FAULT": 3})
#: Status_Observer values of the DBC: the disturbance observer variant
OBSERVER_CODES: Mapping[str, int] = MappingProxyType({"mimo": 0, "paper": 1})
#: states of the design adapter's guard: waiting for inputs, running, inputs lost (ramping to 0)
DESIGN_GUARD_STATES = ("INIT", "ACTIVE", "FAULT")
_NO_DIAGNOSTICS: Mapping[str, int] = MappingProxyType({})


class CycleOutputs(NamedTuple):
    """One cycle's results, raw integers as the ECU sends them.

    valve_command: Q15 (1 = full valve), -32768..32767; mode: Status_Mode, the control
    law (0 off, 1 feedforward, 2 full); schedule_clamped: length or load outside the
    gain-schedule grid; saturated: a fixed-point saturation in this cycle;
    saturation_count: saturations since the start; diagnostics: DBC signal name -> raw
    value for the EcuDiag* messages (the ECU node saturates them to the signal's bits);
    state: the state machine's state after this cycle, a key of :data:`STATE_CODES`
    (Status_State); fault_code: its latched fault bits (firmware_ref.fixed.state_machine
    FAULT_BITS; the Status_Fault* signals); observer: Status_Observer.
    """

    valve_command: int
    mode: int
    schedule_clamped: bool = False
    saturated: bool = False
    saturation_count: int = 0
    diagnostics: Mapping[str, int] = _NO_DIAGNOSTICS
    state: str = "ACTIVE"
    fault_code: int = 0
    observer: int = 0


class ControllerCycle(Protocol):
    """One controller cycle on the latched inputs; pure apart from its own state."""

    def step(self, snapshot: Snapshot) -> CycleOutputs: ...


def to_raw(value: float, scale: float, low: int, high: int) -> int:
    """``value / scale`` rounded half up and saturated to ``low..high``."""
    return min(high, max(low, math.floor(value / scale + 0.5)))


class Scalings:
    """DBC factor, offset and raw range of every signal (raw <-> physical)."""

    def __init__(self, codec: Codec) -> None:
        self.signals: dict[str, tuple[float, float, int, int]] = {}
        for message in codec:
            signals = {signal.name: signal for signal in message.message.signals}
            for name, (low, high) in message.raw_ranges.items():
                self.signals[name] = (float(signals[name].scale), float(signals[name].offset), low, high)

    def physical(self, values: Mapping[str, int], name: str) -> float:
        scale, offset, _, _ = self.signals[name]
        return values[name] * scale + offset

    def raw(self, name: str, value: float) -> int:
        scale, offset, low, high = self.signals[name]
        return to_raw(value - offset, scale, low, high)


class DesignCycle:
    """The float design controller as a controller cycle (see the module docstring)."""

    def __init__(self, codec: Codec, config: ControllerConfig = ControllerConfig(),
                 schedule: Schedule | None = None) -> None:
        self.config = config
        self._scalings = Scalings(codec)
        self._controller = DesignController(config, schedule)
        self._schedule = self._controller.schedule
        self._ramp_step_raw = math.floor(OFF_RAMP_PER_S * self._schedule.ts_s * VALVE_FULL_RAW)
        self._command_raw = 0
        self._law, self._observer = MODE_CODES[config.mode], OBSERVER_CODES[config.observer]
        self.state = DESIGN_GUARD_STATES[0]
        by_input = {signal.design_input: signal for signal in INPUT_SIGNALS}
        if set(by_input) != set(Measurements._fields):
            raise RuntimeError(f"firmware_ref.design.controller.Measurements has the fields {Measurements._fields}, "
                               f"the bus contract feeds {tuple(by_input)}: update can_io/contract.py")
        #: per Measurements field: (signal, DBC physical -> SI factor; None: a switch)
        self._measurement_plan = tuple((by_input[name].signal, by_input[name].to_design)
                                       for name in Measurements._fields)
        #: per diagnostic signal: (signal, ControlOutput field, its element or -1, factor to the DBC unit)
        self._diagnostic_plan = tuple((d.signal, d.design_output, d.design_index, d.from_design) for d in DIAGNOSTICS)

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        """One cycle: the design controller when every input is fresh, else the ramp to 0."""
        if not all(snapshot.fresh[name] for name in INPUT_NAMES):
            if self.state == "ACTIVE":
                self.state = "FAULT"
            self._command_raw -= max(-self._ramp_step_raw, min(self._ramp_step_raw, self._command_raw))
            return CycleOutputs(self._command_raw, self._law, state=self.state, observer=self._observer)
        if self.state == "FAULT":  # back from a loss: start again from the measured state
            self._controller = DesignController(self.config, self._schedule)
        self.state = "ACTIVE"
        values = snapshot.values
        out = self._controller.step(self._measurements(values))
        self._command_raw = to_raw(out.u, 1.0 / VALVE_FULL_RAW, *VALVE_RAW_RANGE)
        length_raw, payload_raw = values["LengthLoad_LadderLength"], values["LengthLoad_CageLoad"]
        return CycleOutputs(
            valve_command=self._command_raw,
            mode=self._law,
            schedule_clamped=_outside(self._schedule.length_axis, length_raw)
            or _outside(self._schedule.payload_axis, payload_raw),
            diagnostics=self._diagnostics(out),
            state=self.state,
            observer=self._observer,
        )

    def _measurements(self, values: Mapping[str, int]) -> Measurements:
        physical = self._scalings.physical
        return Measurements._make([values[signal] == 1 if to_si is None else physical(values, signal) * to_si
                                   for signal, to_si in self._measurement_plan])

    def _diagnostics(self, out: ControlOutput) -> dict[str, int]:
        raw = self._scalings.raw
        return {signal: raw(signal, _element(getattr(out, field), index) * scale)
                for signal, field, index, scale in self._diagnostic_plan}


def _element(value: Any, index: int) -> float:
    """``value`` (a number), or its element ``index`` (a tuple) when ``index`` >= 0."""
    return float(value[index] if index >= 0 else value)


def _outside(axis: Axis, raw: int) -> bool:
    return not axis.origin_raw <= raw <= axis.node_raw(axis.count - 1)


class FixedCycle:
    """The fixed-point firmware cycle (``firmware_ref.fixed.cycle``) as a controller cycle.

    The latched raw values go in unchanged (0 for a message never received, with its
    fresh flag 0); the cycle's own state machine (``firmware_ref.fixed.state_machine``:
    INIT, STANDBY, ACTIVE, FAULT) decides what to do with stale or implausible inputs.
    Its diagnostics are requantized to the DBC scalings in integers (``can_io.contract.DIAGNOSTICS``).
    ``calibration``: the table values it runs on (``firmware_ref.fixed.calibration``; default:
    the committed tables). ``implementation``: another implementation of the same cycle,
    made with the law and observer codes of ``config`` (``implementation(law, observer)``),
    that keeps its own state and is called ``cycle(inputs) -> outputs`` (the C twin:
    tools/core/c_cycle.py), run instead of ``firmware_ref.fixed.cycle.step``.
    """

    def __init__(self, codec: Codec, config: ControllerConfig = ControllerConfig(),
                 calibration: Calibration = DEFAULT_CALIBRATION,
                 implementation: Callable[[int, int], Callable[[fixed_cycle.Inputs], fixed_cycle.Outputs]]
                 | None = None) -> None:
        if config.fixed_k3 is not None:
            raise ValueError("the fixed-point cycle has no fixed_k3 option: its gain is scheduled; "
                             "use the design controller for gain studies")
        fields = fixed_cycle.Inputs._fields
        #: one cycle's row: each input message's latched values in the DBC's order, then the fresh flags
        row: list[str] = []
        self._latched_plan: list[tuple[str, tuple[int, ...]]] = []  # (message, its values before any frame)
        for message in INPUT_NAMES:
            names = codec[message].signal_names
            dbc_positions(message, names, tuple(signal.signal for signal in signals_of(message)))  # the same signals
            row.extend(names)
            self._latched_plan.append((message, (0,) * len(names)))
        self._fresh_messages = INPUT_NAMES
        row.extend(message.fresh for message in INPUT_MESSAGES)
        field_of = {signal.cycle_input: signal.signal for signal in INPUT_SIGNALS}
        field_of.update((message.fresh, message.fresh) for message in INPUT_MESSAGES)
        if sorted(field_of) != sorted(fields):
            raise RuntimeError(f"firmware_ref.fixed.cycle.Inputs has the fields {fields}, the bus contract "
                               f"feeds {tuple(field_of)}: update can_io/contract.py")
        self._pick_inputs = operator.itemgetter(*[row.index(field_of[name]) for name in fields])
        self._mode_names: tuple[str, ...] = tuple(MODE_NAMES)
        if dict(zip(self._mode_names, range(len(self._mode_names)))) != STATE_CODES:
            raise RuntimeError(f"state_machine.MODE_NAMES {self._mode_names} differ from the DBC's Status_State "
                               f"values {dict(STATE_CODES)}: update STATE_CODES and dbc/ladder.dbc together")
        law = {"off": fixed_cycle.LAW_OFF, "feedforward": fixed_cycle.LAW_FEEDFORWARD, "full": fixed_cycle.LAW_FULL}
        observer = {"mimo": fixed_cycle.OBSERVER_MIMO, "paper": fixed_cycle.OBSERVER_PAPER}
        self.config = config
        self._state = fixed_cycle.initial_state(law[config.mode], observer[config.observer], calibration)
        self._cycle = None if implementation is None else implementation(self._state.law, self._state.observer)
        #: what runs the cycle, for reports: "FixedCycle", or "FixedCycle: <the implementation's label>"
        self.label = ("FixedCycle" if implementation is None
                      else f"FixedCycle: {getattr(implementation, 'label', type(self._cycle).__name__)}")
        self._law, self._observer = MODE_CODES[config.mode], OBSERVER_CODES[config.observer]
        self.state = self._mode_names[self._state.mode]
        outputs = fixed_cycle.Outputs._fields
        #: (signal, index in Outputs, multiplier, shift) of each diagnostic
        self._diagnostic_plan = tuple((d.signal, outputs.index(d.fixed_output), d.multiplier, d.shift)
                                      for d in DIAGNOSTICS)

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        """One firmware cycle on the latched raw inputs."""
        latched, fresh = snapshot.latched, snapshot.fresh
        row: list[int] = []
        for message, before_any in self._latched_plan:  # decoded fields always fit their raw words
            row.extend(latched.get(message, before_any))
        for message in self._fresh_messages:
            row.append(1 if fresh[message] else 0)
        inputs = fixed_cycle.Inputs(*self._pick_inputs(row))
        if self._cycle is None:
            self._state, out = fixed_cycle.step(self._state, inputs)
        else:
            out = self._cycle(inputs)
        self.state = state = self._mode_names[out.mode]
        return CycleOutputs(
            out.valve, self._law, out.schedule_clamped == 1, out.saturated == 1, out.saturations,
            {name: shr_round(out[index] * multiplier, shift)
             for name, index, multiplier, shift in self._diagnostic_plan},
            state, out.fault_code, self._observer,
        )
