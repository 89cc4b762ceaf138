"""Replay a trace through the fixed-point reference and compare the ECU's frames bit for bit.

For every ECU cycle k of the trace (``ladder trace replay``):

1. **cycles**: ValveCommand frames carry the low 16 bits of k (unwrapped here; the
   trace must start at k = 0 and hold every cycle), EcuStatus the low 16 bits; the
   EcuDiag* frames carry alive counter k mod 16 and belong to the nearest cycle with
   that counter at or after the latest ValveCommand before them.
2. **snapshot** (what ``can_io.mailbox`` latched): per input message, the alive counter
   ValveCommand names and the freshness EcuStatus names (``Status_<Input>Timeout`` = 0).
   The latched frame is the latest frame the mailbox would have *accepted* (right
   length, good CRC, counter not repeating the previous good frame's) with that counter
   before the ValveCommand; a message whose frame is stale and absent from the trace is
   left out, as the mailbox does before the first frame. A frame marked fresh must be at
   most its timeout (``can_io.mailbox.DEFAULT_TIMEOUT_CYCLES`` cycle times) plus one ECU
   cycle older than the ValveCommand, else the trace lacks the frame the ECU latched
   (bad input). The snapshot's time is the ValveCommand's (the latch time itself is not
   on the bus; the cycle does not use it).
3. **reference**: the ECU node itself (``can_io.nodes.ecu.EcuNode`` around
   ``can_io.nodes.controller.FixedCycle``, the bit-exact ``firmware_ref.fixed.cycle``)
   runs the cycle on that snapshot and encodes its frames; control law and observer
   variant from the EcuStatus frames (Status_Mode, Status_Observer; one value in every
   frame with a good CRC, else bad input), a caller's choice only checked against them.
4. **compare**: every signal, the alive counter and the CRC of the recorded
   ValveCommand, EcuStatus and EcuDiag* frames against the reference's. A recorded ECU
   frame that fails its CRC is still read (its counters and flags) and counts as
   divergent; the reference never takes anything from the recorded outputs, so one
   wrong value diverges in its own cycle only.

What the frames cannot tell and replay assumes: that the trace saw every frame the ECU
received (a logger that drops input frames makes the latched frame unrecoverable: bad
input), and that the ECU runs this reference's firmware and tables.
"""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from can_io.codec import Codec, load_codec
from can_io.contract import DIAGNOSTIC_MESSAGES, INPUT_NAMES, outputs_of
from can_io.e2e import COUNTER_MODULUS
from can_io.mailbox import DEFAULT_TIMEOUT_CYCLES, Snapshot
from can_io.nodes.controller import MODE_CODES, OBSERVER_CODES, FixedCycle
from can_io.nodes.ecu import IDENTIFY_MODE_CODE, EcuNode
from can_io.nodes.frames import Frame
from firmware_ref.design.controller import ControllerConfig, Mode
from firmware_ref.design.observer import ObserverVariant
from firmware_ref.period import TS_US
from tools.trace.analyse import Progress, decode_trace
from tools.trace.decode import DecodedMessage
from tools.trace.errors import TraceError

REPLAY_SCHEMA = "ladder.trace.replay/1"
ECU_MESSAGES = ("ValveCommand", "EcuStatus", *DIAGNOSTIC_MESSAGES)
#: per input message: the ValveCommand signal of its latched alive counter, the EcuStatus signal of its timeout bit
LATCH_SIGNALS = {message: tuple(signal.signal for source in ("counter", "timeout")
                                for signal in (*outputs_of("ValveCommand"), *outputs_of("EcuStatus"))
                                if signal.source == source and signal.item == message) for message in INPUT_NAMES}


