"""A trace report as a text table (people) and as JSON with stable keys (scripts).

The bus section below; the control section (``--control``: sway, damping, settling,
tracking delay, spectra of :mod:`tools.trace.control`) by :func:`control_text` and
:func:`control_json` (schema ``CONTROL_SCHEMA``, under the report's ``control`` key).

JSON (``SCHEMA``): ``trace`` (file, format, channel, frame counts, time span),
``dbc`` (path, bitrate), ``messages`` (one object per DBC message, the fields of
:class:`~tools.trace.stats.MessageStats` plus ``id_hex``), ``unknown_ids``,
``frame_kinds`` (every frame by the kind the ECU's frame acceptance gives it,
:class:`~tools.trace.stats.FrameKinds`) and ``bus_load`` (bit counts and loads as
fractions of the capacity). Times in ms unless
the key ends in ``_s``; absent values (too few frames) are null.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from tools.trace.analyse import TraceReport
from tools.trace.control import SETTLE_FRACTION, ControlReport, MoveMetrics, SpectralPeak
from tools.trace.stats import CENSUS_COUNTS, BusSummary

SCHEMA = "ladder.trace.report/1"


def frame_kinds_line(bus: BusSummary) -> str:
    """Every frame by the kind the ECU's frame acceptance gives it (``FrameKinds``), one line."""
    kinds = ", ".join(f"{kind} {count:,}" for kind, count in dataclasses.asdict(bus.frame_kinds).items())
    return f"frame acceptance (as the ECU counts, docs/can.md): {kinds}"


def id_hex(frame_id: int, extended: bool) -> str:
    """``0x0A0`` for a standard identifier, ``0x18FF0001x`` for an extended one (candump widths)."""
    return f"0x{frame_id:08X}x" if extended else f"0x{frame_id:03X}"


def report_json(report: TraceReport) -> dict[str, Any]:
    """The report as JSON-ready dict (see the module docstring for the keys)."""
    bus, load = report.bus, report.bus.bus_load
    return {
        "schema": SCHEMA,
        "trace": {
            "path": report.path,
            "format": report.format,
            "detected_by": report.detected_by,
            "extension_format": report.extension_format,
            "size_bytes": report.size_bytes,
            "channel": report.channel,
            "channels": list(report.channels),
            **{name: getattr(bus, name) for name in CENSUS_COUNTS},
            "duration_s": load.duration_s,
        },
        "dbc": {"path": report.dbc_path, "bitrate_bit_s": load.bitrate},
        "messages": [{**dataclasses.asdict(m), "id_hex": id_hex(m.frame_id, m.extended)} for m in bus.messages],
        "unknown_ids": [{"frame_id": u.frame_id, "extended": u.extended, "id_hex": id_hex(u.frame_id, u.extended),
                         "count": u.count} for u in bus.unknown_ids],
        "frame_kinds": dataclasses.asdict(bus.frame_kinds),
        "bus_load": {key: value for key, value in dataclasses.asdict(load).items() if key != "duration_s"},
    }


