"""The control section of ``ladder trace report`` in the report's single pass, in bounded memory.

:class:`ControlStream` takes the frames with a good CRC block after block (time order) and keeps:

- a *window* of the control signals (:data:`tools.trace.signals.CONTROL_SIGNALS`): from
  :data:`MARGIN_S` before the start of the move not yet measured (with none, the last
  :data:`MARGIN_S`), and of each message the last frame before that. Every
  :data:`STEP_S` of trace time the moves in it are detected (:func:`tools.trace.control.detect_moves`);
  a move is measured (:func:`tools.trace.control.move_metrics`, for each sway source the
  report may choose) as soon as its window is complete, then the window is cut: a move's
  window ends at the next move's start, or :data:`WINDOW_AFTER_STOP_S` after the reference
  stops, or at the trace's end, whichever comes first; a move still going on
  :data:`MAX_MOVE_S` after its start ends there. Without any move, the trace's first
  :data:`WINDOW_AFTER_STOP_S` are the one window.
- per message, the whole-trace figures of :mod:`tools.trace.bounded`: the median length and
  load (exact counts), the averaged spectra of the tip gyro and the strain gauge, and the
  decimated series the figures draw (cage angle, reference, sway).

:func:`replay` feeds decoded columns (:func:`tools.trace.analyse.decode_trace`) to a stream in
time slices: ``control_report`` of a decoded trace gives the figures of the streamed report.
"""
from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping

import numpy as np

from tools.trace.bounded import Decimated, SegmentSpectrum, ValueCounts
from tools.trace.choices import SwaySource
from tools.trace.control import ControlReport, Move, MoveMetrics, detect_moves, move_metrics, peaks_near
from tools.trace.decode import MessageSlice, TraceDecoder
from tools.trace.errors import TraceError
from tools.trace.signals import (
    CONTROL_SIGNALS, MessageColumns, Series, SignalColumns, TraceSignals, choose_sway, held_strain_gain, joined,
    kept_columns, move_signals, schedule_modes, seconds_after, trace_signals, trace_span,
)

#: a move's window ends at most this long after the reference stops (s); the no-move window's length
WINDOW_AFTER_STOP_S = 60.0
#: the window keeps this much before the move not yet measured, or behind the newest frame (s)
MARGIN_S = 2.0
#: the moves in the window are looked for after every this much trace time (s)
STEP_S = 20.0
#: a move still going on this long after its start is measured up to there (s)
MAX_MOVE_S = 600.0
#: :func:`replay` feeds the columns in slices of this much trace time (s)
REPLAY_SLICE_S = 30.0
#: the sway sources measured for each ``--sway-source`` (auto chooses at the end)
_SOURCES: dict[str, tuple[str, ...]] = {"auto": ("v0_hat", "strain"), "v0_hat": ("v0_hat",), "strain": ("strain",)}
#: the decimated series the figures draw: (message, signal) -> name
_FIGURE_SERIES = {("AngleEncoder", "Encoder_RaiseAngle"): "angle", ("EcuDiagObserver", "DiagObs_V0Hat"): "v0_hat",
                  ("EcuDiagReference", "DiagRef_Z1Ref"): "z1_ref"}
_SPECTRUM_SERIES = {("TipGyro", "Gyro_PitchRate"): "gyro", ("StrainGauge", "Strain_BaseStrain"): "strain"}


