"""The Q-format table of docs/fixed_point.md, from firmware_ref/fixed/qformats.py."""
from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from firmware_ref.fixed import qformats
from firmware_ref.fixed.qformats import QFormat
from tools.tables.files import marked

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "fixed_point.md"
BEGIN = marked("<!--", "(the Q-format table) -->")
END = "<!-- end of the generated Q-format table -->"


def render() -> str:
    """The section from BEGIN to END: a Markdown table of every entry once, in group
    order; the states holding the interpolated coefficients in one row."""
    lines = [BEGIN, "| name | group | word | Q | range | unit | meaning |", "|---|---|---|---|---|---|---|"]
    shown, cached = set(), {f"sched_{entry.name}" for entry in qformats.COEFFICIENTS}
    for table in qformats.TABLES:
        for entry in table:
            if entry.name in shown or entry.name in cached:
                continue
            shown.add(entry.name)
            word = entry.type_name + (f"[{entry.count}]" if entry.count > 1 else "")
            lines.append(f"| `{entry.name}` | {entry.group} | {word} | {entry.fraction_length} | "
                         f"{_physical(entry.minimum, entry)} .. {_physical(entry.maximum, entry)} | "
                         f"{entry.unit} | {entry.description} |")
        if table is qformats.STATES:
            lines.append("| `sched_<coefficient>` | state | as the coefficient | | | | the interpolated "
                         "coefficients of the last schedule update (cycle.State.coef) |")
    lines.append(END)
    return "\n".join(lines)


def _physical(raw: int, entry: QFormat) -> str:
    value = Fraction(raw, 1 << entry.fraction_length)
    if value.denominator == 1:
        return str(value.numerator)
    return f"{float(value):.6f}" if abs(value) >= 1000 else f"{float(value):.6g}"
