"""The physical signals of a decoded ladder trace that the control metrics use.

Input: the columns of :func:`tools.trace.analyse.decode_trace`, the few a
:class:`ControlCollector` keeps (:data:`CONTROL_SIGNALS`, frames with a good CRC only), or
the window of them a :class:`tools.trace.stream.ControlStream` holds while the report reads
the trace; only frames with a good CRC count. Every signal is a
:class:`Series` in s from the trace's first decoded frame, counted in whole microseconds (so
that a trace's figures do not depend on the second it starts in: simulated time from 0 or
from the lock-step epoch, or the wall clock), and in its DBC unit (deg, deg/s, microstrain,
m); where a signal or the frames it needs are missing it is None.

- *sway* v (m): the strain gauge converted to tip deflection with the gain schedule's
  ``strain_to_deflection`` at the latest LengthLoad frame (held), or the ECU's
  observer estimate v0_hat (EcuDiagObserver). ``auto``: v0_hat when the trace has it.
- *T0* = 1/f0, f0 from the schedule (``inv_w0_sq``) at the trace's median length and
  load; f1 from the schedule's mode-1 model (its ZOH block, clamped at 10 Hz).
"""
from __future__ import annotations

import math
import functools
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from firmware_ref.design.schedule import SHARED_COEFFICIENTS, load_default
from tools.trace.choices import SwaySource
from tools.trace.decode import MessageSlice, TraceDecoder
from tools.trace.errors import TraceError

#: the signals the control metrics read, by message: (physical signals, raw signals)
CONTROL_SIGNALS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "LengthLoad": (("LengthLoad_LadderLength", "LengthLoad_CageLoad"), ()),
    "StrainGauge": (("Strain_BaseStrain",), ()),
    "HandLever": ((), ("Lever_Position", "Lever_Deadman")),
    "EcuDiagReference": (("DiagRef_Z1Ref",), ("DiagRef_Z2Ref",)),
    "EcuDiagControl": ((), ("DiagCtl_Z3Ref",)),
    "AngleEncoder": (("Encoder_RaiseAngle",), ()),
    "EcuDiagObserver": (("DiagObs_V0Hat",), ()),
    "TipGyro": (("Gyro_PitchRate",), ()),
}


class MessageColumns(Protocol):
    """What :func:`trace_signals` reads of one message: :class:`tools.trace.decode.DecodedMessage`
    or :class:`SignalColumns`."""

    timestamp: np.ndarray
    crc_ok: np.ndarray
    raw: dict[str, np.ndarray]
    physical: dict[str, np.ndarray]


@dataclass(frozen=True, eq=False)
class SignalColumns:
    """The frames of one message with a good CRC: ``timestamp`` (float64 s), ``crc_ok`` (all
    true), the raw (int64) and physical (float64) columns of :data:`CONTROL_SIGNALS` only (a
    message without any: its first and last frame, no columns)."""

    timestamp: np.ndarray
    crc_ok: np.ndarray
    raw: dict[str, np.ndarray]
    physical: dict[str, np.ndarray]


def kept_columns(decoder: TraceDecoder, slices: list[MessageSlice | None]) -> Iterator[tuple[str, SignalColumns]]:
    """(message name, its frames with a good CRC) of one block's ``slices`` (``decoder.messages``
    order), with the :data:`CONTROL_SIGNALS` columns only (other messages: the time stamps alone)."""
    for message, piece in zip(decoder.messages, slices):
        if piece is None or not piece.crc_ok.any():
            continue
        name = message.codec.name
        good = slice(None) if piece.crc_ok.all() else piece.crc_ok  # all good: no copies
        times = piece.timestamp[good]
        physical_names, raw_names = ((signal for signal in names if signal in piece.raw)
                                     for names in CONTROL_SIGNALS.get(name, ((), ())))
        yield name, SignalColumns(
            times, np.ones(len(times), bool),
            raw={signal: piece.raw[signal][good] for signal in raw_names},
            physical={signal: message.physical(signal, piece.raw[signal][good]) for signal in physical_names})


