"""Opening a trace file: format detection and block readers for every format.

Formats: candump ``-L`` logs (``.log``, read by the fast reader of
:mod:`tools.trace.candump`), candump's screen output with time stamps (``candump -ta``,
``log2long``: :mod:`tools.trace.screen`), Vector ASC (``.asc``), Vector BLF (``.blf``), ASAM MDF 4
(``.mf4``, python-can's reader on ``asammdf``), PEAK TRC (``.trc``) and python-can CSV
(``.csv``), the last five through python-can's readers;
any of them gzip-compressed (``.log.gz``). The format is taken from the content when
the content says it (so a ``.log`` that holds ASC is read as ASC), else from the
extension. Text files read through python-can are watched line by line: a line of
another format, a frame line the reader could not turn into a frame, a warning of the
reader (it could not read a line or object) and a truncated end (a last line without
its newline; an ASC trigger block without its ``End TriggerBlock``; a BLF shorter than
its header says) are refused with the line number or byte position.
"""
from __future__ import annotations

import gc
import gzip
import io
import logging
import os
import re
import struct
import sys
import warnings
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

from can_io.mf4 import load_mf4

from tools.trace.candump import read_candump
from tools.trace.errors import TraceError, TruncatedTraceError, TruncatedTraceWarning
from tools.trace.frames import ChannelNames, FrameBlock, block_from_messages
from tools.trace.sniff import SCREEN_OUTPUT, asc_frame_line, line_format

if TYPE_CHECKING:
    import can

EXTENSIONS = {".log": "candump", ".asc": "asc", ".blf": "blf", ".mf4": "mf4", ".trc": "trc", ".csv": "csv"}
#: format -> the name of python-can's reader class (python-can is imported for these formats alone)
READERS = {"asc": "ASCReader", "blf": "BLFReader", "mf4": "MF4Reader", "trc": "TRCReader", "csv": "CSVReader"}
#: the first bytes of an MDF 4 file: finalised ("MDF     ") or still being written ("UnFinMF ")
MDF_SIGNATURES = (b"MDF     4", b"UnFinMF ")
BLOCK_MESSAGES = 8192
SNIFF_BYTES = 8192
_ASC_BLOCK = re.compile(r"(begin|end)\s+triggerblock\b", re.IGNORECASE)
SUPPORTED = "candump -L .log, candump -ta screen output, Vector .asc and .blf, ASAM MDF 4 .mf4, PEAK .trc, python-can .csv (each also .gz)"

#: Lines that must each give one frame, per python-can text format.
_FRAME_LINE = {
    "asc": asc_frame_line,
    "trc": re.compile(r"\d+\)?\s+\d+(\.\d+)?\s+((\d+\s+)?(Rx|Tx)|DT|FD|FB|FE|BI|RR)\b"
                      r"|\d+\)\s+\d+\s+(?!FFFFFFFF\b)[0-9A-Fa-f]{3,8}\s+\d\s").match,
    "csv": lambda line: not line.startswith("timestamp,"),
}