def number(value: float | None, decimals: int = 3) -> str:
    """``value`` with ``decimals`` decimals, "-" when absent or not finite."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.{decimals}f}"


def count_text(value: int | None, lost: int | None = None) -> str:
    """A count ("-" when not measurable), with the frames it lost in brackets when given."""
    if value is None:
        return "-"
    return str(value) if lost is None else f"{value}({lost})"


_COLUMNS = (
    ("ID", 11, lambda m: id_hex(m.frame_id, m.extended)),
    ("message", 17, lambda m: m.name),
    ("frames", 9, lambda m: f"{m.count:,}"),
    ("cycle", 6, lambda m: number(m.cycle_time_ms, 1)),
    ("mean", 8, lambda m: number(m.cycle_mean_ms)),
    ("min", 8, lambda m: number(m.cycle_min_ms)),
    ("max", 8, lambda m: number(m.cycle_max_ms)),
    ("p99 jit", 8, lambda m: number(m.jitter_p99_ms)),
    ("gaps(lost)", 11, lambda m: count_text(m.gaps, m.frames_lost_in_gaps)),
    ("ctr rep", 7, lambda m: count_text(m.counter_repeats)),
    ("skip(lost)", 11, lambda m: count_text(m.counter_skips, m.frames_lost_by_counter)),
    ("CRC", 5, lambda m: count_text(m.crc_errors)),
    ("DLC", 5, lambda m: str(m.dlc_errors)),
)


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.2f} %"


def report_text(report: TraceReport) -> str:
    """The report as a text table (times in ms), ending with a newline."""
    bus, load = report.bus, report.bus.bus_load
    found = report.format
    if report.extension_format != report.format:
        found += f", by content; the extension says {report.extension_format or 'nothing'}"
    channel = report.channel if report.channel is not None else (report.channels[0] if report.channels else "-")
    lines = [
        f"trace   {report.path} ({found}; {report.size_bytes:,} bytes; channel {channel or '-'})",
        f"frames  {bus.frames:,} in {load.duration_s:.3f} s; error frames {bus.error_frames}, remote "
        f"{bus.remote_frames}, CAN FD {bus.fd_frames}, timestamps going backwards {bus.timestamps_backwards}",
        f"DBC     {report.dbc_path} ({load.bitrate / 1000:g} kbit/s)",
        "",
        _aligned([title for title, _, _ in _COLUMNS]),
        *(_aligned([cell(message) for _, _, cell in _COLUMNS]) for message in bus.messages),
        "",
    ]
    if all(m.crc_errors is None for m in bus.messages):
        lines.append("E2E checks (alive counter, CRC-8): left out, the DBC's messages have no E2E signals")
    if all(m.cycle_time_ms is None for m in bus.messages):
        lines.append("jitter and gaps: left out, the DBC gives no cycle times (GenMsgCycleTime)")
    if bus.unknown_ids:
        listed = ", ".join(f"{id_hex(u.frame_id, u.extended)}: {u.count:,}" for u in bus.unknown_ids)
        lines.append(f"not in the DBC ({sum(u.count for u in bus.unknown_ids):,} frames): {listed}")
    else:
        lines.append("not in the DBC: none")
    lines.append(frame_kinds_line(bus))
    lines.append(f"bus load at {load.bitrate / 1000:g} kbit/s: {_percent(load.load_exact)} with exact bit stuffing, "
                 f"{_percent(load.load_unstuffed)} unstuffed, {_percent(load.load_worst_case)} worst-case stuffing "
                 f"(the DBC's cycles predict {_percent(load.dbc_unstuffed)} unstuffed, "
                 f"{_percent(load.dbc_worst_case)} worst case)")
    if bus.fd_frames or bus.error_frames:
        lines.append(f"(bus load leaves out {bus.fd_frames} CAN FD and {bus.error_frames} error frames)")
    return "\n".join(lines) + "\n"


def _aligned(cells: list[str], columns: tuple[tuple[str, int, Any], ...] = _COLUMNS) -> str:
    """One table line: the first two columns left-aligned, the numbers right-aligned."""
    return "  ".join(f"{text:<{width}}" if i < 2 else f"{text:>{width}}"
                     for i, (text, (_, width, _)) in enumerate(zip(cells, columns))).rstrip()


# -- the control section (``--control``) --------------------------------------------------
CONTROL_SCHEMA = "ladder.trace.control/2"
SWAY_SOURCE_TEXT = {"v0_hat": "the ECU's observer estimate v0_hat (EcuDiagObserver)",
                    "strain": "the strain gauge as deflection (gain schedule's strain_to_deflection)"}


def finite(value: float | None) -> float | None:
    """``value`` as a JSON number: None for None, nan and inf."""
    return None if value is None or not math.isfinite(value) else float(value)


def move_row(metrics: MoveMetrics) -> dict[str, Any]:
    """One move's metrics as JSON-ready dict (keys: docs/trace.md)."""
    move, decay = metrics.move, metrics.decay
    return {
        "detected_by": move.detected_by, "start_s": move.start_s, "release_s": move.release_s,
        "stop_s": move.stop_s, "end_s": move.end_s, "period0_s": metrics.period0_s,
        "move_deg": finite(metrics.move_deg),
        "peak_during_m": finite(metrics.peak_during_m), "peak_after_m": finite(metrics.peak_after_m),
        "first_swing_m": finite(metrics.first_swing_m), "settling_periods": finite(metrics.settling_periods),
        "damping_ratio": finite(decay.damping_ratio) if decay else None,
        "log_decrement": finite(decay.log_decrement) if decay else None,
        "decay_extrema": decay.extrema if decay else 0,
        "tracking_delay_s": finite(metrics.tracking_delay_s),
    }