def joined(parts: list[SignalColumns]) -> SignalColumns:
    """``parts`` of one message, one after the other."""
    return SignalColumns(
        timestamp=np.concatenate([part.timestamp for part in parts]),
        crc_ok=np.concatenate([part.crc_ok for part in parts]),
        physical={signal: np.concatenate([part.physical[signal] for part in parts]) for signal in parts[0].physical},
        raw={signal: np.concatenate([part.raw[signal] for part in parts]) for signal in parts[0].raw})


class ControlCollector:
    """Keeps, block after block, only what the control metrics read: the :data:`CONTROL_SIGNALS`
    of the frames with a good CRC (9 bytes per frame plus 8 per signal, instead of every column)
    and, of the other messages, their first and last good frame (the trace's time origin and end).
    A message's block slices are joined every :attr:`JOIN_EVERY` blocks (few large arrays, whose
    memory goes back to the system when freed, rather than many small ones)."""

    JOIN_EVERY = 64

    def __init__(self) -> None:
        self._chunks: dict[str, list[SignalColumns]] = {}  # joined parts
        self._parts: dict[str, list[SignalColumns]] = {}  # block parts not joined yet
        self._ends: dict[str, list[float]] = {}

    def add(self, decoder: TraceDecoder, slices: list[MessageSlice | None]) -> None:
        """One block's slices (``decoder.messages`` order)."""
        for name, kept in kept_columns(decoder, slices):
            if not kept.raw and not kept.physical:
                self._ends.setdefault(name, [float(kept.timestamp[0])])[1:] = [float(kept.timestamp[-1])]
                continue
            parts = self._parts.setdefault(name, [])
            parts.append(kept)
            if len(parts) == self.JOIN_EVERY:
                self._chunks.setdefault(name, []).append(joined(parts))
                parts.clear()

    def columns(self) -> dict[str, SignalColumns]:
        """The kept columns by message name (messages without a good frame left out); once."""
        result = {name: SignalColumns(np.array(ends), np.ones(len(ends), bool), {}, {})
                  for name, ends in self._ends.items()}
        while self._parts:  # joined one message at a time, its parts freed: at most one message held twice
            name, parts = self._parts.popitem()
            result[name] = joined(self._chunks.pop(name, []) + parts)
        return result


