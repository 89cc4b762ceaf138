"""Read, decode and analyse a trace in one streaming pass: the entry points of the package.

``analyse_trace`` keeps only running statistics (memory bounded whatever the file
size) and hands each block's decoded slices to an optional consumer in the same pass
(``ladder trace report``: a :class:`tools.trace.stream.ControlStream` for the
control section); ``decode_trace`` gathers every message's columns (numpy arrays, 8
bytes per raw and 8 per physical value), ``control_columns`` only those the control
metrics read. All refuse a DBC that does not fit the trace.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from can_io.codec import Codec
from can_io.dbc import resolve_dbc_path
from tools.trace.dbc import TraceCodec, load_trace_codec
from tools.trace.decode import ColumnCollector, DecodedMessage, MessageSlice, TraceDecoder
from tools.trace.errors import TraceError
from tools.trace.formats import TraceReader
from tools.trace.frames import FrameBlock
from tools.trace.stats import BusStatistics, BusSummary, FrameCensus

if TYPE_CHECKING:  # the control metrics' collector: only for control_columns (not for `trace decode`)
    from tools.trace.signals import SignalColumns

#: progress(bytes read, bytes in the file, frames so far)
Progress = Callable[[int, int, int], None]


class SliceConsumer(Protocol):
    """Takes each block's frames split by message (``decoder.messages`` order) as they are read."""

    def add(self, decoder: TraceDecoder, slices: list[MessageSlice | None]) -> None: ...


@dataclass(frozen=True)
class TraceReport:
    """What a trace holds: where it came from (file, format, channel, DBC) and its bus statistics."""

    path: str
    format: str
    detected_by: str
    extension_format: str | None
    size_bytes: int
    channel: str | None
    channels: tuple[str, ...]
    dbc_path: str
    bus: BusSummary


def analyse_trace(path: str | os.PathLike[str], dbc: str | os.PathLike[str] | None = None, *,
                  channel: str | None = None, bitrate: int | None = None,
                  progress: Progress | None = None, partial: bool = False,
                  also: SliceConsumer | None = None) -> TraceReport:
    """Statistics of ``path`` against ``dbc`` (default ``dbc/ladder.dbc``), in bounded memory.

    ``channel`` selects one channel of a multi-channel trace (required then);
    ``bitrate`` (bit/s) overrides the DBC's ``Baudrate``; ``partial`` reads a truncated
    file up to its last whole frame (:class:`tools.trace.formats.TraceReader`); ``also``
    gets every block's decoded slices in the same pass.
    """
    codec = load_trace_codec(dbc)
    rate = bitrate or codec.baudrate
    if not rate or rate <= 0:
        raise TraceError("the DBC has no Baudrate attribute; give the bus bitrate (--bitrate 500000)",
                         resolve_dbc_path(dbc))
    statistics = BusStatistics(codec, rate)
    decoder = TraceDecoder(codec)
    with TraceReader(path, partial) as reader:
        selector = _ChannelSelector(reader, channel)
        for block, index, slices in _decoded_blocks(reader, selector, decoder, progress):
            statistics.add(block, index, slices)
            if also is not None:
                also.add(decoder, slices)
        _check(reader, selector, statistics.census, codec)
        return TraceReport(
            path=reader.path, format=reader.format, detected_by=reader.detected_by,
            extension_format=reader.extension_format, size_bytes=reader.size, channel=selector.chosen,
            channels=tuple(reader.channels.names), dbc_path=str(resolve_dbc_path(dbc)), bus=statistics.summary(),
        )


def decode_trace(path: str | os.PathLike[str], dbc: str | os.PathLike[str] | None = None, *,
                 channel: str | None = None, progress: Progress | None = None,
                 partial: bool = False) -> dict[str, DecodedMessage]:
    """Every DBC message's columns over the trace, by message name (see :class:`DecodedMessage`);
    ``channel``, ``progress`` and ``partial`` as for :func:`analyse_trace`."""
    codec = load_trace_codec(dbc)
    decoder = TraceDecoder(codec)
    collector = ColumnCollector(decoder)
    for slices in decoded_slices(path, codec, decoder, channel=channel, progress=progress, partial=partial):
        collector.add(slices)
    return collector.columns()