class TraceReader:
    """An open trace: ``format``, ``detected_by`` ("content" or "extension"), ``size`` (bytes on disk).

    Iterate ``blocks()``; ``position()`` is how far the reader got on disk (bytes), for progress reports;
    ``channels`` names the channels the frames refer to. Use as a context manager. A file cut off in
    the middle of a frame raises :class:`TruncatedTraceError`; with ``partial`` the blocks end at its
    last whole frame instead, with a :class:`TruncatedTraceWarning` saying where it was cut.
    """

    def __init__(self, path: str | os.PathLike[str], partial: bool = False) -> None:
        self.path = str(path)
        self.partial = partial
        self.channels = ChannelNames()
        try:
            self._raw = open(path, "rb")  # closed by close()
        except FileNotFoundError:
            raise TraceError("no such file; check the path", path) from None
        except IsADirectoryError:
            raise TraceError("is a directory, not a trace file", path) from None
        except OSError as error:
            raise TraceError(f"cannot open: {error.strerror}", path) from None
        self.size = os.fstat(self._raw.fileno()).st_size
        compressed = Path(self.path).suffix.lower() == ".gz"
        self._stream: BinaryIO = self._raw
        try:
            head = self._opened(compressed).read(SNIFF_BYTES)
            self._raw.seek(0)
            self._stream = self._opened(compressed)
        except (OSError, EOFError, zlib.error) as error:
            self.close()
            raise TraceError(f"cannot decompress ({error}); is it a damaged gzip file?", path) from None
        extension = (Path(self.path).with_suffix("") if compressed else Path(self.path)).suffix.lower()
        #: the format the extension names (None for another extension)
        self.extension_format = EXTENSIONS.get(extension)
        try:
            self.format, self.detected_by = detect_format(head, extension)
        except TraceError as error:
            self.close()
            raise TraceError(str(error), path, error.line) from None

    def _opened(self, compressed: bool) -> BinaryIO:
        return gzip.GzipFile(fileobj=self._raw, mode="rb") if compressed else self._raw

    def __enter__(self) -> TraceReader:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        self._stream.close()
        self._raw.close()

    def position(self) -> int:
        return self._raw.tell() if not self._raw.closed else self.size

    def blocks(self) -> Iterator[FrameBlock]:
        """Blocks of frames in file order; raises :class:`TraceError` for a bad file."""
        try:
            yield from self._format_blocks()
        except TruncatedTraceError as cut:
            if not self.partial:
                raise
            where = cut.path if cut.line is None else f"{cut.path}, line {cut.line}"
            warnings.warn(TruncatedTraceWarning(f"{where}: truncated ({cut.cut.split('; ')[0]}); read up to the last "
                                                "whole frame before the cut (--partial)"), stacklevel=2)

    def _format_blocks(self) -> Iterator[FrameBlock]:
        try:
            if self.format == "candump":
                yield from read_candump(self._stream, self.path, self.channels)
            elif self.format == SCREEN_OUTPUT:
                from tools.trace.screen import read_screen  # python-can's candump parser

                yield from read_screen(self._stream, self.path, self.channels)
            elif self.format == "blf":
                counted = _CountedReads(self._stream)
                reader = python_can_reader("blf")(counted)
                yield from self._python_can_blocks(reader, None)
                if reader.file_size > counted.bytes:  # the writer puts the size in the header when it closes
                    raise TruncatedTraceError(f"BLF file is truncated: its header says {reader.file_size:,} bytes, "
                                              f"it holds {counted.bytes:,}; copy or export it again", self.path)
            elif self.format == "mf4":
                yield from self._python_can_blocks(self._mf4_reader(), None)
            else:
                text = io.TextIOWrapper(self._stream, encoding="utf-8", newline=None)
                lines = _WatchedLines(text, self.format, self.path)
                yield from self._python_can_blocks(python_can_reader(self.format)(lines), lines)
        except (EOFError, zlib.error, gzip.BadGzipFile) as error:  # not read partially: the last chunk is lost
            raise TraceError(f"the compressed data is damaged or truncated ({error})", self.path) from None

    def _mf4_reader(self) -> can.MF4Reader:
        """python-can's MF4 reader on the file (asammdf reads the whole MDF structure when it opens)."""
        compressed = self._stream is not self._raw
        load_mf4()
        try:
            return python_can_reader("mf4")(io.BytesIO(self._stream.read()) if compressed else self.path)
        except NotImplementedError as error:  # python-can without asammdf
            failure = f"cannot read MF4: {error}"
        except Exception as error:  # noqa: BLE001 - asammdf raises many kinds for a damaged file
            failure = (f"MF4 file is damaged or truncated (asammdf: {type(error).__name__}: {error}); an MDF file "
                       "is readable only when its writer closed it: copy or export it again")
        hook = sys.unraisablehook
        sys.unraisablehook = lambda _: None  # asammdf's __del__ of the file it failed to open complains on stderr
        try:
            gc.collect()
        finally:
            sys.unraisablehook = hook
        raise TraceError(failure, self.path)

    def _python_can_blocks(self, reader: can.io.generic.MessageReader,
                           lines: _WatchedLines | None) -> Iterator[FrameBlock]:
        from can.io.blf import BLFParseError

        batch: list[can.Message] = []
        iterator = iter(reader)
        warnings: list[tuple[str, int | None]] = []
        logger = logging.getLogger(type(reader).__module__)

        def hold_back(record: logging.LogRecord) -> bool:
            """Keep the reader's warnings (with where it was) off stderr, to refuse the file with them."""
            if record.levelno < logging.WARNING:
                return True
            warnings.append((record.getMessage(), lines.number if lines is not None else None))
            return False

        logger.addFilter(hold_back)
        try:
            while True:
                try:
                    message = next(iterator, None)
                except TruncatedTraceError:
                    if batch:  # the frames before the cut, for a partial read
                        yield block_from_messages(batch, self.channels)
                    raise
                except (ValueError, IndexError, KeyError, struct.error, BLFParseError, NotImplementedError,
                        zlib.error) as error:
                    detail = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
                    failure = self._reader_error(detail, lines.number if lines is not None else None)
                    if isinstance(failure, TruncatedTraceError) and batch:
                        yield block_from_messages(batch, self.channels)
                    raise failure from None
                if warnings:
                    raise self._reader_error(*warnings[0])
                if message is None:
                    break
                if lines is not None:
                    lines.frame_read()
                batch.append(message)
                if len(batch) == BLOCK_MESSAGES:
                    yield block_from_messages(batch, self.channels)
                    batch = []
        finally:
            logger.removeFilter(hold_back)
        if batch:
            yield block_from_messages(batch, self.channels)
        if lines is not None:
            lines.finish()

    def _reader_error(self, detail: str, line: int | None) -> TraceError:
        """python-can could not read the file: at ``line`` of a text format, else near the byte read last."""
        name = self.format.upper()
        if line is None:
            message = f"{name} file is damaged or truncated near byte {self.position()} (python-can: {detail})"
            at_end = self._raw.closed or self._raw.tell() >= self.size  # the binary reader ran out of bytes
            return (TruncatedTraceError if at_end else TraceError)(message, self.path)
        return TraceError(f"python-can's {name} reader cannot read this line ({detail}); fix or remove it",
                          self.path, line)


