"""Helpers of the trace tests: trace files written from frames, blocks joined and compared."""
from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import can
import numpy as np

from tools.trace.frames import ChannelNames, FrameBlock, block_from_messages


def write_with_python_can(path: Path, messages: list[can.Message]) -> Path:
    with can.Logger(str(path)) as writer:
        for message in messages:
            writer.on_message_received(message)
    return path


def joined(blocks: Iterable[FrameBlock]) -> FrameBlock:
    """All blocks as one (data padded to the widest)."""
    blocks = list(blocks)
    width = max(block.data.shape[1] for block in blocks)
    fields = {}
    for name in FrameBlock.__dataclass_fields__:
        parts = [getattr(block, name) for block in blocks]
        if name == "data":
            parts = [np.pad(part, ((0, 0), (0, width - part.shape[1]))) for part in parts]
        fields[name] = np.concatenate(parts)
    return FrameBlock(**fields)


def python_can_block(path: Path, channels: ChannelNames | None = None) -> FrameBlock:
    """The frames python-can's reader for ``path`` gives, as a block."""
    return block_from_messages(list(can.LogReader(str(path))), channels or ChannelNames())


def literal_stuffed_length(bits: list[int]) -> int:
    """Insert the stuff bits one by one, as the transmitter does, and count the result."""
    sent: list[int] = []
    for bit in bits:
        sent.append(bit)
        if len(sent) >= 5 and len(set(sent[-5:])) == 1:
            sent.append(1 - bit)
    # a stuff bit starts the run of the bits after it: the check sees it in sent[-5:]
    return len(sent)