def _peaks_json(peaks: list[SpectralPeak | None] | None) -> list[dict[str, float] | None] | None:
    if peaks is None:
        return None
    return [None if peak is None else {"expected_hz": peak.expected_hz, "frequency_hz": peak.frequency_hz,
                                       "amplitude": peak.amplitude} for peak in peaks]


def control_json(report: ControlReport) -> dict[str, Any]:
    """The control section as JSON-ready dict (schema ``CONTROL_SCHEMA``, keys: docs/trace.md)."""
    signals = report.signals
    return {
        "schema": CONTROL_SCHEMA,
        "sway_source": report.sway_source,
        "length_m": signals.length_m,
        "payload_kg": signals.payload_kg,
        "f0_schedule_hz": report.modes.f0_hz,
        "f1_schedule_hz": report.modes.f1_hz,
        "period0_s": report.period0_s,
        "spectrum": {"gyro_deg_s": _peaks_json(report.gyro_peaks),
                     "strain_microstrain": _peaks_json(report.strain_peaks)},
        "moves": [{"index": index, **move_row(metrics)} for index, metrics in enumerate(report.moves, 1)],
        "notes": list(report.notes),
    }


_MOVE_COLUMNS = (
    ("move", 4, lambda i, m: str(i)),
    ("by", 9, lambda i, m: m.move.detected_by),
    ("start s", 8, lambda i, m: number(m.move.start_s)),
    ("stop s", 8, lambda i, m: number(m.move.stop_s)),
    ("move deg", 8, lambda i, m: number(m.move_deg)),
    ("peak during m", 13, lambda i, m: number(m.peak_during_m, 4)),
    ("peak after m", 12, lambda i, m: number(m.peak_after_m, 4)),
    ("first swing m", 13, lambda i, m: number(m.first_swing_m, 4)),
    ("settle T0", 9, lambda i, m: number(m.settling_periods, 2)),
    ("damping", 7, lambda i, m: number(m.decay.damping_ratio if m.decay else None)),
    ("delay s", 7, lambda i, m: number(m.tracking_delay_s)),
)


def _peaks_text(peaks: list[SpectralPeak | None] | None, unit: str) -> str:
    if peaks is None:
        return "too short to resolve"
    return ", ".join(f"f{i} -" if peak is None else f"f{i} {peak.frequency_hz:.3f} Hz ({peak.amplitude:.3g} {unit})"
                     for i, peak in enumerate(peaks))


def control_text(report: ControlReport) -> str:
    """The control section as text (m, s, deg; settling in T0), ending with a newline."""
    signals, modes = report.signals, report.modes
    lines = [
        f"control  sway from {SWAY_SOURCE_TEXT[report.sway_source]}",
        f"         L = {signals.length_m:.3f} m, load {signals.payload_kg:.1f} kg; schedule (derived): "
        f"f0 {modes.f0_hz:.3f} Hz (T0 {report.period0_s:.3f} s), f1 {modes.f1_hz:.3f} Hz",
        f"spectrum gyro: {_peaks_text(report.gyro_peaks, 'deg/s')}; strain gauge: "
        f"{_peaks_text(report.strain_peaks, 'ustrain')}",
        "",
        _aligned([title for title, _, _ in _MOVE_COLUMNS], _MOVE_COLUMNS),
        *(_aligned([cell(i, m) for _, _, cell in _MOVE_COLUMNS], _MOVE_COLUMNS)
          for i, m in enumerate(report.moves, 1)),
        f"(settle: from the largest sway until below {100 * SETTLE_FRACTION:g} % of it, '-' not within the window; "
        "damping: log decrement after the stop, '-' under two extrema; delay: cage angle behind z1_ref at half the "
        "move)",
        *(f"note: {note}" for note in report.notes),
    ]
    return "\n".join(lines) + "\n"
