"""CAN traces written with python-can's own writers, atomically.

``.log`` (candump/can-utils, readable by ``cantools decode`` and ``canplayer``),
``.asc`` (Vector ASCII), ``.blf`` (Vector binary) and ``.mf4`` (ASAM MDF 4, the
format of CANape/CANoe measurements; python-can's writer needs ``asammdf``).

Time stamps: frames recorded with ``record(t_s, frame)`` (lock-step runs) carry the
simulated time from :data:`LOCKSTEP_EPOCH_S` (2026-01-01T00:00:00Z): t = 0 s at the
run's start is written as that instant, so a lock-step ``.log`` starts near
``(1767225600.000746)`` and the fraction reads as the simulated time; frames a listener
hands over (``on_message_received``, the bus tap of real-time runs) keep the bus's time
stamps, wall-clock seconds from the Unix epoch as candump writes them. The ASC and MF4
files begin their measurement (and the ASC header's dates) at the run's start (the epoch
for lock-step runs, the writer's opening for a bus tap), not at the first frame, so that
their times equal the ``.log``'s. Frames are streamed into a
hidden temporary file next to the target (``can_io.files.StagedFile``), which replaces
the target when the trace is closed: after a complete run, and after a run stopped by
SIGINT/SIGTERM (``KeyboardInterrupt``), whose trace holds every whole frame up to the
stop. A run that fails leaves no half-written trace (and an older trace of the same
name untouched).
"""
from __future__ import annotations

import os
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any
from types import TracebackType

import can
import numpy as np

from can_io.errors import CanIoError
from can_io.files import OutputError, StagedFile, check_output_location
from can_io.mf4 import load_mf4
from can_io.nodes.frames import Frame


#: the instant (s from the Unix epoch, UTC) at which a lock-step trace's simulated t = 0 is written:
#: a whole second, so a ``.log``'s fraction is the simulated time, and a date a real log could have
#: (can-utils' log2asc takes time stamps in second 0 for "no frame yet"); float64 resolves it to 0.24 us
LOCKSTEP_EPOCH_S = int(datetime(2026, 1, 1, tzinfo=timezone.utc).timestamp())

#: frames of one MF4 channel group handed to asammdf at once
MF4_BATCH_FRAMES = 4096


class RunStartASCWriter(can.ASCWriter):
    """python-can's ASC writer whose measurement begins at ``begin(start_s)`` (the run's
    start) instead of at the first frame: ASC times (relative to that start) then equal
    the ``.log``'s time stamps minus ``start_s``, and the file's ``date`` line names that
    start too, not the writer's creation (local time, as ASC dates are)."""

    def __init__(self, file: Any, **kwargs: Any) -> None:
        super().__init__(file, **kwargs)
        self.file.seek(0)  # the header python-can wrote, dated now: begin() writes it with the start
        self.file.truncate()

    def begin(self, start_s: float) -> None:
        """Write the header for a measurement begun at ``start_s`` (s from the epoch)."""
        self.header_written = True
        self.started = self.last_timestamp = start_s
        date = self._format_header_datetime(datetime.fromtimestamp(start_s))
        self.file.write(f"date {date}\nbase hex  timestamps absolute\ninternal events logged\n"
                        f"Begin Triggerblock {date}\n")
        self.log_event("Start of measurement", start_s)


class _BatchedExtend:
    """An asammdf MDF whose ``extend`` (one call per frame from python-can's MF4 writer, about
    1 ms each) is gathered into one call per :data:`MF4_BATCH_FRAMES` frames of a channel group."""

    def __init__(self, mdf: Any) -> None:
        self._mdf = mdf
        self._pending: dict[int, list[tuple[Any, Any]]] = {}

    def extend(self, group: int, signals: list[tuple[Any, None]]) -> None:
        (times, _), (samples, _) = signals
        pending = self._pending.setdefault(group, [])
        pending.append((times, samples))
        if len(pending) == MF4_BATCH_FRAMES:
            self.flush(group)

    def flush(self, group: int | None = None) -> None:
        """Hand the gathered frames of ``group`` (every group when None) to asammdf."""
        for number in list(self._pending) if group is None else [group]:
            pending = self._pending.pop(number, [])
            if pending:
                self._mdf.extend(number, [(np.concatenate([times for times, _ in pending]), None),
                                          (np.concatenate([samples for _, samples in pending]), None)])

    def __getattr__(self, name: str) -> Any:
        return getattr(self._mdf, name)


class RunStartMF4Writer(can.MF4Writer):
    """python-can's MF4 writer whose measurement (the MDF header's start time) begins at
    ``begin(start_s)`` instead of the writer's creation: a lock-step trace's frames
    then sit at their simulated times, not at negative offsets from the wall clock. Frames
    reach asammdf in batches (:class:`_BatchedExtend`): 4x faster for a HIL run."""

    def __init__(self, file: Any, **kwargs: Any) -> None:
        load_mf4()
        super().__init__(file, **kwargs)
        self._mdf = _BatchedExtend(self._mdf)

    def begin(self, start_s: float) -> None:
        """Set the measurement's start to ``start_s`` (s from the epoch) before the first frame."""
        self._mdf.header.start_time = datetime.fromtimestamp(start_s, timezone.utc)
        self.last_timestamp = self._start_time = start_s

    def stop(self) -> None:
        self._mdf.flush()
        super().stop()


#: trace file suffix -> python-can's writer of that format (the same suffixes as can_io.defaults.TRACE_FORMATS)
WRITERS: dict[str, type[can.io.generic.MessageWriter]] = {
    ".log": can.CanutilsLogWriter, ".asc": RunStartASCWriter, ".blf": can.BLFWriter, ".mf4": RunStartMF4Writer,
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
            self._writer: Any = writer_class(self._staged.path)
        except OSError as error:
            self._staged.discard()
            raise TraceError(f"trace {self.path}: cannot write in {folder} ({error.strerror}); "
                             "choose a writable folder") from None
        except NotImplementedError as error:  # python-can's MF4 writer without asammdf
            self._staged.discard()
            raise TraceError(f"trace {self.path}: {error}") from None
        self.frames = 0
        self._open = True
        self._opened_s = time.time()
        self._begun = False

    def _begin(self, start_s: float) -> None:
        """Begin the measurement at ``start_s`` (s from the epoch) in the formats that record a start."""
        self._begun = True
        begin = getattr(self._writer, "begin", None)
        if begin is not None:
            begin(start_s)

    def record(self, t_s: float, frame: Frame) -> None:
        """Write ``frame`` at ``t_s`` s of simulated time, time stamp :data:`LOCKSTEP_EPOCH_S` + ``t_s``
        (the measurement begins at the epoch, t = 0)."""
        if not self._begun:
            self._begin(LOCKSTEP_EPOCH_S)
        self._writer.on_message_received(frame.to_message(LOCKSTEP_EPOCH_S + t_s, self.channel))
        self.frames += 1

    def on_message_received(self, msg: can.Message) -> None:
        """Write a frame a bus hands over, with its own time stamp (wall clock, s from the epoch; the
        measurement begins when this writer was opened)."""
        if not self._begun:
            self._begin(self._opened_s)
        self._writer.on_message_received(msg)
        self.frames += 1

    def close(self) -> None:
        """Finish the file and put it in place."""
        if self._open:
            self._open = False
            if not self._begun:  # no frame: a header dated at the opening
                self._begin(self._opened_s)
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
