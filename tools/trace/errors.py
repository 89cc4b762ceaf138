"""The one error type of the trace tools: says what is wrong, where, and what to do."""
from __future__ import annotations

import os


class TraceError(Exception):
    """A trace or DBC the tools cannot use; ``user_message`` is the one line to print.

    ``path`` and ``line`` (1-based, None when not line-based) say where; the message
    starts with them. ``reason`` is the message without them.
    """

    exit_code = 2

    def __init__(self, message: str, path: str | os.PathLike[str] | None = None, line: int | None = None) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.reason = message
        where = "" if path is None else (f"{path}, line {line}: " if line is not None else f"{path}: ")
        super().__init__(where + message)

    @property
    def user_message(self) -> str:
        """The one-line message to print."""
        return str(self)


#: what the error of a truncated file adds: how to read it anyway
PARTIAL_HINT = "or read the frames before the cut with --partial"


class TruncatedTraceError(TraceError):
    """A trace cut off in the middle of a frame (a copy or a recording that did not finish).

    Refused unless the reader was asked for ``partial`` reading, which then ends at the
    last whole frame and warns with :class:`TruncatedTraceWarning`.
    """

    def __init__(self, message: str, path: str | os.PathLike[str] | None = None, line: int | None = None) -> None:
        super().__init__(f"{message}; {PARTIAL_HINT}", path, line)
        self.cut = message


class TruncatedTraceWarning(UserWarning):
    """A truncated trace read up to its last whole frame (``--partial``); the text says where it was cut."""