@dataclass(frozen=True, eq=False)
class Series:
    """Samples of one signal: ``t`` (s from the trace's start) and ``value`` (float64)."""

    t: np.ndarray
    value: np.ndarray

    def window(self, start_s: float, end_s: float) -> Series:
        """The samples in [start_s, end_s]."""
        keep = (self.t >= start_s) & (self.t <= end_s)
        return Series(self.t[keep], self.value[keep])

    def at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Linear interpolation at ``t_s`` (held beyond the ends)."""
        return np.interp(t_s, self.t, self.value)


@dataclass(frozen=True)
class ScheduleModes:
    """The gain schedule's fundamental and overtone (Hz) and strain gain (m per microstrain)
    at one length and load; derived values (firmware_ref/generated/design_schedule.py)."""

    f0_hz: float
    f1_hz: float
    strain_to_deflection: float


@functools.lru_cache(maxsize=2 ** 16)
def schedule_modes(length_m: float, payload_kg: float) -> ScheduleModes:
    """f0 from ``inv_w0_sq``, f1 from the eigenvalues z of the mode-1 ZOH block (|ln z| / Ts);
    remembered for the last 65,536 (length, load) pairs (the raw values are integers: a trace
    has few distinct ones)."""
    schedule = load_default()
    coefficient = dict(zip(SHARED_COEFFICIENTS, schedule.coefficients(length_m, payload_kg, "mimo")))
    block = np.array([[coefficient["ad22"], coefficient["ad23"]], [coefficient["ad32"], coefficient["ad33"]]])
    omega1 = float(np.abs(np.log(np.linalg.eigvals(block).astype(complex))).max()) / schedule.ts_s
    return ScheduleModes(f0_hz=1.0 / (2.0 * math.pi * math.sqrt(coefficient["inv_w0_sq"])),
                         f1_hz=omega1 / (2.0 * math.pi), strain_to_deflection=coefficient["strain_to_deflection"])


_STRAIN_GAIN = SHARED_COEFFICIENTS.index("strain_to_deflection")


@functools.lru_cache(maxsize=2 ** 16)
def strain_gain(length_m: float, payload_kg: float) -> float:
    """The schedule's strain_to_deflection (m per microstrain) at one length and load (as in
    :func:`schedule_modes`, without the modes); remembered like it."""
    return load_default().coefficients(length_m, payload_kg, "mimo")[_STRAIN_GAIN]


@dataclass(frozen=True, eq=False)
class TraceSignals:
    """The physical signals of one trace the control metrics use (None: not in the trace).

    lever_active (1.0/0.0), angle_deg (encoder), strain_m (strain gauge as deflection),
    v0_hat_m, gyro_deg_s, strain_microstrain, z1_ref_deg, reference_at_rest (1.0/0.0,
    from z2_ref and z3_ref); length_m / payload_kg: medians over the LengthLoad frames,
    lengths_m / payloads_kg their series.
    """

    duration_s: float
    length_m: float | None
    payload_kg: float | None
    lever_active: Series | None
    angle_deg: Series | None
    strain_microstrain: Series | None
    strain_m: Series | None
    v0_hat_m: Series | None
    gyro_deg_s: Series | None
    z1_ref_deg: Series | None
    reference_at_rest: Series | None
    lengths_m: Series | None = None
    payloads_kg: Series | None = None


def seconds_after(origin_s: float, timestamps: np.ndarray | float) -> np.ndarray:
    """``timestamps`` (s) as s after ``origin_s``, both taken to the microsecond from the whole
    second of ``origin_s``: the decimals a trace file holds, whatever that second (float64 keeps
    only 0.24 us of a time stamp near 1.8e9 s)."""
    second = math.floor(origin_s)

    def within_second(stamps: np.ndarray | float) -> np.ndarray:
        return np.rint((np.asarray(stamps, np.float64) - second) * 1e6) / 1e6

    return within_second(timestamps) - within_second(origin_s)


def trace_span(columns: Mapping[str, MessageColumns], path: str | None = None) -> tuple[float, float]:
    """(first, last) time stamp (s) of the frames of ``columns`` with a good CRC; refuses none."""
    present = [message.timestamp[message.crc_ok] for message in columns.values() if np.any(message.crc_ok)]
    if not present:
        raise TraceError("no frame of the trace passes its CRC: nothing to measure", path)
    return min(float(stamps[0]) for stamps in present), max(float(stamps[-1]) for stamps in present)


class _SignalTable:
    """The CRC-checked series of ``columns``, in s after ``origin_s``: one time column per message,
    shared by its signals."""

    def __init__(self, columns: Mapping[str, MessageColumns], origin_s: float) -> None:
        self.present = {name: message for name, message in columns.items() if np.any(message.crc_ok)}
        self.origin_s = origin_s
        self._times: dict[str, np.ndarray] = {}

    def series(self, message: str, signal: str, raw: bool = False) -> Series | None:
        found = self.present.get(message)
        table = None if found is None else found.raw if raw else found.physical
        if table is None or signal not in table:
            return None
        good = found.crc_ok
        if message not in self._times:
            self._times[message] = seconds_after(self.origin_s, found.timestamp[good])
        values = table[signal] if good.all() else table[signal][good]
        return Series(self._times[message], values.astype(np.float64, copy=False))

    def lever_active(self) -> Series | None:
        position, deadman = self.series("HandLever", "Lever_Position", True), self.series("HandLever", "Lever_Deadman", True)
        if position is None or deadman is None:
            return None
        return Series(position.t, ((position.value != 0) & (deadman.value == 1)).astype(np.float64))

    def reference_at_rest(self) -> Series | None:
        z2, z3 = self.series("EcuDiagReference", "DiagRef_Z2Ref", True), self.series("EcuDiagControl", "DiagCtl_Z3Ref", True)
        if z2 is None:
            return None
        still = z2.value == 0
        if z3 is not None:
            still &= np.round(z3.at(z2.t)) == 0
        return Series(z2.t, still.astype(np.float64))


def move_signals(columns: Mapping[str, MessageColumns], origin_s: float, end_s: float) -> TraceSignals:
    """The signals moves are detected from (lever activity, reference at rest; the others None),
    in s after ``origin_s``, the trace ending at the time stamp ``end_s``."""
    table = _SignalTable(columns, origin_s)
    return TraceSignals(
        duration_s=float(seconds_after(origin_s, end_s)), length_m=None, payload_kg=None,
        lever_active=table.lever_active(), angle_deg=None, strain_microstrain=None, strain_m=None, v0_hat_m=None,
        gyro_deg_s=None, z1_ref_deg=None, reference_at_rest=table.reference_at_rest())


def trace_signals(columns: Mapping[str, MessageColumns], path: str | None = None,
                  span: tuple[float, float] | None = None) -> TraceSignals:
    """Trusted (CRC-checked) signals of ``columns`` (decoded from ``path``), on a common time origin:
    the first time stamp of ``span`` (s; default :func:`trace_span`), the trace ending at its second."""
    origin, end = span if span is not None else trace_span(columns, path)
    table = _SignalTable(columns, origin)
    series = table.series
    lengths, loads = series("LengthLoad", "LengthLoad_LadderLength"), series("LengthLoad", "LengthLoad_CageLoad")
    strain = series("StrainGauge", "Strain_BaseStrain")
    strain_m = None
    if strain is not None and lengths is not None and loads is not None:
        strain_m = Series(strain.t, strain.value * held_strain_gain(strain.t, lengths, loads))
    return TraceSignals(
        duration_s=float(seconds_after(origin, end)),
        length_m=float(np.median(lengths.value)) if lengths is not None else None,
        payload_kg=float(np.median(loads.value)) if loads is not None else None,
        lever_active=table.lever_active(),
        angle_deg=series("AngleEncoder", "Encoder_RaiseAngle"), strain_microstrain=strain, strain_m=strain_m,
        v0_hat_m=series("EcuDiagObserver", "DiagObs_V0Hat"), gyro_deg_s=series("TipGyro", "Gyro_PitchRate"),
        z1_ref_deg=series("EcuDiagReference", "DiagRef_Z1Ref"), reference_at_rest=table.reference_at_rest(),
        lengths_m=lengths, payloads_kg=loads,
    )


def held_strain_gain(t: np.ndarray, lengths: Series, loads: Series) -> np.ndarray:
    """strain_to_deflection at the latest LengthLoad frame of each time (the first before it)."""
    latest = np.maximum(np.searchsorted(lengths.t, t, side="right") - 1, 0)
    gains = np.array([strain_gain(length, load) for length, load in zip(lengths.value.tolist(), loads.value.tolist())])
    return gains[latest]


def uniform(series: Series) -> tuple[np.ndarray, float]:
    """``series`` resampled linearly to its median sample interval: (values, interval s)."""
    step = float(np.median(np.diff(series.t)))
    grid = np.arange(series.t[0], series.t[-1], step)
    return series.at(grid), step


def cage_angle_deg(angle: Series | None, sway: Series, length_m: float | None) -> Series | None:
    """phi_A + v/L (deg) at the encoder's frames ``angle``, L = ``length_m``; None without encoder,
    sway or length."""
    if angle is None or not length_m or not len(sway.t):
        return None
    return Series(angle.t, angle.value + np.degrees(sway.at(angle.t) / length_m))


def choose_sway(signals: TraceSignals, source: SwaySource,
                path: str | None = None) -> tuple[Literal["strain", "v0_hat"], Series]:
    """The sway series of ``source`` (``auto``: v0_hat when present, else the strain gauge)."""
    available = {"v0_hat": signals.v0_hat_m, "strain": signals.strain_m}
    order = ("v0_hat", "strain") if source == "auto" else (source,)
    for name in order:
        if available[name] is not None and len(available[name].t) >= 2:
            return name, available[name]  # type: ignore[return-value]
    needs = {"v0_hat": "EcuDiagObserver frames (the ECU's v0_hat)",
             "strain": "StrainGauge and LengthLoad frames (strain and the length for its conversion)"}
    raise TraceError("the control metrics need a sway signal: " + " or ".join(needs[name] for name in order)
                     + "; this trace has none" + ("" if source == "auto" else "; try --sway-source auto"), path)