def control_columns(path: str | os.PathLike[str], dbc: str | os.PathLike[str] | None = None, *,
                    channel: str | None = None, progress: Progress | None = None,
                    partial: bool = False) -> dict[str, SignalColumns]:
    """The columns the control metrics read (:class:`ControlCollector`), by message name; options
    as for :func:`decode_trace`, in a fraction of its memory."""
    from tools.trace.signals import ControlCollector

    codec = load_trace_codec(dbc)
    decoder = TraceDecoder(codec)
    collector = ControlCollector()
    for slices in decoded_slices(path, codec, decoder, channel=channel, progress=progress, partial=partial):
        collector.add(decoder, slices)
    return collector.columns()


def decoded_slices(path: str | os.PathLike[str], codec: Codec | TraceCodec, decoder: TraceDecoder, *,
                   channel: str | None = None, progress: Progress | None = None,
                   partial: bool = False) -> Iterator[list[MessageSlice | None]]:
    """The frames of every block of ``path`` split by message (``decoder.messages`` order), in file
    order, for a caller that streams them; once all are read, a trace the DBC ``codec`` does not
    fit is refused (as by :func:`decode_trace`, whose options these are)."""
    census = FrameCensus()
    with TraceReader(path, partial) as reader:
        selector = _ChannelSelector(reader, channel)
        for block, index, slices in _decoded_blocks(reader, selector, decoder, progress):
            census.add(block, index, slices)
            yield slices
        _check(reader, selector, census, codec)


def _decoded_blocks(reader: TraceReader, selector: _ChannelSelector, decoder: TraceDecoder,
                    progress: Progress | None) -> Iterator[tuple[FrameBlock, np.ndarray, list[MessageSlice | None]]]:
    frames = 0
    for block in reader.blocks():
        block = selector.select(block)
        index = decoder.message_index(block)
        yield block, index, decoder.split(block, index)
        frames += len(block)
        if progress is not None:
            progress(reader.position(), reader.size, frames)


class _ChannelSelector:
    """Keeps the frames of one channel; refuses a multi-channel trace when none was chosen."""

    def __init__(self, reader: TraceReader, channel: str | None) -> None:
        self.reader, self.chosen = reader, channel

    def select(self, block: FrameBlock) -> FrameBlock:
        names = self.reader.channels.names
        if self.chosen is None:
            if len(names) > 1:
                listed = ", ".join(repr(name) for name in names)
                raise TraceError(f"frames of several channels ({listed}); analyse one at a time with "
                                 "--channel NAME", self.reader.path)
            return block
        wanted = names.index(self.chosen) if self.chosen in names else -1
        return block.take(block.channel == wanted)


def _check(reader: TraceReader, selector: _ChannelSelector, census: FrameCensus, codec: Codec | TraceCodec) -> None:
    """Refuse an empty selection, and a DBC that describes none of the frames or none with its length."""
    names = reader.channels.names
    if selector.chosen is not None and selector.chosen not in names:
        listed = ", ".join(repr(name) for name in names) or "none"
        raise TraceError(f"no frames on channel {selector.chosen!r}; the trace has {listed}", reader.path)
    if census.frames == 0:
        raise TraceError("the trace holds no CAN frames", reader.path)
    if census.known_frames == 0:
        common = sorted(census.unknown_ids(), key=lambda unknown: -unknown.count)[:8]
        seen = ", ".join(f"0x{u.frame_id:X}" + ("x" if u.extended else "") for u in common)
        defined = ", ".join(f"0x{m.frame_id:X}" for m in codec)
        raise TraceError(f"none of the {census.frames} frames has an ID of the DBC (trace IDs: "
                         f"{seen or 'only error frames'}; DBC IDs: {defined}); give the DBC of this bus with --dbc",
                         reader.path)
    if census.known_right_length == 0:
        lengths = ", ".join(f"{m.name} {m.length} bytes" for m in codec)
        raise TraceError(f"every frame with a DBC ID has another length than the DBC says ({lengths}); "
                         "is it the DBC of this bus? Give the right one with --dbc", reader.path)