@dataclass(frozen=True)
class Difference:
    """One signal of one frame: recorded and reference raw values (recorded None: the
    recorded frame fails its CRC; reference None: the cycle has no such recorded frame)."""

    message: str
    signal: str
    recorded: int | None
    reference: int | None


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of a replay: cycles run, frames compared per message, the first divergent
    cycle with all its differences, and how many cycles diverged in all."""

    path: str
    cycles: int
    law: str
    observer: str
    compared: Mapping[str, int]
    divergent_cycles: int
    first_cycle: int | None
    first_time_s: float | None
    first_differences: tuple[Difference, ...]

    @property
    def passed(self) -> bool:
        return self.divergent_cycles == 0


@dataclass(frozen=True, eq=False)
class _Accepted:
    """The frames of one input message a mailbox accepts, by alive counter: times (s) and rows;
    its freshness timeout (us) and the oldest a fresh frame can be at the ValveCommand (us)."""

    columns: DecodedMessage
    times: tuple[np.ndarray, ...]
    rows: tuple[np.ndarray, ...]
    timeout_us: int

    @property
    def fresh_limit_us(self) -> int:
        return self.timeout_us + TS_US  # the ECU sends a cycle's frames within that cycle

    @classmethod
    def of(cls, columns: DecodedMessage, cycle_time_us: int) -> _Accepted:
        good = np.flatnonzero(columns.crc_ok)
        counters = columns.counter[good]
        repeat = np.concatenate(([False], counters[1:] == counters[:-1]))
        accepted = good[~repeat]
        by_counter = [accepted[columns.counter[accepted] == value] for value in range(COUNTER_MODULUS)]
        return cls(columns, tuple(columns.timestamp[rows] for rows in by_counter), tuple(by_counter),
                   DEFAULT_TIMEOUT_CYCLES * cycle_time_us)

    def latest(self, counter: int, before_s: float) -> int | None:
        """Row of the latest accepted frame with ``counter`` before ``before_s`` (None: none)."""
        position = int(np.searchsorted(self.times[counter], before_s, side="left")) - 1
        return int(self.rows[counter][position]) if position >= 0 else None


class _RecordedInputs:
    """Stands in for the ECU node's mailboxes: ``latch`` returns the reconstructed snapshots in turn."""

    def __init__(self) -> None:
        self.next: Snapshot | None = None

    def latch(self, now_us: int) -> Snapshot:
        assert self.next is not None
        return self.next


def _frames(columns: Mapping[str, DecodedMessage], name: str, path: str) -> DecodedMessage:
    found = columns.get(name)
    if found is None or not len(found.timestamp):
        raise TraceError(f"no {name} frames: replay needs the ECU's ValveCommand and EcuStatus frames of every "
                         "cycle (is this a trace of the ladder ECU?)", path)
    return found


def _unwrap(low_bits: np.ndarray, bits: int) -> np.ndarray:
    """Cycle numbers from their low ``bits`` bits (consecutive frames at most 2**bits - 1 apart)."""
    steps = np.diff(low_bits) % (1 << bits)
    return np.concatenate(([low_bits[0]], low_bits[0] + np.cumsum(steps))).astype(np.int64)


def _cycle_rows(valve: DecodedMessage, status: DecodedMessage, path: str) -> tuple[np.ndarray, np.ndarray]:
    """(ValveCommand row, EcuStatus row) of every cycle 0..n-1; TraceError if any is missing."""
    cycles = _unwrap(valve.raw["Valve_EcuCycle"], 16)
    if cycles[0] != 0:
        raise TraceError(f"the trace starts at ECU cycle {cycles[0]} (t = {valve.timestamp[0]:.6f} s), not at "
                         "power-up: replay runs the firmware from its initial state and needs the whole run", path)
    jumps = np.flatnonzero(np.diff(cycles) != 1)
    if jumps.size:
        k = int(cycles[jumps[0]])
        raise TraceError(f"ValveCommand of ECU cycle {k + 1} missing or repeated after t = "
                         f"{valve.timestamp[jumps[0]]:.6f} s (next frame says cycle {cycles[jumps[0] + 1]}): "
                         "replay needs every cycle's frame; record the whole bus without filters", path)
    status_rows = _first_rows(_unwrap(status.raw["Status_EcuCycle"], 16), len(cycles))
    missing = np.flatnonzero(status_rows < 0)
    if missing.size:
        raise TraceError(f"no EcuStatus frame of ECU cycle {missing[0]} (ValveCommand at t = "
                         f"{valve.timestamp[missing[0]]:.6f} s): replay takes the latched freshness from it", path)
    return np.arange(len(cycles)), status_rows


