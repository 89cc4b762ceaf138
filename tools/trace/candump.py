"""Fast reader of ``candump -L`` logs: ``(1700000000.000123) vcan0 123#DEADBEEF``.

A chunk of lines is parsed with whole-array numpy operations (positions of the
delimiters, then one gather per field), never a Python object per frame. It reads
what python-can's ``CanutilsLogReader`` reads, frame for frame: standard (3 hex
digits) and extended (more) identifiers, remote frames (``123#R``, ``123#R4``), CAN FD
(``123##1DATA``), error frames (``20000080#...``), the optional direction suffix
`` R``/`` T``, blank lines, CR-LF line ends and runs of blanks. A line that is not in
this format is refused with a :class:`TraceError` naming the line and what is wrong.
"""
from __future__ import annotations

import re
from collections.abc import Iterator
from typing import BinaryIO

import numpy as np

from tools.trace.errors import TraceError, TruncatedTraceError
from tools.trace.frames import CLASSIC_DATA_BYTES, ChannelNames, FrameBlock
from tools.trace.sniff import line_format

CHUNK_BYTES = 1 << 20  # about 23,000 lines: a few MB of temporaries per chunk
MAX_LINE_BYTES = 1 << 16
FD_DATA_BYTES = 64
MAX_ID_DIGITS = 8
MAX_TIMESTAMP_DIGITS = 18  # int64 holds the digits without the point
MAX_INTEGER_DIGITS = 12  # whole microseconds stay below 2**63
CAN_ERR_FLAG = 0x20000000
CAN_ERR_BUSERROR = 0x00000080
CAN_ID_MASK = 0x1FFFFFFF
FORMAT_HINT = "expected `(seconds) channel ID#hexdata` as written by `candump -L`"

_HEX = np.full(256, 255, np.uint8)
_DIGIT = np.full(256, 255, np.uint8)
for _value, _char in enumerate(b"0123456789abcdef"):
    _HEX[_char] = _HEX[ord(chr(_char).upper())] = _value
    if _value < 10:
        _DIGIT[_char] = _value
_POW10 = 10 ** np.arange(MAX_TIMESTAMP_DIGITS + 1, dtype=np.int64)
_EXACT_FLOAT_LIMIT = 1 << 53
MAX_ROW = 256  # longest line read: a 64-byte CAN FD frame with a 15-character channel fits
_DIRECTIONS = np.frombuffer(b"RTrt", np.uint8)
_BLANKS = re.compile(rb"[ \t\r\f\v]+")
_LINE_EDGES = re.compile(rb" ?\n ?")
_ODD_WHITESPACE = re.compile(rb"[\t\r\f\v]|  |^ | $", re.MULTILINE)


def read_candump(file: BinaryIO, path: str, channels: ChannelNames,
                 chunk_bytes: int = CHUNK_BYTES) -> Iterator[FrameBlock]:
    """Blocks of frames of a candump log read from a binary file, chunk by chunk."""
    line = 1
    rest = b""
    while piece := file.read(chunk_bytes):
        text = rest + piece
        cut = text.rfind(b"\n") + 1
        if cut == 0:
            if len(text) > MAX_LINE_BYTES:
                raise TraceError(f"line longer than {MAX_LINE_BYTES} bytes: not a candump log; {FORMAT_HINT}",
                                 path, line)
            rest = text
            continue
        rest = text[cut:]
        block = parse_candump(text[:cut], path, channels, line)
        line += text.count(b"\n", 0, cut)
        if block is not None:
            yield block
    cut_line = rest.rstrip(b"\r")
    if cut_line.strip():  # candump ends every line with a newline: a last line without one was cut off
        try:
            parse_candump(cut_line, path, channels, line)
        except TraceError as garbled:  # say what is wrong with it
            raise TruncatedTraceError(garbled.reason, path, line) from None
        raise TruncatedTraceError(f"the file ends in the middle of this line: truncated? {_shown(cut_line)!r} has no "
                                  "newline, which `candump -L` writes after every frame; remove the cut-off line (or "
                                  "end it with a newline if it is whole)", path, line)


