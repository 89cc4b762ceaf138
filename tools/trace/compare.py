"""Two traces side by side (`ladder trace compare A B`): every control metric with A, B and B/A.

Both traces get the same sway source (``auto``: the ECU's v0_hat only when both have
it, else the strain gauge), so the ratios compare like with like. Moves are paired in
order (move 1 of A with move 1 of B); when the counts differ, the common ones are
compared and a note says so. Figures overlay both traces (cf. the paper's Fig. 7, upper
panel uncontrolled, lower controlled; Fig. 8 on one axis).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from tools.trace.analyse import Progress, control_columns
from tools.trace.choices import SwaySource
from tools.trace.control import SETTLE_FRACTION, ControlReport, SpectralPeak, control_report
from tools.trace.outputs import ReportOutput
from tools.trace.report import SWAY_SOURCE_TEXT, control_json, finite, move_row, number

COMPARE_SCHEMA = "ladder.trace.compare/1"
#: per-move metrics compared: key of report.move_row, label, unit
MOVE_METRICS = (
    ("move_deg", "move size", "deg"),
    ("peak_during_m", "peak |v| during the move", "m"),
    ("peak_after_m", "peak |v| after the reference stops", "m"),
    ("first_swing_m", "first swing (one T0 from the start)", "m"),
    ("settling_periods", f"settling below {100 * SETTLE_FRACTION:g} % of the largest sway", "T0"),
    ("damping_ratio", "damping ratio (log decrement)", ""),
    ("tracking_delay_s", "tracking delay behind z1_ref", "s"),
)


@dataclass(frozen=True)
class Row:
    """One compared metric: A, B (None where a trace cannot give it) and B/A."""

    metric: str
    unit: str
    a: float | None
    b: float | None

    @property
    def ratio(self) -> float | None:
        if self.a is None or self.b is None or self.a == 0.0:
            return None
        return finite(self.b / self.a)


@dataclass(frozen=True, eq=False)
class Comparison:
    """Two traces' control reports, their labels and paths, the compared rows and notes."""

    labels: tuple[str, str]
    paths: tuple[str, str]
    reports: tuple[ControlReport, ControlReport]
    rows: tuple[Row, ...]
    notes: tuple[str, ...]


def _peak_amplitude(peaks: list[SpectralPeak | None] | None, index: int) -> float | None:
    return None if peaks is None or peaks[index] is None else peaks[index].amplitude


def compare_traces(paths: tuple[str | os.PathLike[str], str | os.PathLike[str]], labels: tuple[str, str],
                   dbc: str | os.PathLike[str] | None = None, channel: str | None = None,
                   sway_source: SwaySource = "auto", progress: Progress | None = None,
                   partial: bool = False) -> Comparison:
    """Decode both traces (truncated ones up to their last whole frame with ``partial``), measure
    them alike and pair their metrics."""
    columns = [control_columns(path, dbc, channel=channel, progress=progress, partial=partial) for path in paths]
    reports = [control_report(found, sway_source, path) for found, path in zip(columns, paths)]
    if sway_source == "auto" and reports[0].sway_source != reports[1].sway_source:
        reports = [control_report(found, "strain", path) for found, path in zip(columns, paths)]
    a, b = reports
    rows = [Row(f"spectrum {sensor} f{index} amplitude", unit, _peak_amplitude(getattr(a, attribute), index),
                _peak_amplitude(getattr(b, attribute), index))
            for sensor, unit, attribute in (("gyro", "deg/s", "gyro_peaks"), ("strain", "ustrain", "strain_peaks"))
            for index in (0, 1)]
    common = min(len(a.moves), len(b.moves))
    for index, (move_a, move_b) in enumerate(zip(a.moves[:common], b.moves[:common]), 1):
        row_a, row_b = move_row(move_a), move_row(move_b)
        rows += [Row(f"move {index}: {label}", unit, row_a[key], row_b[key]) for key, label, unit in MOVE_METRICS]
    notes = [f"{labels[0]} has {len(a.moves)} moves, {labels[1]} {len(b.moves)}: the first {common} are compared"
             ] if len(a.moves) != len(b.moves) else []
    if abs(a.signals.length_m - b.signals.length_m) > 0.5:
        notes.append(f"the ladder lengths differ ({a.signals.length_m:g} m, {b.signals.length_m:g} m): "
                     "the sway of the two traces is not comparable one to one")
    return Comparison(labels, tuple(str(path) for path in paths), (a, b), tuple(rows), tuple(notes))


def compare_text(comparison: Comparison) -> str:
    """The comparison as text, ending with a newline."""
    (label_a, label_b), (path_a, path_b) = comparison.labels, comparison.paths
    a = comparison.reports[0]
    width = max(len(row.metric) + len(row.unit) + 3 for row in comparison.rows)
    lines = [f"compare  A: {label_a} = {path_a}", f"         B: {label_b} = {path_b}",
             f"         sway from {SWAY_SOURCE_TEXT[a.sway_source]}; T0 {a.period0_s:.3f} s (schedule at "
             f"L = {a.signals.length_m:g} m)", "",
             f"{'metric':<{width}}  {'A':>10}  {'B':>10}  {'B/A':>8}"]
    for row in comparison.rows:
        label = f"{row.metric} ({row.unit})" if row.unit else row.metric
        lines.append(f"{label:<{width}}  {number(row.a, 4):>10}  {number(row.b, 4):>10}  {number(row.ratio):>8}")
    lines += [f"note: {note}" for note in comparison.notes]
    return "\n".join(lines) + "\n"


def compare_json(comparison: Comparison) -> dict[str, Any]:
    """The comparison as JSON-ready dict (schema ``COMPARE_SCHEMA``, keys: docs/trace.md)."""
    return {
        "schema": COMPARE_SCHEMA,
        "traces": [{"label": label, "path": path, "control": control_json(report)}
                   for label, path, report in zip(comparison.labels, comparison.paths, comparison.reports)],
        "rows": [{"metric": row.metric, "unit": row.unit, "a": finite(row.a), "b": finite(row.b),
                  "ratio": row.ratio} for row in comparison.rows],
        "notes": list(comparison.notes),
    }


def default_labels(paths: tuple[str | os.PathLike[str], str | os.PathLike[str]]) -> tuple[str, str]:
    """The file names, or "A: name" / "B: name" when both are called alike."""
    names = tuple(os.path.basename(os.fspath(path)) for path in paths)
    return names if names[0] != names[1] else (f"A: {names[0]}", f"B: {names[1]}")  # type: ignore[return-value]


def compare_output(comparison: Comparison, figures: bool = False) -> ReportOutput:
    """The comparison ready to write (text, JSON, with ``figures`` the overlaid PNGs)."""
    text = compare_text(comparison)
    drawn: dict[str, bytes] = {}
    if figures:
        from tools.trace.plots import all_figures

        drawn = all_figures(list(zip(comparison.labels, comparison.reports)))
    return ReportOutput(text, compare_json(comparison), drawn, {"Control metrics, A and B": text})