def _run_setting(status: DecodedMessage, status_rows: np.ndarray, signal: str, codes: Mapping[str, int],
                 chosen: str | None, option: str, path: str) -> str:
    """The name (a key of ``codes``) that ``signal`` gives in every cycle's EcuStatus frame with a
    good CRC; ``chosen`` (the caller's ``option``) must be the same. TraceError when the frames
    change it mid-trace, name no value of ``codes`` or disagree with ``chosen``."""
    names = {code: name for name, code in codes.items()}
    cycles = np.flatnonzero(status.crc_ok[status_rows])
    if not cycles.size:
        raise TraceError("no EcuStatus frame with a good CRC: replay takes the control law and the observer "
                         "variant from them", path)
    values = status.raw[signal][status_rows[cycles]]
    first = int(values[0])
    if first not in names:
        raise TraceError(f"EcuStatus of ECU cycle {cycles[0]} has {signal} {first}, not one replay runs "
                         f"({', '.join(f'{code} {name}' for code, name in names.items())})"
                         + ("; a trace of the identification mode is for `ladder identify`"
                            if (signal, first) == ("Status_Mode", IDENTIFY_MODE_CODE) else ""), path)
    changed = np.flatnonzero(values != first)
    if changed.size:
        k = int(cycles[changed[0]])
        raise TraceError(f"{signal} changes from {first} ({names[first]}) to {values[changed[0]]} in the EcuStatus "
                         f"of ECU cycle {k} (t = {status.timestamp[status_rows[k]]:.6f} s): one firmware run keeps "
                         "one value; is the trace two runs joined? Replay each run on its own", path)
    if chosen is not None and chosen != names[first]:
        raise TraceError(f"{option} {chosen}, but the ECU's EcuStatus frames say {signal} {first} ({names[first]}): "
                         f"the recorded ECU ran {names[first]}; leave {option} out to replay it as recorded", path)
    return names[first]