def python_can_reader(trace_format: str) -> type[Any]:
    """python-can's reader class of ``trace_format`` (a key of :data:`READERS`, e.g. ``can.ASCReader``),
    python-can imported here: a candump log never needs it (0.1-0.2 s of start-up)."""
    import can

    reader: type[Any] = getattr(can, READERS[trace_format])
    return reader


class _CountedReads:
    """A binary stream for python-can's BLF reader that counts the bytes read (``bytes``)."""

    def __init__(self, stream: BinaryIO) -> None:
        self._stream, self.bytes = stream, 0

    def read(self, size: int = -1) -> bytes:
        data = self._stream.read(size)
        self.bytes += len(data)
        return data

    def close(self) -> None:
        """python-can closes its file when done; the reader closes ours."""


class _WatchedLines:
    """The lines of a text trace for a python-can reader, counted and checked.

    Refuses a line that belongs to another format (a mixed file), a frame line (see
    ``_FRAME_LINE``) that the reader skipped without giving a frame, and a truncated
    end: a last line without its newline, an ASC ``Begin Triggerblock`` without its
    ``End TriggerBlock``.
    """

    def __init__(self, text: io.TextIOWrapper, trace_format: str, path: str) -> None:
        self._text, self._format, self._path = text, trace_format, path
        self._is_frame_line = _FRAME_LINE[trace_format]
        self.number = 0
        self._pending: list[int] = []
        self._open_block: int | None = None  # line of an ASC Begin Triggerblock not yet ended

    def __iter__(self) -> _WatchedLines:
        return self

    def __next__(self) -> str:
        try:
            line = next(self._text)
        except UnicodeDecodeError:
            raise TraceError(f"not UTF-8 text: {self._format.upper()} files are text; is the file damaged?",
                             self._path, self.number + 1) from None
        self.number += 1
        stripped = line.strip()
        block = _ASC_BLOCK.match(stripped) if self._format == "asc" else None
        if block is not None:
            self._open_block = self.number if block.group(1).lower() == "begin" else None
        elif stripped and not line.endswith("\n"):
            raise TruncatedTraceError(f"the file ends in the middle of this line: truncated? {stripped[:120]!r} has "
                                      f"no newline, which the {self._format.upper()} writer puts after every line; "
                                      "remove the cut-off line (or end it with a newline if it is whole)",
                                      self._path, self.number)
        if stripped:
            found = line_format(stripped)
            if found is not None and found != self._format:
                raise TraceError(f"this line is in {found} format but the file is {self._format.upper()} "
                                 f"(from its start): {stripped[:120]!r}; the file mixes formats: split it into one "
                                 "file per format (or convert it)", self._path, self.number)
            if self._is_frame_line(stripped):
                self._pending.append(self.number)
        return line

    def close(self) -> None:
        """python-can closes its file when done; the reader closes ours."""

    def frame_read(self) -> None:
        """The reader gave a frame: it must come from the one frame line read since the last."""
        if len(self._pending) > 1:
            self._refuse(self._pending[0])
        self._pending.clear()

    def finish(self) -> None:
        if self._pending:
            self._refuse(self._pending[0])
        if self._open_block is not None:
            raise TruncatedTraceError(f"the file ends without the `End TriggerBlock` of the trigger block begun on "
                                      f"line {self._open_block}: truncated? an ASC writer closes every block; copy or "
                                      "export the trace again (or add the line if the trace is whole)",
                                      self._path, self.number)

    def _refuse(self, number: int) -> None:
        raise TraceError(f"python-can's {self._format.upper()} reader skipped this frame line without reading it; "
                         "it is damaged or in an unsupported variant: fix or remove it", self._path, number)


