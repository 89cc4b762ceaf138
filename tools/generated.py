"""Generated, committed files (coefficient tables, C headers): write atomically or check.

Each generator renders its file as deterministic text; ``generate`` writes it through a
temporary file and a rename (a file that already holds the text is left untouched),
``check`` compares it with the committed one.
"""
from __future__ import annotations

from pathlib import Path

from can_io.files import write_file
from tools.errors import UserError


def write_or_check(output: Path, text: str, action: str, regenerate: str, encoding: str = "utf-8") -> int:
    """``action`` "generate": write ``text`` to ``output`` (0); "check": 0 if the file
    equals ``text``, else 1 with a message naming ``regenerate``, the command to run."""
    current = read_committed(output, action, regenerate, encoding)
    if action == "check":
        if current != text:
            print(f"{output}: stale; run `{regenerate}`")
            return 1
        print(f"{output}: up to date")
    elif current == text:
        print(f"{output}: unchanged")
    else:
        write(output, text, encoding)
        print(f"wrote {output}")
    return 0


def read_committed(output: Path, action: str, regenerate: str, encoding: str = "utf-8") -> str | None:
    """The text of ``output``. If it cannot be read: UserError naming ``regenerate`` for
    ``action`` "check", None for "generate" (which writes it)."""
    try:
        return output.read_text(encoding=encoding)
    except (OSError, UnicodeDecodeError) as error:
        if action == "check":
            raise UserError(f"{output}: cannot read it ({error}); run `{regenerate}`") from None
        return None


def write(output: Path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``output`` atomically (``can_io.files.write_file``)."""
    write_file(output, text.encode(encoding))


def replace_section(text: str, begin: str, end: str, section: str, where: Path) -> str:
    """``text`` (of the doc ``where``) with everything from the marker ``begin`` to the marker
    ``end`` replaced by ``section`` (which holds both markers); ValueError when one is missing."""
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        raise ValueError(f"{where}: the markers of the generated section ({begin!r} .. {end!r}) are missing")
    return text[:start] + section + text[stop + len(end):]