class ControlStream:
    """The control metrics of a trace fed block after block (see the module doc); ``path`` names
    the trace in errors. Memory: the window, and per message a bounded summary."""

    def __init__(self, sway_source: SwaySource = "auto", path: str | os.PathLike[str] | None = None) -> None:
        self.sway_source = sway_source
        self._path = None if path is None else str(path)
        self._origin: float | None = None
        self._end = -math.inf
        self._window: dict[str, list[SignalColumns]] = {}
        self._resume_s = -math.inf  # moves starting before this are measured
        self._last_step_s = -math.inf
        self._moves: dict[str, list[MoveMetrics]] = {source: [] for source in _SOURCES[sway_source]}
        self._unmeasured: list[Move] = []  # moves whose window had no LengthLoad frame
        self._seen_move = False
        self._head: dict[str, MoveMetrics] | None = None  # the no-move window
        self._lengths, self._loads = ValueCounts(), ValueCounts()
        self._spectra = {name: SegmentSpectrum() for name in _SPECTRUM_SERIES.values()}
        self._figure = {name: Decimated() for name in (*_FIGURE_SERIES.values(), "strain_m")}
        self._held_lengths: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # recent LengthLoad t, L, load
        self._strain_waiting: list[tuple[np.ndarray, np.ndarray]] = []  # strain before the first LengthLoad

    def add(self, decoder: TraceDecoder, slices: list[MessageSlice | None]) -> None:
        """One block's slices (``decoder.messages`` order): the ``also`` of ``analyse_trace``."""
        self.add_columns(dict(kept_columns(decoder, slices)))

    def add_columns(self, pieces: Mapping[str, SignalColumns]) -> None:
        """The next frames (good CRC, time order) by message name: the :data:`CONTROL_SIGNALS`
        columns of the control messages, the time stamps alone of the others."""
        pieces = {name: piece for name, piece in pieces.items() if len(piece.timestamp)}
        if not pieces:
            return
        if self._origin is None:
            self._origin = min(float(piece.timestamp[0]) for piece in pieces.values())
        self._end = max(self._end, *(float(piece.timestamp[-1]) for piece in pieces.values()))
        for name, piece in sorted(pieces.items(), key=lambda item: item[0] != "LengthLoad"):  # lengths first
            if name in CONTROL_SIGNALS and (piece.raw or piece.physical):
                self._window.setdefault(name, []).append(piece)
                self._summarise(name, piece)
        now = self._now()
        if now - self._last_step_s >= STEP_S:
            self._step(now, final=False)

    def _now(self) -> float:
        return float(seconds_after(self._origin, self._end))  # type: ignore[arg-type]

    def _summarise(self, name: str, piece: SignalColumns) -> None:
        t = seconds_after(self._origin, piece.timestamp)  # type: ignore[arg-type]
        for signal, values in piece.physical.items():
            if (name, signal) in _FIGURE_SERIES:
                self._figure[_FIGURE_SERIES[name, signal]].add(t, values)
            elif (name, signal) in _SPECTRUM_SERIES:
                self._spectra[_SPECTRUM_SERIES[name, signal]].add(t, values)
        if name == "LengthLoad" and {"LengthLoad_LadderLength", "LengthLoad_CageLoad"} <= set(piece.physical):
            length, load = piece.physical["LengthLoad_LadderLength"], piece.physical["LengthLoad_CageLoad"]
            self._lengths.add(length)
            self._loads.add(load)
            previous = self._held_lengths
            self._held_lengths = (t, length, load) if previous is None else tuple(  # type: ignore[assignment]
                np.concatenate(([old[-1]], new)) for old, new in zip(previous, (t, length, load)))
            waiting, self._strain_waiting = self._strain_waiting, []
            for strain_t, strain in waiting:
                self._add_strain_m(strain_t, strain)
        if name == "StrainGauge" and "Strain_BaseStrain" in piece.physical:
            self._add_strain_m(t, piece.physical["Strain_BaseStrain"])

    def _add_strain_m(self, t: np.ndarray, microstrain: np.ndarray) -> None:
        """The strain gauge as deflection (gain at the latest LengthLoad frame) for the figures."""
        if self._held_lengths is None:
            self._strain_waiting.append((t, microstrain))
            return
        held_t, length, load = self._held_lengths
        self._figure["strain_m"].add(t, microstrain * held_strain_gain(t, Series(held_t, length), Series(held_t, load)))

    def _step(self, now: float, final: bool) -> None:
        """Measure the moves whose window is complete, then cut the window."""
        self._last_step_s = now
        columns = {name: joined(parts) for name, parts in self._window.items()}
        self._window = {name: [part] for name, part in columns.items()}
        span = (self._origin, self._end)
        moves = [move for move in detect_moves(move_signals(columns, *span))  # type: ignore[arg-type]
                 if move.start_s >= self._resume_s]
        self._seen_move |= bool(moves)
        signals: TraceSignals | None = None
        measured = 0
        for index, move in enumerate(moves):
            end = _window_end(move, moves[index + 1] if index + 1 < len(moves) else None, now, final)
            if end is None:
                break
            signals = signals or trace_signals(columns, self._path, span)  # type: ignore[arg-type]
            metrics = self._measure(dataclasses.replace(move, end_s=end), signals)
            for source, found in (metrics or {}).items():
                self._moves[source].append(found)
            self._resume_s, measured = end, measured + 1
        pending = moves[measured:]
        if not self._seen_move and self._head is None:
            if now < WINDOW_AFTER_STOP_S + MARGIN_S and not final:
                return  # the trace's head stays: it is the window if no move comes
            signals = signals or trace_signals(columns, self._path, span)  # type: ignore[arg-type]
            self._head = self._measure(Move(0.0, None, 0.0, min(now, WINDOW_AFTER_STOP_S), "none"), signals)
        self._cut(self._origin + (pending[0].start_s if pending else now) - MARGIN_S)  # type: ignore[operator]

    def _measure(self, move: Move, signals: TraceSignals) -> dict[str, MoveMetrics] | None:
        """``move``'s metrics for every sway source measured; None (noted) without a LengthLoad frame."""
        if signals.lengths_m is None or signals.payloads_kg is None:
            self._unmeasured.append(move)
            return None
        sways = {"v0_hat": signals.v0_hat_m, "strain": signals.strain_m}
        nothing = Series(np.zeros(0), np.zeros(0))
        return {source: move_metrics(move, sways[source] or nothing, signals) for source in self._moves}

    def _cut(self, stamp_s: float) -> None:
        """Drop the window's frames before the time stamp ``stamp_s``, but the last one of each message."""
        for name, (part,) in self._window.items():
            first = max(int(np.searchsorted(part.timestamp, stamp_s)) - 1, 0)
            if first:
                self._window[name] = [SignalColumns(
                    part.timestamp[first:].copy(), part.crc_ok[first:].copy(),
                    {signal: values[first:].copy() for signal, values in part.raw.items()},
                    {signal: values[first:].copy() for signal, values in part.physical.items()})]

    def retained_frames(self) -> int:
        """Frames the window holds now (what bounds the stream's memory)."""
        return sum(len(part.timestamp) for parts in self._window.values() for part in parts)

    def report(self) -> ControlReport:
        """The control metrics of everything fed (errors as ``control_report``); once, at the end."""
        if self._origin is None:
            raise TraceError("no frame of the trace passes its CRC: nothing to measure", self._path)
        now = self._now()
        self._step(now, final=True)
        length_m, payload_kg = self._lengths.median(), self._loads.median()
        figure = {name: series.series() for name, series in self._figure.items()}
        signals = TraceSignals(
            duration_s=now, length_m=length_m, payload_kg=payload_kg, lever_active=None, angle_deg=figure["angle"],
            strain_microstrain=None, strain_m=figure["strain_m"] if length_m is not None else None,
            v0_hat_m=figure["v0_hat"], gyro_deg_s=None, z1_ref_deg=figure["z1_ref"], reference_at_rest=None)
        source, sway = choose_sway(signals, self.sway_source, self._path)
        if length_m is None or payload_kg is None:
            raise TraceError("the control metrics need the ladder length and load (LengthLoad frames) for f0 and the "
                             "strain conversion; this trace has none", self._path)
        if self._unmeasured:
            raise TraceError(f"no LengthLoad frame up to the end of the move at {self._unmeasured[0].start_s:.3f} s: "
                             "its T0 and strain conversion are unknown", self._path)
        notes = []
        moves = self._moves[source]
        if not moves:
            notes.append(f"no move: neither lever activity nor a moving reference; the trace's first "
                         f"{WINDOW_AFTER_STOP_S:g} s are one window")
            moves = [self._head[source]]  # type: ignore[index]
        if signals.z1_ref_deg is None:
            notes.append("no EcuDiagReference frames: no tracking delay (it needs z1_ref)")
        modes = schedule_modes(length_m, payload_kg)
        spectra = {name: spectrum.result() for name, spectrum in self._spectra.items()}
        expected = (modes.f0_hz, modes.f1_hz)
        return ControlReport(
            signals=signals, sway_source=source, sway=sway, modes=modes, moves=tuple(moves),
            gyro_peaks=peaks_near(spectra["gyro"], expected), strain_peaks=peaks_near(spectra["strain"], expected),
            notes=tuple(notes), spectra=spectra)


