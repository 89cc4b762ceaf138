"""The bus contract of the ECU, written once: which DBC signal feeds or carries what.

Everything that maps a bus signal to a controller value reads this module: the ECU
node (``can_io.nodes.ecu``) and its controller adapters (``can_io.nodes.controller``),
the plant node (``can_io.nodes.plant``), trace replay (``tools.trace.replay``) and the
table of docs/architecture.md, "Raw bus signals" (``tools.tables.contract_doc``, checked by
a test). Scale, offset, bit layout and range stay in the DBC (``dbc/ladder.dbc``); this
module only says *what* a signal is to the firmware.

- :data:`INPUT_MESSAGES`: the ECU's input messages, each with its tag in the ValveCommand
  and EcuStatus signal names and the fixed-point cycle's fresh flag it sets.
- :data:`INPUT_SIGNALS`: per input signal the fixed-point cycle input it feeds
  (``firmware_ref.fixed.cycle.Inputs``, raw, unscaled), the design controller's input
  (``firmware_ref.design.controller.Measurements``, SI) and the plant emulator's value
  that the plant node sends in it.
- :data:`OUTPUT_SIGNALS`: per ValveCommand and EcuStatus signal what the ECU node puts
  in it (a field of the cycle's ``CycleOutputs``, or the node's own cycle number,
  latched alive counters and timeout bits).
- :data:`DIAGNOSTICS`: per EcuDiag* signal the fixed-point cycle output it carries with
  its requantization, and the design controller's output.

Every table is checked where it is read: against the DBC by the nodes at start, against
the cycles' field names by the adapters (a mismatch raises, naming what to update).
"""
from __future__ import annotations

import math
from typing import Final, NamedTuple

from firmware_ref.fixed.state_machine import FAULT_BITS

DEG_TO_RAD: Final = math.pi / 180.0  # equals math.radians to the bit
RAD_TO_DEG: Final = 180.0 / math.pi  # equals math.degrees to the bit


class InputMessage(NamedTuple):
    """One input message of the ECU: ``tag`` names it in ``Valve_Latched<tag>Counter`` and
    ``Status_<tag>Timeout``; ``fresh`` is the cycle input flag of a fresh frame."""

    name: str
    tag: str
    fresh: str


class InputSignal(NamedTuple):
    """One input signal: ``cycle_input`` (fixed-point cycle, raw), ``design_input`` (design
    controller, SI: the DBC's physical value times ``to_design``; None: a switch, raw 1 =
    True), ``plant_value`` (a channel of ``plant_emulator.sensors`` or a field of
    ``plant_emulator.lever.LeverState``), ``note``: what the value means."""

    message: str
    signal: str
    cycle_input: str
    design_input: str
    to_design: float | None
    plant_value: str
    note: str


class OutputSignal(NamedTuple):
    """One ValveCommand / EcuStatus signal: ``source`` is what the ECU node sends in it, a
    field of ``CycleOutputs`` (``valve_command``, ``mode``, ``state``, ``observer``,
    ``schedule_clamped``, ``saturated``, ``saturation_count``, ``fault_code`` bit ``item``)
    or the node's own ``cycle`` (k), ``counter`` / ``timeout`` of input message ``item``."""

    message: str
    signal: str
    source: str
    item: str
    note: str


class Diagnostic(NamedTuple):
    """One EcuDiag* signal: the fixed-point cycle output ``fixed_output`` rescaled to the DBC
    factor as ``shr_round(value * multiplier, shift)``; the design controller's output
    ``design_output`` (element ``design_index`` of a tuple, -1: a number) times
    ``from_design`` in the DBC's unit."""

    message: str
    signal: str
    fixed_output: str
    multiplier: int
    shift: int
    design_output: str
    design_index: int
    from_design: float


#: the ECU's inputs, in the order the plant node schedules them (it decides ties of equal
#: sampling times and so the jitter stream of a seed: keep it)
INPUT_MESSAGES: Final = (
    InputMessage("HandLever", "Lever", "lever_fresh"),
    InputMessage("TipGyro", "Gyro", "gyro_fresh"),
    InputMessage("StrainGauge", "Strain", "strain_fresh"),
    InputMessage("AngleEncoder", "Encoder", "angle_fresh"),
    InputMessage("LengthLoad", "LengthLoad", "length_load_fresh"),
)
INPUT_SIGNALS: Final = (
    InputSignal("HandLever", "Lever_Position", "lever", "lever", 1.0, "raw_position", "1 = full lever"),
    InputSignal("HandLever", "Lever_Deadman", "deadman", "deadman", None, "deadman", "1 = pressed"),
    InputSignal("AngleEncoder", "Encoder_RaiseAngle", "angle", "angle_rad", DEG_TO_RAD, "angle",
                "raising angle phi_A, 0 = horizontal"),
    InputSignal("StrainGauge", "Strain_BaseStrain", "strain", "strain", 1.0, "strain", "base bending strain"),
    InputSignal("TipGyro", "Gyro_PitchRate", "gyro", "gyro_rad_s", DEG_TO_RAD, "gyro", "tip pitch rate"),
    InputSignal("LengthLoad", "LengthLoad_LadderLength", "length", "length_m", 1.0, "length", "ladder length"),
    InputSignal("LengthLoad", "LengthLoad_CageLoad", "load", "payload_kg", 1.0, "load", "payload in the cage"),
)


