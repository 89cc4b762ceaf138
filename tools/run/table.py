"""The table of ``ladder run``: every figure with a stable id, its value and unit, and its
acceptance bound (an operator and a number, the lengths and loads, and a condition on
the run, where the bound is defined and why not elsewhere).

Which bound applies where, and why: docs/controller.md, section 8 ("`ladder run`: its
table, where each bound applies"). A bound outside its domain gives the row ``n/a (defined for ...)``, neither
pass nor FAIL.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

Operator = Literal["<=", ">="]
Status = Literal["pass", "fail", "n/a", "reported"]


@dataclass(frozen=True)
class Domain:
    """A region of ladder length (m) and cage payload (kg), and optionally a condition on
    the run's own figures (in words, and whether this run meets it), with the reason it is
    drawn there."""

    reason: str
    min_length_m: float = 0.0
    max_payload_kg: float = math.inf
    condition: str = ""
    condition_met: bool = True

    def holds(self, length_m: float, payload_kg: float) -> bool:
        """True when (length_m, payload_kg) lies inside the region and the run meets the condition."""
        return length_m >= self.min_length_m and payload_kg <= self.max_payload_kg and self.condition_met

    def describe(self) -> str:
        """The region in words, e.g. ``L >= 30 m``."""
        parts = [f"L >= {self.min_length_m:g} m"] if self.min_length_m > 0.0 else []
        if math.isfinite(self.max_payload_kg):
            parts.append(f"payload <= {self.max_payload_kg:g} kg")
        if self.condition:
            parts.append(self.condition)
        return ", ".join(parts) or "every length and load"

    def as_json(self) -> dict[str, Any]:
        return {"min_length_m": self.min_length_m,
                "max_payload_kg": None if math.isinf(self.max_payload_kg) else self.max_payload_kg,
                "condition": self.condition or None, "condition_met": self.condition_met, "reason": self.reason}


@dataclass(frozen=True)
class Bound:
    """``value OPERATOR limit``, or else ``alternative_met``; ``shown``: the bound as printed
    (default from operator and limit in the figure's unit); ``defined_for``: where it applies
    (None: everywhere); ``alternative_met``: this run meets the bound's alternative (another
    figure's bound, named in ``shown``: "<= 3 % or <= 5 mm"), so the figure passes whatever its value."""

    operator: Operator
    limit: float
    shown: str | None = None
    defined_for: Domain | None = None
    alternative_met: bool = False

    def accepts(self, value: float) -> bool:
        """``value`` meets the limit (the alternative aside)."""
        return value <= self.limit if self.operator == "<=" else value >= self.limit


@dataclass(frozen=True)
class Figure:
    """One row: ``key`` (stable id, the key in metrics.json), ``label`` (printed), ``value``
    in ``unit`` ("" a ratio printed in %, "x" a ratio printed as a factor, else the unit;
    nan: not measured in this run) and its bound (None: reported only)."""

    key: str
    label: str
    value: float
    unit: str
    bound: Bound | None = None


@dataclass(frozen=True)
class Row:
    """A figure judged at one length and payload."""

    figure: Figure
    status: Status
    note: str = ""

    @property
    def failed(self) -> bool:
        return self.status == "fail"


def judge(figure: Figure, length_m: float, payload_kg: float) -> Row:
    """The row of ``figure`` at ``length_m`` (m) and ``payload_kg`` (kg)."""
    bound = figure.bound
    if bound is None:
        return Row(figure, "reported")
    if bound.defined_for is not None and not bound.defined_for.holds(length_m, payload_kg):
        return Row(figure, "n/a", f"n/a (defined for {bound.defined_for.describe()})")
    if bound.alternative_met or (math.isfinite(figure.value) and bound.accepts(figure.value)):
        return Row(figure, "pass", "pass")
    return Row(figure, "fail", "FAIL")


def format_value(value: float, unit: str) -> str:
    """``value`` as printed in the table's value column."""
    if not math.isfinite(value):
        return "-" if math.isnan(value) else f"{value}"
    if unit == "":
        return f"{value:.1%}"
    if unit == "x":
        return f"{value:.2f}x"
    if unit == "m":  # a sway: millimetres
        return f"{round(value * 1e3, 1) + 0.0:.1f} mm"
    return f"{round(value, 2) + 0.0:.2f} {unit}"


def shown_bound(bound: Bound | None, unit: str) -> str:
    """The bound as printed in the table's bound column ("" for none)."""
    if bound is None:
        return ""
    if bound.shown is not None:
        return bound.shown
    limit = f"{bound.limit:.0%}" if unit == "" else f"{bound.limit:g}{'x' if unit == 'x' else ' ' + unit}"
    return f"{bound.operator} {limit}"


def table_text(rows: list[Row]) -> str:
    """The printed table: figure, value, bound, result (where an n/a bound is defined)."""
    width = max(len(row.figure.label) for row in rows)
    lines = [f"{'figure':<{width}}  {'value':>10}  {'bound':<9} result"]
    for row in rows:
        figure = row.figure
        lines.append(f"{figure.label:<{width}}  {format_value(figure.value, figure.unit):>10}  "
                     f"{shown_bound(figure.bound, figure.unit):<9} {row.note}".rstrip())
    return "\n".join(lines)


def row_json(row: Row) -> dict[str, Any]:
    """One figure of metrics.json (keyed by its id in the document)."""
    figure, bound = row.figure, row.figure.bound
    return {
        "label": figure.label,
        "value": figure.value if math.isfinite(figure.value) else None,
        "unit": "ratio" if figure.unit in ("", "x") else figure.unit,
        "bound": None if bound is None else {
            "operator": bound.operator, "limit": bound.limit, "shown": shown_bound(bound, figure.unit),
            "defined_for": None if bound.defined_for is None else bound.defined_for.as_json()},
        "status": row.status,
    }
