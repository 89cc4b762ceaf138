"""Reader of candump's screen formats: ``candump -ta [-a] [-x]`` and can-utils ``log2long`` output.

One line a frame, as can-utils prints it::

     (1700000000.000123)  vcan0  123   [4]  DE AD BE EF   '....'
     (2026-12-23 18:27:51.498314)  vcan0  TX - -  12345678   [1]  01
     (1700000000.000300)  vcan0  123   [4]  remote request
     (1700000000.000500)  vcan0  123  [04]  DE AD BE EF            (CAN FD: a 2-digit length)
     (1700000000.000600)  vcan0  20000080   [8]  00 00 00 00 00 00 00 00   ERRORFRAME

The time stamp is seconds (``-ta`` epoch, ``-tz`` from the first frame, ``log2long``) or
a local date and time (``-tA``); ``-td`` (deltas) cannot be told from ``-tz`` and reads
as time going backwards. The ASCII column of ``-a`` and the indented lines ``-e`` prints
under an error frame are skipped. Lines without a time stamp (plain ``candump vcan0``)
are refused: a trace needs times. A Python object per line: a screen capture is a
debugging aid, not a fleet's log (record those with ``candump -L``).
"""
from __future__ import annotations

import io
import re
from collections.abc import Iterator
from datetime import datetime
from typing import BinaryIO

import can

from tools.trace.errors import TraceError, TruncatedTraceError
from tools.trace.frames import ChannelNames, FrameBlock, block_from_messages

BLOCK_LINES = 8192
CAN_ERR_FLAG = 0x20000000
CAN_ID_MASK = 0x1FFFFFFF
HINT = "expected candump -ta screen output `(seconds)  channel  ID   [length]  hex bytes`; fix or remove the line"

_LINE = re.compile(
    r"\s*(?:\((?P<time>[^)]*)\)\s+)?(?P<channel>\S+)\s+(?:(?P<direction>[RT]X)\s+[B-]\s+[E-]\s+)?"
    r"(?P<id>[0-9A-Fa-f]{3,8})\s+\[(?P<length>\d{1,2})\](?:\s+(?P<rest>.*?))?\s*")
_HEX_BYTE = re.compile(r"[0-9A-Fa-f]{2}")


def read_screen(file: BinaryIO, path: str, channels: ChannelNames) -> Iterator[FrameBlock]:
    """Blocks of the frames of a candump screen capture (``file`` binary, UTF-8 text)."""
    text = io.TextIOWrapper(file, encoding="utf-8", errors="replace", newline=None)
    batch: list[can.Message] = []
    for number, line in enumerate(text, 1):
        if not line.strip() or line[:1] == "\t":  # `candump -e` explains an error frame on indented lines
            continue
        if not line.endswith("\n"):
            if batch:
                yield block_from_messages(batch, channels)
            raise TruncatedTraceError(f"the file ends in the middle of this line: truncated? {line.strip()[:120]!r} "
                                      "has no newline, which candump prints after every frame", path, number)
        batch.append(screen_message(line.rstrip("\n"), path, number))
        if len(batch) == BLOCK_LINES:
            yield block_from_messages(batch, channels)
            batch = []
    if batch:
        yield block_from_messages(batch, channels)


def screen_message(line: str, path: str, number: int) -> can.Message:
    """The frame of one screen line (``number`` names it in errors)."""
    match = _LINE.fullmatch(line)
    if match is None:
        raise TraceError(f"not a candump screen line: {line.strip()[:120]!r}; {HINT}", path, number)
    if match["time"] is None:
        raise TraceError("candump screen output without time stamps: a trace needs them; record with `candump -L` "
                         "(or `candump -ta`)", path, number)
    identifier, length = int(match["id"], 16), int(match["length"])
    rest = match["rest"] or ""
    timestamp, channel = _seconds(match["time"].strip(), path, number), match["channel"]
    is_rx = match["direction"] != "TX"
    if identifier & CAN_ERR_FLAG and len(match["id"]) == 8:
        return can.Message(timestamp=timestamp, channel=channel, is_rx=is_rx, is_error_frame=True)
    extended = len(match["id"]) > 3
    if rest.startswith("remote request"):
        return can.Message(timestamp=timestamp, channel=channel, is_rx=is_rx, arbitration_id=identifier,
                           is_extended_id=extended, is_remote_frame=True, dlc=length)
    fields = rest.split()
    data = fields[:length]
    if len(data) < length or not all(_HEX_BYTE.fullmatch(byte) for byte in data):
        raise TraceError(f"the line says [{length}] bytes but holds {' '.join(data) or 'none'}: "
                         f"{line.strip()[:120]!r}; {HINT}", path, number)
    trailer = " ".join(fields[length:])
    if trailer and not trailer.startswith("'"):
        raise TraceError(f"unexpected {trailer[:40]!r} after the data (only the ASCII column of `candump -a` may "
                         f"follow): {line.strip()[:120]!r}; {HINT}", path, number)
    is_fd = len(match["length"]) == 2 and (match["length"][0] == "0" or length > 8)
    return can.Message(timestamp=timestamp, channel=channel, is_rx=is_rx, arbitration_id=identifier & CAN_ID_MASK,
                       is_extended_id=extended, is_fd=is_fd, data=bytes(int(byte, 16) for byte in data))


def _seconds(stamp: str, path: str, number: int) -> float:
    """Seconds of a screen time stamp: ``1700000000.000123`` or a local ``2026-12-23 18:27:51.498314``."""
    try:
        return float(stamp) if "-" not in stamp else datetime.strptime(stamp, "%Y-%m-%d %H:%M:%S.%f").timestamp()
    except ValueError:
        raise TraceError(f"time stamp ({stamp}) is neither seconds nor `YYYY-MM-DD hh:mm:ss.uuuuuu`; {HINT}",
                         path, number) from None