def _fault_signal(bit_name: str) -> str:
    """EcuStatus signal of a fault bit: lever_stale -> Status_FaultLeverStale."""
    return "Status_Fault" + "".join(part.title() for part in bit_name.split("_"))


OUTPUT_SIGNALS: Final = (
    OutputSignal("ValveCommand", "Valve_Command", "valve_command", "", "Q15, 1 = full valve"),
    OutputSignal("ValveCommand", "Valve_EcuCycle", "cycle", "", "low bits of cycle k"),
    *(OutputSignal("ValveCommand", f"Valve_Latched{m.tag}Counter", "counter", m.name,
                   f"alive counter of the latched {m.name} frame (0: none yet)") for m in INPUT_MESSAGES),
    OutputSignal("EcuStatus", "Status_Mode", "mode", "", "control law: 0 off, 1 feedforward, 2 full; 3 identify"),
    OutputSignal("EcuStatus", "Status_State", "state", "", "state machine: 0 INIT, 1 STANDBY, 2 ACTIVE, 3 FAULT"),
    OutputSignal("EcuStatus", "Status_Observer", "observer", "", "observer variant: 0 MIMO, 1 paper"),
    *(OutputSignal("EcuStatus", f"Status_{m.tag}Timeout", "timeout", m.name, f"1 = {m.name} not fresh at the latch")
      for m in INPUT_MESSAGES),
    OutputSignal("EcuStatus", "Status_ScheduleClamped", "schedule_clamped", "", "length or load outside the grid"),
    OutputSignal("EcuStatus", "Status_Saturated", "saturated", "", "a saturation in this cycle"),
    OutputSignal("EcuStatus", "Status_SaturationCount", "saturation_count", "", "saturations since start, mod 256"),
    *(OutputSignal("EcuStatus", _fault_signal(name), "fault_code", name, f"fault bit {bit:#06x} latched")
      for name, bit in FAULT_BITS.items()),
    OutputSignal("EcuStatus", "Status_EcuCycle", "cycle", "", "low bits of cycle k"),
)
#: EcuDiag* signals, in the order the ECU sends their messages
DIAGNOSTICS: Final = (
    Diagnostic("EcuDiagObserver", "DiagObs_V0Hat", "v0_hat", 10_000, 26, "v0_hat", -1, 1.0),  # Q26 m -> 1e-4 m
    Diagnostic("EcuDiagObserver", "DiagObs_V1Hat", "v1_hat", 100_000, 26, "v1_hat", -1, 1.0),  # Q26 m -> 1e-5 m
    Diagnostic("EcuDiagObserver", "DiagObs_OffsetHat", "offset_hat", 100_000, 26, "offset_hat", -1, 1.0),  # m/s
    Diagnostic("EcuDiagReference", "DiagRef_Z1Ref", "z1_ref", 1, 8, "z_ref", 0, RAD_TO_DEG),  # Q8 mdeg -> mdeg
    Diagnostic("EcuDiagReference", "DiagRef_Z2Ref", "z2_ref", 1, 15, "z_ref", 1, RAD_TO_DEG),  # Q15 mdeg/s
    Diagnostic("EcuDiagControl", "DiagCtl_Z3Ref", "z3_ref", 1, 12, "z_ref", 2, RAD_TO_DEG),  # Q12 mdeg/s^2
    Diagnostic("EcuDiagControl", "DiagCtl_UFf", "u_ff", 1, 14, "u_ff", -1, 1.0),  # Q28 -> Q14 valve
    Diagnostic("EcuDiagControl", "DiagCtl_UFb", "u_fb", 1, 14, "u_fb", -1, 1.0),
)
INPUT_NAMES: Final = tuple(message.name for message in INPUT_MESSAGES)
DIAGNOSTIC_MESSAGES: Final = tuple(dict.fromkeys(diagnostic.message for diagnostic in DIAGNOSTICS))
#: EcuStatus signal -> the fault code bit it carries (FAULT_BITS)
FAULT_SIGNALS: Final = {signal.signal: FAULT_BITS[signal.item] for signal in OUTPUT_SIGNALS
                        if signal.source == "fault_code"}


def signals_of(message: str) -> tuple[InputSignal, ...]:
    """The input signals of input message ``message``, in :data:`INPUT_SIGNALS` order."""
    return tuple(signal for signal in INPUT_SIGNALS if signal.message == message)


def outputs_of(message: str) -> tuple[OutputSignal, ...]:
    """The signals of ECU message ``message`` (ValveCommand, EcuStatus), in :data:`OUTPUT_SIGNALS` order."""
    return tuple(signal for signal in OUTPUT_SIGNALS if signal.message == message)


def dbc_positions(message: str, signal_names: tuple[str, ...], contract_names: tuple[str, ...]) -> tuple[int, ...]:
    """For each of the DBC's ``signal_names`` of ``message``, its position in ``contract_names``;
    ValueError when the two differ as sets (the DBC and this module must name the same signals)."""
    lacking = sorted(set(contract_names) - set(signal_names))
    unknown = sorted(set(signal_names) - set(contract_names))
    if lacking or unknown or len(signal_names) != len(contract_names):
        raise ValueError(f"the DBC's {message} lacks the signals {lacking} and has {unknown} that the bus contract "
                         "does not name: update dbc/ladder.dbc or can_io/contract.py")
    return tuple(contract_names.index(name) for name in signal_names)