def _window_end(move: Move, following: Move | None, now: float, final: bool) -> float | None:
    """Where ``move``'s window ends (s), or None while that is not known yet (``now``: the newest frame)."""
    bound = move.stop_s + WINDOW_AFTER_STOP_S if move.stop_s is not None else math.inf
    if following is not None:  # the reference stopped before it started (else one move)
        return min(following.start_s, bound)
    if final:
        return min(now, bound)
    if now >= bound + MARGIN_S:
        return bound
    if now >= move.start_s + MAX_MOVE_S + MARGIN_S:
        return move.start_s + MAX_MOVE_S
    return None


def replay(columns: Mapping[str, MessageColumns], sway_source: SwaySource = "auto",
           path: str | os.PathLike[str] | None = None) -> ControlReport:
    """The :class:`ControlStream` report of decoded ``columns`` fed in :data:`REPLAY_SLICE_S` slices."""
    origin, end = trace_span(columns, None if path is None else str(path))
    kept = {name: _kept(name, message) for name, message in columns.items() if np.any(message.crc_ok)}
    stream = ControlStream(sway_source, path)
    starts = {name: 0 for name in kept}
    for edge in origin + REPLAY_SLICE_S * np.arange(1, math.floor((end - origin) / REPLAY_SLICE_S) + 2):
        pieces = {}
        for name, message in kept.items():
            stop = int(np.searchsorted(message.timestamp, edge))
            pieces[name] = SignalColumns(
                message.timestamp[starts[name]:stop], message.crc_ok[starts[name]:stop],
                {signal: values[starts[name]:stop] for signal, values in message.raw.items()},
                {signal: values[starts[name]:stop] for signal, values in message.physical.items()})
            starts[name] = stop
        stream.add_columns(pieces)
    return stream.report()


def _kept(name: str, message: MessageColumns) -> SignalColumns:
    """The frames of ``message`` with a good CRC, with the columns :class:`ControlStream` reads."""
    good = message.crc_ok
    physical, raw = CONTROL_SIGNALS.get(name, ((), ()))
    return SignalColumns(message.timestamp[good], good[good],
                         {signal: message.raw[signal][good] for signal in raw if signal in message.raw},
                         {signal: message.physical[signal][good] for signal in physical if signal in message.physical})