def _diagnostic_rows(columns: DecodedMessage, valve_times: np.ndarray, count: int) -> np.ndarray:
    """Row of each cycle's diagnostic frame (-1: none), by alive counter next to the latest ValveCommand."""
    latest = np.maximum(np.searchsorted(valve_times, columns.timestamp, side="right") - 1, 0)
    offset = (columns.counter - latest) % COUNTER_MODULUS
    return _first_rows(latest + np.where(offset > COUNTER_MODULUS // 2, offset - COUNTER_MODULUS, offset), count)


def _first_rows(cycles: np.ndarray, count: int) -> np.ndarray:
    """Row of the first frame of each cycle 0..count-1 (-1: none), from every frame's cycle number."""
    rows = np.full(count, -1, np.int64)
    inside = (cycles >= 0) & (cycles < count)
    rows[cycles[inside][::-1]] = np.flatnonzero(inside)[::-1]  # assigned last to first: the first frame stays
    return rows


def replay_trace(path: str | os.PathLike[str], dbc: str | os.PathLike[str] | None = None, *,
                 channel: str | None = None, mode: Mode | None = None, observer: ObserverVariant | None = None,
                 progress: Progress | None = None, partial: bool = False) -> ReplayResult:
    """Replay ``path`` through the fixed-point reference (see the module doc). ``mode`` (control
    law) and ``observer``: None takes them from the EcuStatus frames, a value must agree with them;
    ``partial`` reads a truncated trace up to its last whole frame."""
    name = str(path)
    codec = load_codec(dbc)
    columns = decode_trace(path, dbc, channel=channel, progress=progress, partial=partial)
    lacking = [message for message in (*ECU_MESSAGES, *INPUT_NAMES) if message not in columns]
    if lacking:
        raise TraceError(f"the DBC has no {', '.join(lacking)}: replay needs the ladder ECU's messages "
                         "(dbc/ladder.dbc)", name)
    valve, status = _frames(columns, "ValveCommand", name), _frames(columns, "EcuStatus", name)
    cycles, status_rows = _cycle_rows(valve, status, name)
    law = _run_setting(status, status_rows, "Status_Mode", MODE_CODES, mode, "--mode", name)
    variant = _run_setting(status, status_rows, "Status_Observer", OBSERVER_CODES, observer, "--observer", name)
    recorded_rows = {"ValveCommand": cycles, "EcuStatus": status_rows}
    for message in DIAGNOSTIC_MESSAGES:
        found = columns.get(message)
        recorded_rows[message] = (np.full(len(cycles), -1, np.int64) if found is None or not len(found.timestamp)
                                  else _diagnostic_rows(found, valve.timestamp, len(cycles)))
    inputs = {message: _Accepted.of(columns[message], codec[message].cycle_time_us) for message in INPUT_NAMES}
    ecu = EcuNode(codec, FixedCycle(codec, ControllerConfig(law, variant)))  # type: ignore[arg-type]
    latches = _RecordedInputs()
    ecu.inputs = latches  # the node's own cycle and frame encoding, on the recorded latches
    compared = dict.fromkeys(ECU_MESSAGES, 0)
    divergent, first_cycle, first_differences = 0, None, ()
    for k in range(len(cycles)):
        latches.next = _snapshot(codec, k, valve, status, status_rows[k], inputs, name)
        differences = _compare(codec, ecu.run_cycle(latches.next.t_us), columns, recorded_rows, k, compared)
        if differences:
            divergent += 1
            if first_cycle is None:
                first_cycle, first_differences = k, tuple(differences)
    return ReplayResult(
        path=name, cycles=len(cycles), law=law, observer=variant, compared=compared, divergent_cycles=divergent,
        first_cycle=first_cycle,
        first_time_s=None if first_cycle is None else float(valve.timestamp[first_cycle]),
        first_differences=first_differences,
    )


def _snapshot(codec: Codec, k: int, valve: DecodedMessage, status: DecodedMessage, status_row: int,
              inputs: Mapping[str, _Accepted], path: str) -> Snapshot:
    """The mailbox snapshot of cycle k, rebuilt from the counters and timeout bits it recorded."""
    before_s = float(valve.timestamp[k])
    latched: dict[str, tuple[int, ...]] = {}
    fresh, counters, ages = {}, {}, {}
    for message in INPUT_NAMES:
        counter_signal, timeout_signal = LATCH_SIGNALS[message]
        counter = int(valve.raw[counter_signal][k])
        is_fresh = int(status.raw[timeout_signal][status_row]) == 0
        accepted = inputs[message]
        row = accepted.latest(counter, before_s)
        if row is None:
            if is_fresh:
                raise TraceError(f"ECU cycle {k} (ValveCommand at t = {before_s:.6f} s) latched a fresh {message} "
                                 f"frame with alive counter {counter}, but the trace has no such frame before it: "
                                 "the logger missed frames the ECU received; replay needs all of them", path)
            fresh[message], counters[message], ages[message] = False, None, None
            continue
        source = accepted.columns
        age_us = round((before_s - float(source.timestamp[row])) * 1e6)
        if is_fresh and age_us > accepted.fresh_limit_us:
            raise TraceError(f"ECU cycle {k} (ValveCommand at t = {before_s:.6f} s) latched a fresh {message} "
                             f"frame with alive counter {counter}, but the latest such frame in the trace is "
                             f"{age_us / 1000:.1f} ms older (fresh means at most {accepted.timeout_us / 1000:g} ms at "
                             "the latch): the logger missed frames the ECU received; replay needs all of them", path)
        latched[message] = tuple(int(source.raw[signal][row]) for signal in codec[message].signal_names)
        fresh[message], counters[message], ages[message] = is_fresh, counter, age_us
    return Snapshot(t_us=round(before_s * 1e6), latched=latched, fresh=fresh, counters=counters, ages_us=ages,
                    signal_names={message: codec[message].signal_names for message in INPUT_NAMES})


def _compare(codec: Codec, frames: Sequence[Frame], columns: Mapping[str, DecodedMessage],
             recorded_rows: Mapping[str, np.ndarray], k: int, compared: dict[str, int]) -> list[Difference]:
    """Differences between the reference's frames of cycle k and the recorded ones."""
    differences = []
    for message_name, frame in zip(ECU_MESSAGES, frames):
        message = codec[message_name]
        row = int(recorded_rows[message_name][k])
        _, counter, values = message.decode(frame.data)
        if row < 0:
            if message_name not in DIAGNOSTIC_MESSAGES:
                differences.append(Difference(message_name, "frame", None, None))
            continue
        compared[message_name] += 1
        recorded = columns[message_name]
        for signal, value in zip(message.signal_names, values):
            if int(recorded.raw[signal][row]) != value:
                differences.append(Difference(message_name, signal, int(recorded.raw[signal][row]), value))
        if int(recorded.counter[row]) != counter:
            differences.append(Difference(message_name, message.counter_name, int(recorded.counter[row]), counter))
        if not recorded.crc_ok[row]:
            differences.append(Difference(message_name, message.crc_name, None, frame.data[message.e2e.crc_byte]))
    return differences


def replay_text(result: ReplayResult) -> str:
    """The outcome as text, ending with a newline."""
    compared = ", ".join(f"{name} {count:,}" for name, count in result.compared.items())
    lines = [f"replay   {result.path}: {result.cycles:,} ECU cycles through the fixed-point reference "
             f"(firmware_ref.fixed.cycle), law {result.law}, observer {result.observer} (from EcuStatus)",
             f"compared {compared} frames: every signal, alive counter and CRC"]
    if result.passed:
        lines.append("PASS: every recorded ECU frame equals the reference's, bit for bit")
        return "\n".join(lines) + "\n"
    lines.append(f"DIVERGED at ECU cycle {result.first_cycle} (ValveCommand at t = {result.first_time_s:.6f} s):")
    for difference in result.first_differences:
        if difference.signal == "frame":
            lines.append(f"  {difference.message}: no recorded frame of this cycle")
        elif difference.recorded is None:
            lines.append(f"  {difference.message}.{difference.signal}: the recorded frame fails its CRC "
                         f"(reference CRC {difference.reference:#04x})")
        else:
            lines.append(f"  {difference.message}.{difference.signal}: recorded {difference.recorded}, "
                         f"reference {difference.reference}")
    lines.append(f"{result.divergent_cycles:,} of {result.cycles:,} cycles diverge")
    if 2 * result.divergent_cycles >= result.cycles - result.first_cycle:
        lines.append("hint: most cycles from there on diverge, as with another controller: only the fixed-point "
                     "cycle replays bit for bit (not `ladder hil --controller design`), with the tables of this "
                     "reference (firmware_ref/generated)")
    return "\n".join(lines) + "\n"


def replay_json(result: ReplayResult) -> dict[str, object]:
    """The outcome as JSON-ready dict (schema ``REPLAY_SCHEMA``, keys: docs/trace.md)."""
    first = None
    if result.first_cycle is not None:
        first = {"cycle": result.first_cycle, "time_s": result.first_time_s,
                 "differences": [{"message": d.message, "signal": d.signal, "recorded": d.recorded,
                                  "reference": d.reference} for d in result.first_differences]}
    return {"schema": REPLAY_SCHEMA, "trace": result.path, "cycles": result.cycles, "law": result.law,
            "observer": result.observer, "compared_frames": dict(result.compared), "passed": result.passed,
            "divergent_cycles": result.divergent_cycles, "first_divergence": first}
