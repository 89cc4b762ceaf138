"""Which trace format a single text line belongs to (format detection, mixed-format checks)."""
from __future__ import annotations

import re
from collections.abc import Callable

#: Lines of candump's screen output (``candump -ta``, ``candump -a``, ``log2long``), read by tools.trace.screen.
SCREEN_OUTPUT = "candump-screen"



def asc_frame_line(line: str) -> re.Match[str] | None:
    """Whether ``line`` is a frame line of an ASC file (python-can's ``ASC_MESSAGE_REGEX``), python-can
    imported on the first call: a candump log matches an earlier pattern and never imports it (0.1-0.2 s)."""
    from can.io.asc import ASC_MESSAGE_REGEX

    return ASC_MESSAGE_REGEX.match(line)


_PATTERNS: tuple[tuple[str, Callable[[str], re.Match[str] | None]], ...] = (
    (SCREEN_OUTPUT, re.compile(r"(\([^)]*\)\s+)?\S+\s+([RT]X\s+[B-]\s+[E-]\s+)?[0-9A-Fa-f]{3,8}\s+\[\d+\]").match),
    ("candump", re.compile(r"\([0-9.]*\)\s+\S+\s+[0-9A-Fa-f]+#").match),
    ("csv", re.compile(r"timestamp,arbitration_id,|[-+0-9.eE]+,0x[0-9a-fA-F]+,[01],[01],[01],\d+,").match),
    ("asc", re.compile(r"(date\s|base\s+(hex|dec)\b|(no\s+)?internal\s+events\s+logged|begin\s+triggerblock"
                       r"|end\s+triggerblock|//|\d+\.\d+\s+start\s+of\s+measurement)", re.IGNORECASE).match),
    ("asc", asc_frame_line),
    ("trc", re.compile(r";|\d+\)\s+\d+(\.\d+)?\s|\d+\s+\d+\.\d+\s+(DT|FD|FB|FE|BI|RR|ST|EC|ER)\s").match),
)


def line_format(line: str) -> str | None:
    """``candump``, ``asc``, ``trc``, ``csv``, :data:`SCREEN_OUTPUT`, or None, for a stripped line."""
    for name, matches in _PATTERNS:
        if matches(line):
            return name
    return None
