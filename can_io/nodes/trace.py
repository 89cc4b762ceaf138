"""CAN traces written with python-can's own writers, atomically.

``.log`` (candump/can-utils, readable by ``cantools decode`` and ``canplayer``),
``.asc`` (Vector ASCII) and ``.blf`` (Vector binary). Frames are streamed into a
hidden temporary file next to the target (``can_io.files.StagedFile``), which replaces
the target when the trace is closed: after a complete run, and after a run stopped by
SIGINT/SIGTERM (``KeyboardInterrupt``), whose trace holds every whole frame up to the
stop. A run that fails leaves no half-written trace (and an older trace of the same
name untouched).
"""
from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType

import can

from can_io.errors import CanIoError
from can_io.files import OutputError, StagedFile, check_output_location
from can_io.nodes.frames import Frame

#: trace file suffix -> python-can's writer of that format (the same suffixes as can_io.defaults.TRACE_FORMATS)
WRITERS: dict[str, type[can.io.generic.MessageWriter]] = {
    ".log": can.CanutilsLogWriter, ".asc": can.ASCWriter, ".blf": can.BLFWriter,
}


class TraceError(CanIoError):
    """A trace file that cannot be written (unknown format, missing folder, no permission)."""


def check_trace_path(path: str | os.PathLike[str]) -> type[can.io.generic.MessageWriter]:
    """The writer class for ``path``; TraceError for an unknown suffix or a location that
    cannot be written (``can_io.files.check_output_location``). A missing folder is no
    mistake: the writer creates it."""
    path = Path(path)
    writer_class = WRITERS.get(path.suffix.lower())
    if writer_class is None:
        raise TraceError(f"trace {path}: unknown format {path.suffix!r}; name the file with one of {', '.join(WRITERS)}")
    try:
        check_output_location(path, "trace")
    except OutputError as error:
        raise TraceError(str(error)) from None
    return writer_class


class TraceWriter(can.Listener):
    """Atomic trace file: ``record(t_s, frame)`` (or, as a python-can listener,
    ``on_message_received``), then ``close()``; ``abort()`` (or leaving a ``with``
    block by an exception) discards it, except a ``KeyboardInterrupt`` (SIGINT, SIGTERM
    as ``tools.interrupt`` raises it), which closes it: the frames so far are kept.
    ``frames`` counts what was written."""

    def __init__(self, path: str | os.PathLike[str], channel: str = "can0") -> None:
        self.path = Path(path)
        writer_class = check_trace_path(self.path)
        folder = self.path.parent
        self.channel = channel
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise TraceError(f"trace {self.path}: cannot create folder {folder} ({error.strerror}); "
                             "choose a writable folder") from None
        try:
            self._staged = StagedFile(self.path)
        except OutputError as error:
            raise TraceError(f"trace {error}") from None
        try:
            self._writer = writer_class(self._staged.path)
        except OSError as error:
            self._staged.discard()
            raise TraceError(f"trace {self.path}: cannot write in {folder} ({error.strerror}); "
                             "choose a writable folder") from None
        self.frames = 0
        self._open = True

    def record(self, t_s: float, frame: Frame) -> None:
        """Write ``frame`` with time stamp ``t_s`` (s)."""
        self._writer.on_message_received(frame.to_message(t_s, self.channel))
        self.frames += 1

    def on_message_received(self, msg: can.Message) -> None:
        self._writer.on_message_received(msg)
        self.frames += 1

    def close(self) -> None:
        """Finish the file and put it in place."""
        if self._open:
            self._open = False
            self._writer.stop()
            try:
                self._staged.commit()
            except OutputError as error:
                raise TraceError(f"trace {error}") from None

    def abort(self) -> None:
        """Discard the trace."""
        if self._open:
            self._open = False
            self._writer.stop()
            self._staged.discard()

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if kind is None or issubclass(kind, KeyboardInterrupt):
            self.close()
        else:
            self.abort()