def detect_format(head: bytes, extension: str) -> tuple[str, str]:
    """(format, how it was found: "content" or "extension") from the first bytes and the extension."""
    by_extension = EXTENSIONS.get(extension)
    if not head:
        raise TraceError("the file is empty; record a trace first (for instance `candump -L vcan0 > trace.log`)")
    if head.startswith(b"LOGG"):
        by_content = "blf"
    elif head.startswith(MDF_SIGNATURES):
        by_content = "mf4"
    else:
        text = head.decode("utf-8", "replace").lstrip("\ufeff")
        lines = text.splitlines()
        complete = lines[:-1] if len(head) == SNIFF_BYTES and len(lines) > 1 else lines
        meaningful = [(n, line.strip()) for n, line in enumerate(complete, 1) if line.strip()]
        if not meaningful and len(head) < SNIFF_BYTES:
            raise TraceError("the file holds no CAN frames (only blank lines)")
        number, first = meaningful[0] if meaningful else (1, "")
        by_content = line_format(first)
        if by_content is None and by_extension is None:
            raise TraceError(f"cannot tell the trace format from the extension {extension or '(none)'!r} or the "
                             f"first line {first[:60]!r}; supported: {SUPPORTED}", line=number)
        if by_content is None and re.search(r"[\x00-\x08\x0e-\x1f]", text):
            raise TraceError(f"binary data, but the extension {extension!r} names a text format; "
                             f"supported: {SUPPORTED}")
    return (by_content, "content") if by_content is not None else (by_extension, "extension")
