"""The controller cycle the ECU node runs: latched raw inputs in, raw outputs out.

A :class:`ControllerCycle` is anything with ``step(snapshot) -> CycleOutputs``,
called once per 10 ms ECU cycle with the mailbox snapshot latched at the start of
the cycle (``can_io.mailbox.Snapshot``: raw signal integers of the latest valid
frames, freshness flags, latched alive counters). It returns the raw valve command
(Q15), the status fields it owns and the diagnostic signals in DBC raw units.

Two adapters:

- :class:`FixedCycle`: the bit-exact fixed-point firmware cycle
  ``firmware_ref.fixed.cycle.step(state, inputs) -> (state, outputs)`` on raw
  integers, with its state machine (INIT, STANDBY, ACTIVE, FAULT). It is the default
  whenever that module exists (:func:`default_cycle`); it is imported only then.
- :class:`DesignCycle`: the floating-point design controller behind a raw ->
  physical conversion (the DBC's factor and offset), the valve command rounded to
  Q15. It has no state machine of its own, so the adapter supplies a minimal one in
  the firmware's vocabulary (:data:`DESIGN_GUARD_STATES`): INIT until every input has
  arrived and is fresh, ACTIVE while they are, FAULT when one goes stale (the valve
  command ramps to 0 at the design's off-ramp rate, full stroke in 0.2 s); the
  controller restarts as soon as all inputs are fresh again. It has no STANDBY and no
  fault code.
"""
from __future__ import annotations

import importlib
import importlib.util
import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import NamedTuple, Protocol

from can_io.codec import Codec
from can_io.mailbox import Snapshot
from firmware_ref.design.controller import OFF_RAMP_PER_S, ControlOutput, ControllerConfig, DesignController, Measurements
from firmware_ref.design.schedule import Axis, Schedule
from firmware_ref.fixed.ops import shr_round

#: the fixed-point firmware cycle and its state machine (imported only when present)
FIXED_CYCLE_MODULE = "firmware_ref.fixed.cycle"
FIXED_STATE_MACHINE_MODULE = "firmware_ref.fixed.state_machine"
VALVE_FULL_RAW = 1 << 15
VALVE_RAW_RANGE = (-VALVE_FULL_RAW, VALVE_FULL_RAW - 1)
#: Status_Mode values of the DBC: the control law
MODE_CODES: Mapping[str, int] = MappingProxyType({"off": 0, "feedforward": 1, "full": 2})
#: Status_State values of the DBC: the firmware state machine's modes (state_machine.MODE_NAMES)
STATE_CODES: Mapping[str, int] = MappingProxyType({"INIT": 0, "STANDBY": 1, "ACTIVE": 2, "FAULT": 3})
#: Status_Observer values of the DBC: the disturbance observer variant
OBSERVER_CODES: Mapping[str, int] = MappingProxyType({"mimo": 0, "paper": 1})
#: the messages the controller needs (the ECU's inputs in the DBC)
INPUT_MESSAGES = ("HandLever", "AngleEncoder", "StrainGauge", "TipGyro", "LengthLoad")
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


def fixed_cycle_available() -> bool:
    """True once the fixed-point firmware cycle (firmware_ref/fixed/cycle.py) exists."""
    return importlib.util.find_spec(FIXED_CYCLE_MODULE) is not None


def default_cycle(codec: Codec, config: ControllerConfig = ControllerConfig()) -> ControllerCycle:
    """The fixed-point firmware cycle when it exists, else the design controller."""
    if fixed_cycle_available():
        return FixedCycle(codec, config)
    return DesignCycle(codec, config)


def to_raw(value: float, scale: float, low: int, high: int) -> int:
    """``value / scale`` rounded half up and saturated to ``low..high``."""
    return min(high, max(low, math.floor(value / scale + 0.5)))


