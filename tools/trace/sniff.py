"""Which trace format a single text line belongs to (format detection, mixed-format checks)."""
from __future__ import annotations

import re

from can.io.asc import ASC_MESSAGE_REGEX

#: Lines of candump's screen output (``candump -ta``, ``candump -a``, ``log2long``), read by tools.trace.screen.
SCREEN_OUTPUT = "candump-screen"

_PATTERNS: tuple[tuple[str, re.Pattern[str]], ...] = (
    (SCREEN_OUTPUT, re.compile(r"(\([^)]*\)\s+)?\S+\s+([RT]X\s+[B-]\s+[E-]\s+)?[0-9A-Fa-f]{3,8}\s+\[\d+\]")),
    ("candump", re.compile(r"\([0-9.]*\)\s+\S+\s+[0-9A-Fa-f]+#")),
    ("csv", re.compile(r"timestamp,arbitration_id,|[-+0-9.eE]+,0x[0-9a-fA-F]+,[01],[01],[01],\d+,")),
    ("asc", re.compile(r"(date\s|base\s+(hex|dec)\b|(no\s+)?internal\s+events\s+logged|begin\s+triggerblock"
                       r"|end\s+triggerblock|//|\d+\.\d+\s+start\s+of\s+measurement)", re.IGNORECASE)),
    ("asc", ASC_MESSAGE_REGEX),
    ("trc", re.compile(r";|\d+\)\s+\d+(\.\d+)?\s|\d+\s+\d+\.\d+\s+(DT|FD|FB|FE|BI|RR|ST|EC|ER)\s")),
)


def line_format(line: str) -> str | None:
    """``candump``, ``asc``, ``trc``, ``csv``, :data:`SCREEN_OUTPUT`, or None, for a stripped line."""
    for name, pattern in _PATTERNS:
        if pattern.match(line):
            return name
    return None