def parse_candump(text: bytes, path: str, channels: ChannelNames, first_line: int = 1) -> FrameBlock | None:
    """The frames of whole candump lines (``first_line`` numbers the first); None if all blank.

    ``text`` must start at a line start; only its last line may lack the newline.
    Tabs, CR, runs of blanks and blanks at the line ends are normalised only when the
    strict parse fails, so the common case pays nothing for them.
    """
    lines = _Lines(text)
    if not lines.parse() and _ODD_WHITESPACE.search(text):
        lines = _Lines(_LINE_EDGES.sub(b"\n", _BLANKS.sub(b" ", text)).strip(b" "))
        lines.parse()
    if not lines.ok.all():
        bad = int(np.argmin(lines.ok))
        number = int(lines.numbers[bad])
        raw = text.split(b"\n", number + 1)[number].rstrip(b"\r")
        unterminated = not text.endswith(b"\n") and number == text.count(b"\n")
        raise TraceError(explain_line(raw, unterminated), path, first_line + number)
    return lines.block(channels) if len(lines.starts) else None


class _Lines:
    """Whole-array parse of the non-blank lines of ``text``; ``ok`` marks the good lines.

    ``rows`` holds every line as one row of a byte matrix (a copy of the bytes from its
    start, ``width`` wide; bytes past a line's end belong to the next lines and are
    masked). Field positions are columns of ``rows``: scalars when every line has the
    layout of the first (one ``candump`` session: same timestamp width, channel and ID
    length), else one column per line, found from the delimiters.
    """

    def __init__(self, text: bytes) -> None:
        buf = np.frombuffer(text, np.uint8)
        newlines = np.flatnonzero(buf == ord("\n"))
        ends = newlines if text.endswith(b"\n") else np.append(newlines, len(buf))
        starts = np.concatenate(([0], newlines + 1))[: len(ends)]
        filled = np.flatnonzero(ends > starts)
        self.numbers, self.text = filled, text
        self.starts, self.lengths = starts[filled], (ends - starts)[filled]
        self.ok = self.lengths <= MAX_ROW
        width = int(self.lengths[self.ok].max(initial=1))
        padded = np.zeros(len(buf) + MAX_ROW, np.uint8)
        padded[: len(buf)] = buf
        window = np.lib.stride_tricks.as_strided(padded, (max(len(buf), 1), width), (1, 1), writeable=False)
        self.rows = window[np.minimum(self.starts, len(buf) - 1)]

    def parse(self) -> bool:
        """Parse every line; True when all are good."""
        if not len(self.starts):
            return True
        ok, lengths = self.ok, self.lengths
        columns = self._uniform_columns() or self._row_columns()
        space1, space2, token_end, hash1, point = columns
        ok &= (self._at(0) == ord("(")) & (self._at(space1 - 1) == ord(")")) & (self._at(space1) == ord(" "))
        ok &= (self._at(space2) == ord(" ")) & (space2 - space1 >= 2) & (self._at(hash1) == ord("#"))
        has_direction = token_end < lengths
        ok &= ~has_direction | ((lengths - token_end == 2) & np.isin(self._at(token_end + 1), _DIRECTIONS))
        self.is_fd = self._at(hash1 + 1) == ord("#")
        self.id_start, self.id_digits = space2 + 1, hash1 - space2 - 1
        ok &= (self.id_digits >= 1) & (self.id_digits <= MAX_ID_DIGITS)
        after_hash = self._at(hash1 + 1)
        self.is_remote = (after_hash == ord("R")) | (after_hash == ord("r"))
        data_start = np.where(self.is_fd, hash1 + 3, np.where(self.is_remote, hash1 + 2, hash1 + 1))
        data_chars = token_end - data_start
        ok &= (data_chars >= 0) & (~self.is_fd | (_DIGIT[self._at(hash1 + 2)] != 255))
        byte_limit = np.where(self.is_fd, FD_DATA_BYTES, CLASSIC_DATA_BYTES)
        ok &= np.where(self.is_remote, data_chars <= 2, (data_chars % 2 == 0) & (data_chars <= 2 * byte_limit))
        self.data_bytes = np.where(self.is_remote, 0, data_chars // 2)

        close = space1 - 1
        has_point = np.asarray(point < close)
        integer_end = np.minimum(point, close)
        self.decimals = np.where(has_point, close - point - 1, 0)
        integer_digits = integer_end - 1
        digits = integer_digits + self.decimals
        ok &= (integer_digits <= MAX_INTEGER_DIGITS) & (digits >= 1) & (digits <= MAX_TIMESTAMP_DIGITS)
        ok &= ~has_point | (self._at(point) == ord("."))

        self.identifier = self._number(hash1, self.id_digits, _HEX, 16)
        self.remote_dlc = self._number(token_end, np.where(self.is_remote, data_chars, 0), _DIGIT, 10)
        integer = self._number(integer_end, integer_digits, _DIGIT, 10)
        fraction = self._number(close, self.decimals, _DIGIT, 10)
        self.mantissa = integer * _POW10[np.where(ok, self.decimals, 0)] + fraction
        self.data = self._hex_bytes(data_start)
        self.channel_start, self.channel_end = space1 + 1, space2
        return bool(ok.all())

    def _uniform_columns(self) -> tuple[int, ...] | None:
        """Field columns of the first line when every line has them (else None).

        Only the delimiters are compared here; the characters between them are checked
        by the field parsers, so no byte of a line escapes a check.
        """
        first = self.text[self.starts[0]: self.starts[0] + self.lengths[0]]
        space1 = first.find(b" ")
        space2 = first.find(b" ", space1 + 1)
        hash1 = first.find(b"#", space2 + 1)
        point = first.find(b".", 0, space1)
        if min(space1, space2, hash1) < 1 or first[hash1 + 1: hash1 + 2] in (b"#", b"R", b"r"):
            return None
        rows, lengths = self.rows, self.lengths
        has_direction = rows[np.arange(len(rows)), np.maximum(lengths - 2, 0)] == ord(" ")
        token_end = np.where(has_direction, lengths - 2, lengths)
        same = (rows[:, space1] == ord(" ")) & (rows[:, space2] == ord(" ")) & (rows[:, hash1] == ord("#"))
        same &= token_end > hash1
        if point > 0:
            same &= rows[:, point] == ord(".")
        else:  # no point in the first line's timestamp: none in the others' either
            same &= ~(rows[:, 1: space1 - 1] == ord(".")).any(axis=1)
        for column in range(space1 + 1, space2):
            same &= rows[:, column] == first[column]
        if not same.all():
            return None
        return space1, space2, token_end, hash1, (point if point > 0 else space1)

    def _row_columns(self) -> tuple[np.ndarray, ...]:
        """Field columns of every line, from the positions of its blanks, '#' and '.'."""
        (space1, space2, space3), space_count = self._delimiters(ord(" "), 3)
        (hash1,), hash_count = self._delimiters(ord("#"), 1)
        (point,), point_count = self._delimiters(ord("."), 1)
        self.ok &= ((space_count == 2) | (space_count == 3)) & ((hash_count == 1) | (hash_count == 2))
        token_end = np.where(space_count == 3, space3, self.lengths)
        return space1, space2, token_end, hash1, np.where(point_count > 0, point, space1)

    def _delimiters(self, char: int, keep: int) -> tuple[list[np.ndarray], np.ndarray]:
        """Columns of the first ``keep`` ``char`` in every line (filler: the line length) and their count."""
        inside = (self.rows == char) & (np.arange(self.rows.shape[1]) < self.lengths[:, None])
        count = inside.sum(axis=1)
        found = []
        for _ in range(keep):
            column = np.argmax(inside, axis=1)
            found.append(np.where(inside[np.arange(len(inside)), column], column, self.lengths))
            inside[np.arange(len(inside)), column] = False
        return found, count

    def _at(self, column: int | np.ndarray) -> np.ndarray:
        """The byte of every line at ``column`` (0 past the row)."""
        if np.ndim(column) == 0:
            return self.rows[:, column] if 0 <= column < self.rows.shape[1] else np.zeros(len(self.rows), np.uint8)
        inside = (column >= 0) & (column < self.rows.shape[1])
        return np.where(inside, self.rows[np.arange(len(self.rows)), np.where(inside, column, 0)], 0)

    def _field(self, start: int | np.ndarray, width: int) -> np.ndarray:
        """(lines, width) bytes from column ``start`` of every line (0 past the row)."""
        start = _scalar_if_constant(start)
        if np.ndim(start) == 0 and 0 <= start and start + width <= self.rows.shape[1]:
            return self.rows[:, start: start + width]
        columns = np.asarray(start).reshape(-1, 1) + np.arange(width)
        inside = (columns >= 0) & (columns < self.rows.shape[1])
        picked = np.take_along_axis(self.rows, np.broadcast_to(np.where(inside, columns, 0), (len(self.rows), width)),
                                    axis=1)
        return picked * inside

    def _number(self, end: int | np.ndarray, digits: int | np.ndarray, table: np.ndarray, base: int) -> np.ndarray:
        """Unsigned int64 of the ``digits`` characters before column ``end`` (right-aligned); marks bad ones."""
        ok = self.ok
        digits = _scalar_if_constant(digits)
        width = int(np.max(np.where(ok, digits, 0)))
        if width == 0:
            return np.zeros(len(ok), np.int64)
        values = np.take(table, self._field(end - width, width))  # take: twice as fast as table[...]
        if np.ndim(digits) != 0:
            values = values * (np.arange(width) >= (width - digits)[:, None])
        _mark_bad_rows(ok, values >= base)
        return values @ (base ** np.arange(width - 1, -1, -1, dtype=np.int64))

    def _hex_bytes(self, start: int | np.ndarray) -> np.ndarray:
        """(lines, max(8, bytes)) uint8 of ``data_bytes`` hex pairs from column ``start``, zero-padded."""
        ok, counts = self.ok, self.data_bytes
        width = int(counts[ok].max(initial=0))
        data = np.zeros((len(ok), max(CLASSIC_DATA_BYTES, width)), np.uint8)
        if width:
            nibbles = np.take(_HEX, self._field(start, 2 * width))
            high, low = nibbles[:, 0::2], nibbles[:, 1::2]
            in_field = np.arange(width) < counts[:, None]
            _mark_bad_rows(ok, in_field & ((high | low) > 15))
            data[:, :width] = ((high << 4) | low) * in_field
        return data

    def block(self, channels: ChannelNames) -> FrameBlock:
        """The parsed lines as frames (call after a successful ``parse``)."""
        identifier, mantissa, decimals = self.identifier, self.mantissa, self.decimals
        is_error = ((identifier & CAN_ERR_FLAG) != 0) & ((identifier & CAN_ERR_BUSERROR) != 0)
        self.data[is_error] = 0
        timestamp = mantissa / _POW10[decimals].astype(np.float64)
        for row in np.flatnonzero(mantissa >= _EXACT_FLOAT_LIMIT).tolist():
            line = self.text[self.starts[row]: self.starts[row] + self.lengths[row]]
            timestamp[row] = float(line[1: line.index(b")")])
        coarse = decimals <= 6
        time_us = np.where(coarse, mantissa * _POW10[np.where(coarse, 6 - decimals, 0)],
                           (mantissa + 5 * _POW10[np.maximum(decimals - 7, 0)]) // _POW10[np.maximum(decimals - 6, 0)])
        return FrameBlock(
            timestamp=timestamp,
            time_us=time_us,
            arbitration_id=np.where(is_error, 0, identifier & CAN_ID_MASK).astype(np.uint32),
            is_extended=~is_error & (self.id_digits > 3),
            is_remote=~is_error & self.is_remote,
            is_error=is_error,
            is_fd=~is_error & self.is_fd,
            dlc=np.where(is_error, 0, np.where(self.is_remote, self.remote_dlc, self.data_bytes)).astype(np.uint8),
            data=self.data,
            channel=self._channels(channels),
        )

    def _channels(self, channels: ChannelNames) -> np.ndarray:
        """Channel index of every line (one look-up when all lines name the same channel)."""
        lengths = np.broadcast_to(self.channel_end - self.channel_start, self.ok.shape)
        width = int(lengths.max())
        matrix = np.ascontiguousarray(self._field(self.channel_start, width) * (np.arange(width) < lengths[:, None]))
        if np.ndim(self.channel_start) == 0 or (matrix == matrix[0]).all():
            name = matrix[0].tobytes().rstrip(b"\0").decode("utf-8", "replace")
            return np.full(len(matrix), channels.index(name), np.int16)
        unique, inverse = np.unique(matrix.view(f"V{width}").ravel(), return_inverse=True)
        names = [channels.index(bytes(u).rstrip(b"\0").decode("utf-8", "replace")) for u in unique]
        return np.array(names, np.int16)[inverse.ravel()]


def _mark_bad_rows(ok: np.ndarray, bad: np.ndarray) -> None:
    """Clear ``ok`` of every row of the (lines, width) matrix ``bad`` that has a true element; one flat
    reduction when none has (the common case: a row-wise ``any`` over a few columns is far slower)."""
    if bad.any():
        ok &= ~bad.any(axis=1)


def _scalar_if_constant(values: int | np.ndarray) -> int | np.ndarray:
    """``values`` as one int when all its elements are equal (fields then are plain column slices)."""
    if np.ndim(values) == 0:
        return int(values)
    return int(values[0]) if len(values) and (values == values[0]).all() else values


def explain_line(raw: bytes, unterminated: bool = False) -> str:
    """Why ``raw`` (one line, without newline) is not a candump -L frame line, and what to do."""
    text, shown = raw.decode("utf-8", "replace"), _shown(raw)
    ending = " (the file ends in the middle of this line: truncated?)" if unterminated else ""
    if any((ord(c) < 32 and c not in "\t\r\v\f") or c == "\ufffd" for c in text):
        return f"line holds binary or non-text bytes{ending}: {shown!r}; {FORMAT_HINT}; is the file damaged?"
    other = line_format(text.strip())
    if other not in (None, "candump"):
        return (f"this line is in {other} format, not candump -L: {shown!r}; the file mixes formats: "
                "split it into one file per format (or convert it)")
    return f"{_line_fault(text)}{ending}: {shown!r}; {FORMAT_HINT}; fix or remove the line"


def _shown(raw: bytes) -> str:
    """A line as quoted in messages: decoded, at most 120 characters."""
    text = raw.decode("utf-8", "replace")
    return text if len(text) <= 120 else text[:117] + "..."


def _line_fault(text: str) -> str:
    """The first thing wrong with a candump line, in words."""
    fields = text.split()
    if len(fields) not in (3, 4):
        return (f"expected 3 fields `(time) channel ID#data` plus an optional R/T direction, "
                f"found {len(fields)}")
    stamp, _, frame = fields[:3]
    match = re.fullmatch(r"\(([0-9]*)(\.([0-9]*))?\)", stamp)
    if not match or not (match.group(1) or match.group(3)):
        return f"timestamp {stamp!r} is not `(seconds.fraction)`"
    whole, fraction = match.group(1), match.group(3) or ""
    if len(whole) + len(fraction) > MAX_TIMESTAMP_DIGITS or len(whole) > MAX_INTEGER_DIGITS:
        return (f"timestamp {stamp!r} has too many digits (at most {MAX_INTEGER_DIGITS} before the point "
                f"and {MAX_TIMESTAMP_DIGITS} in all)")
    if len(fields) == 4 and fields[3] not in ("R", "T", "r", "t"):
        return f"the 4th field {fields[3]!r} is not a direction R or T"
    identifier, hash_mark, data = frame.partition("#")
    if not hash_mark:
        return f"frame {frame!r} has no '#' between ID and data"
    if not re.fullmatch(f"[0-9A-Fa-f]{{1,{MAX_ID_DIGITS}}}", identifier):
        return f"ID {identifier!r} is not 1 to {MAX_ID_DIGITS} hex digits"
    limit = CLASSIC_DATA_BYTES
    if data.startswith("#"):
        if not data[1:2].isdigit():
            return f"CAN FD frame {frame!r} lacks the flags digit after '##'"
        data, limit = data[2:], FD_DATA_BYTES
    elif data[:1] in ("R", "r"):
        return f"remote frame {frame!r}: after R only a DLC of at most 2 digits may follow"
    if "#" in data:
        return f"frame {frame!r} has a '#' inside its data"
    if not re.fullmatch("[0-9A-Fa-f]*", data):
        return f"data {data!r} holds a character that is not a hex digit"
    if len(data) % 2:
        return f"data {data!r} has an odd number of hex digits"
    if len(data) > 2 * limit:
        return f"data has {len(data) // 2} bytes, more than {limit}"
    return "not a candump -L frame line"