class _Scalings:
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
        self._scalings = _Scalings(codec)
        self._controller = DesignController(config, schedule)
        self._schedule = self._controller.schedule
        self._ramp_step_raw = math.floor(OFF_RAMP_PER_S * self._schedule.ts_s * VALVE_FULL_RAW)
        self._command_raw = 0
        self._law, self._observer = MODE_CODES[config.mode], OBSERVER_CODES[config.observer]
        self.state = DESIGN_GUARD_STATES[0]

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        """One cycle: the design controller when every input is fresh, else the ramp to 0."""
        if not all(snapshot.fresh[name] for name in INPUT_MESSAGES):
            if self.state == "ACTIVE":
                self.state = "FAULT"
            self._command_raw -= max(-self._ramp_step_raw, min(self._ramp_step_raw, self._command_raw))
            return CycleOutputs(self._command_raw, self._law, state=self.state, observer=self._observer)
        if self.state == "FAULT":  # back from a loss: start again from the measured state
            self._controller = DesignController(self.config, self._schedule)
        self.state = "ACTIVE"
        measurements = self._measurements(snapshot.values)
        out = self._controller.step(measurements)
        self._command_raw = to_raw(out.u, 1.0 / VALVE_FULL_RAW, *VALVE_RAW_RANGE)
        length_raw, payload_raw = snapshot.values["LengthLoad_LadderLength"], snapshot.values["LengthLoad_CageLoad"]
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
        return Measurements(
            lever=physical(values, "Lever_Position"),
            deadman=values["Lever_Deadman"] == 1,
            angle_rad=math.radians(physical(values, "Encoder_RaiseAngle")),
            strain=physical(values, "Strain_BaseStrain"),
            gyro_rad_s=math.radians(physical(values, "Gyro_PitchRate")),
            length_m=physical(values, "LengthLoad_LadderLength"),
            payload_kg=physical(values, "LengthLoad_CageLoad"),
        )

    def _diagnostics(self, out: ControlOutput) -> dict[str, int]:
        raw = self._scalings.raw
        z1, z2, z3, _ = out.z_ref
        return {
            "DiagObs_V0Hat": raw("DiagObs_V0Hat", out.v0_hat),
            "DiagObs_V1Hat": raw("DiagObs_V1Hat", out.v1_hat),
            "DiagObs_OffsetHat": raw("DiagObs_OffsetHat", out.offset_hat),
            "DiagRef_Z1Ref": raw("DiagRef_Z1Ref", math.degrees(z1)),
            "DiagRef_Z2Ref": raw("DiagRef_Z2Ref", math.degrees(z2)),
            "DiagCtl_Z3Ref": raw("DiagCtl_Z3Ref", math.degrees(z3)),
            "DiagCtl_UFf": raw("DiagCtl_UFf", out.u_ff),
            "DiagCtl_UFb": raw("DiagCtl_UFb", out.u_fb),
        }


def _outside(axis: Axis, raw: int) -> bool:
    return not axis.origin_raw <= raw <= axis.node_raw(axis.count - 1)


#: diagnostic signal <- (fixed-cycle output, multiplier, right shift): the bus value is
#: shr_round(output * multiplier, shift), i.e. the output's Q format (qformats.OUTPUTS)
#: rescaled to the DBC factor. Checked against both tables in tests/can_io/nodes.
FIXED_DIAGNOSTICS: Mapping[str, tuple[str, int, int]] = {
    "DiagObs_V0Hat": ("v0_hat", 10_000, 26),        # Q26 m -> 1e-4 m
    "DiagObs_V1Hat": ("v1_hat", 100_000, 26),       # Q26 m -> 1e-5 m
    "DiagObs_OffsetHat": ("offset_hat", 100_000, 26),  # Q26 m/s -> 1e-5 m/s
    "DiagRef_Z1Ref": ("z1_ref", 1, 8),              # Q8 mdeg -> 0.001 deg
    "DiagRef_Z2Ref": ("z2_ref", 1, 15),             # Q15 mdeg/s -> 0.001 deg/s
    "DiagCtl_Z3Ref": ("z3_ref", 1, 12),             # Q12 mdeg/s^2 -> 0.001 deg/s^2
    "DiagCtl_UFf": ("u_ff", 1, 14),                 # Q28 -> Q14 valve
    "DiagCtl_UFb": ("u_fb", 1, 14),
}
#: fixed-cycle input <- (message, signal); the fresh flags follow the messages
FIXED_INPUTS = (
    ("lever", "HandLever", "Lever_Position"), ("deadman", "HandLever", "Lever_Deadman"),
    ("angle", "AngleEncoder", "Encoder_RaiseAngle"), ("strain", "StrainGauge", "Strain_BaseStrain"),
    ("gyro", "TipGyro", "Gyro_PitchRate"), ("length", "LengthLoad", "LengthLoad_LadderLength"),
    ("load", "LengthLoad", "LengthLoad_CageLoad"),
)
FIXED_FRESH = (("lever_fresh", "HandLever"), ("angle_fresh", "AngleEncoder"), ("strain_fresh", "StrainGauge"),
               ("gyro_fresh", "TipGyro"), ("length_load_fresh", "LengthLoad"))


