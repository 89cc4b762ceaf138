"""Frames of a trace as numpy columns, one row a frame, in file order.

A :class:`FrameBlock` holds a run of consecutive frames (a chunk of the file); readers
yield blocks so that a huge trace never lives in memory as Python objects.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import can

CLASSIC_DATA_BYTES = 8


class ChannelNames:
    """Channel names of one trace; frames refer to them by index (``FrameBlock.channel``)."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self._index: dict[str, int] = {}

    def index(self, name: str) -> int:
        """Index of ``name``, added on first sight."""
        found = self._index.get(name)
        if found is None:
            found = self._index[name] = len(self.names)
            self.names.append(name)
        return found


@dataclass(frozen=True, eq=False)
class FrameBlock:
    """Consecutive frames of a trace.

    ``timestamp`` float64 s as written in the file; ``time_us`` int64 the same rounded
    to whole microseconds (exact for candump's 6 decimals), used for all timing
    statistics; ``arbitration_id`` uint32 (0 for error frames); ``is_extended``,
    ``is_remote``, ``is_error``, ``is_fd`` bool; ``dlc`` uint8, data length in bytes
    (the requested length for a remote frame); ``data`` uint8 (rows, width >= 8),
    zero-padded; ``channel`` int16 index into the trace's :class:`ChannelNames`.
    """

    timestamp: np.ndarray
    time_us: np.ndarray
    arbitration_id: np.ndarray
    is_extended: np.ndarray
    is_remote: np.ndarray
    is_error: np.ndarray
    is_fd: np.ndarray
    dlc: np.ndarray
    data: np.ndarray
    channel: np.ndarray

    def __len__(self) -> int:
        return len(self.timestamp)

    def take(self, rows: np.ndarray) -> FrameBlock:
        """The frames at ``rows`` (an index or boolean array), in that order."""
        return FrameBlock(**{name: getattr(self, name)[rows] for name in self.__dataclass_fields__})


def block_from_messages(messages: Sequence[can.Message], channels: ChannelNames) -> FrameBlock:
    """python-can messages -> a block (error frames get id 0, no data, standard id)."""
    count = len(messages)
    width = max([CLASSIC_DATA_BYTES, *(len(m.data or b"") for m in messages)])
    data = np.zeros((count, width), np.uint8)
    for row, message in enumerate(messages):
        if message.data and not message.is_error_frame:
            data[row, : len(message.data)] = np.frombuffer(bytes(message.data), np.uint8)
    is_error = np.fromiter((m.is_error_frame for m in messages), bool, count)
    timestamp = np.fromiter((m.timestamp for m in messages), np.float64, count)
    return FrameBlock(
        timestamp=timestamp,
        time_us=np.rint(timestamp * 1e6).astype(np.int64),
        arbitration_id=np.where(is_error, 0, np.fromiter((m.arbitration_id for m in messages), np.uint32, count)),
        is_extended=~is_error & np.fromiter((m.is_extended_id for m in messages), bool, count),
        is_remote=~is_error & np.fromiter((m.is_remote_frame for m in messages), bool, count),
        is_error=is_error,
        is_fd=np.fromiter((m.is_fd for m in messages), bool, count),
        dlc=np.where(is_error, 0, np.fromiter((m.dlc for m in messages), np.uint8, count)).astype(np.uint8),
        data=data,
        channel=np.fromiter(
            (channels.index("" if m.channel is None else str(m.channel)) for m in messages), np.int16, count
        ),
    )