class FixedCycle:
    """The fixed-point firmware cycle (``firmware_ref.fixed.cycle``) as a controller cycle.

    The latched raw values go in unchanged (0 for a message never received, with its
    fresh flag 0); the cycle's own state machine (``firmware_ref.fixed.state_machine``:
    INIT, STANDBY, ACTIVE, FAULT) decides what to do with stale or implausible inputs.
    Its diagnostics are requantized to the DBC scalings in integers (:data:`FIXED_DIAGNOSTICS`).
    """

    def __init__(self, codec: Codec, config: ControllerConfig = ControllerConfig()) -> None:
        if config.fixed_k3 is not None:
            raise ValueError("the fixed-point cycle has no fixed_k3 option: its gain is scheduled; "
                             "use the design controller for gain studies")
        self._cycle = importlib.import_module(FIXED_CYCLE_MODULE)
        expected = tuple(name for name, _, _ in FIXED_INPUTS) + tuple(name for name, _ in FIXED_FRESH)
        if self._cycle.Inputs._fields != expected:
            raise RuntimeError(f"firmware_ref.fixed.cycle.Inputs has the fields {self._cycle.Inputs._fields}, "
                               f"the ECU adapter feeds {expected}: update FIXED_INPUTS / FIXED_FRESH")
        machine = importlib.import_module(FIXED_STATE_MACHINE_MODULE)
        self._mode_names: tuple[str, ...] = tuple(machine.MODE_NAMES)
        if dict(zip(self._mode_names, range(len(self._mode_names)))) != STATE_CODES:
            raise RuntimeError(f"state_machine.MODE_NAMES {self._mode_names} differ from the DBC's Status_State "
                               f"values {dict(STATE_CODES)}: update STATE_CODES and dbc/ladder.dbc together")
        law = {"off": self._cycle.LAW_OFF, "feedforward": self._cycle.LAW_FEEDFORWARD, "full": self._cycle.LAW_FULL}
        observer = {"mimo": self._cycle.OBSERVER_MIMO, "paper": self._cycle.OBSERVER_PAPER}
        self.config = config
        self._state = self._cycle.initial_state(law[config.mode], observer[config.observer])
        self._law, self._observer = MODE_CODES[config.mode], OBSERVER_CODES[config.observer]
        self.state = self._mode_names[self._state.mode]
        self._input_signals = tuple(signal for _, _, signal in FIXED_INPUTS)
        self._fresh_messages = tuple(message for _, message in FIXED_FRESH)
        outputs = self._cycle.Outputs._fields
        #: (signal, index in Outputs, multiplier, shift) of each diagnostic
        self._diagnostic_plan = tuple((name, outputs.index(output), multiplier, shift)
                                      for name, (output, multiplier, shift) in FIXED_DIAGNOSTICS.items())

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        """One firmware cycle on the latched raw inputs."""
        values, fresh = snapshot.values, snapshot.fresh
        inputs = self._cycle.Inputs(  # decoded fields always fit their raw words
            *[values.get(signal, 0) for signal in self._input_signals],
            *[1 if fresh[message] else 0 for message in self._fresh_messages],
        )
        self._state, out = self._cycle.step(self._state, inputs)
        self.state = state = self._mode_names[out.mode]
        return CycleOutputs(
            out.valve, self._law, out.schedule_clamped == 1, out.saturated == 1, out.saturations,
            {name: shr_round(out[index] * multiplier, shift)
             for name, index, multiplier, shift in self._diagnostic_plan},
            state, out.fault_code, self._observer,
        )
