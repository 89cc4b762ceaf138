"""Live bus monitor (`ladder trace monitor`): the trace report's statistics, as the frames come.

Frames received from any python-can bus are gathered for ``refresh_s`` and fed, as one
block, to the same statistics as ``ladder trace report`` (:class:`tools.trace.stats.BusStatistics`:
cycle time, p99 jitter against GenMsgCycleTime, gaps, alive-counter repeats and skips,
CRC and DLC errors, unknown IDs, bus load), plus the latest decoded physical values of
every message (frames with a good CRC). On a terminal the table is redrawn in place
(ANSI: cursor home, clear screen; lines cut to the terminal's width); otherwise one
status line is printed per refresh.
At the end (``duration_s`` or Ctrl-C) the full table is printed once more.
"""
from __future__ import annotations

import math
import shutil
import time
from collections.abc import Sequence
from typing import TextIO

import can
import numpy as np

from can_io.codec import Codec
from tools.trace.dbc import TraceCodec
from tools.trace.decode import TraceDecoder
from tools.trace.frames import ChannelNames, block_from_messages
from tools.trace.report import count_text, frame_kinds_line, id_hex, number
from tools.trace.stats import BusStatistics, BusSummary

CLEAR_SCREEN = "\x1b[H\x1b[2J"
DEFAULT_REFRESH_S = 0.5


class BusMonitor:
    """Running statistics and latest values of the frames given to :meth:`add`."""

    def __init__(self, codec: Codec | TraceCodec, bitrate: int) -> None:
        self.statistics = BusStatistics(codec, bitrate)
        self.decoder = TraceDecoder(codec)
        self.channels = ChannelNames()
        self.latest: dict[str, dict[str, float]] = {}
        self.units = {name: f" {unit}" if unit else "" for decoder in self.decoder.messages
                      for name, unit in decoder.units.items()}

    def add(self, messages: Sequence[can.Message]) -> None:
        """Frames received since the last call, in reception order."""
        if not messages:
            return
        block = block_from_messages(messages, self.channels)
        index = self.decoder.message_index(block)
        slices = self.decoder.split(block, index)
        self.statistics.add(block, index, slices)
        for decoder, piece in zip(self.decoder.messages, slices):
            if piece is None or not np.any(piece.crc_ok):
                continue
            last = int(np.flatnonzero(piece.crc_ok)[-1])
            self.latest[decoder.codec.name] = {name: float(decoder.physical(name, column[last:last + 1])[0])
                                               for name, column in piece.raw.items()}

    def summary(self) -> BusSummary:
        return self.statistics.summary()

    def lines(self, elapsed_s: float) -> list[str]:
        """The monitor's table: per message frames, rate, cycle, jitter, errors, latest values."""
        summary = self.summary()
        load = summary.bus_load.load_exact
        lines = [f"ladder trace monitor: {elapsed_s:.1f} s, {summary.frames:,} frames, error frames "
                 f"{summary.error_frames}, bus load {'-' if load is None else f'{100 * load:.1f} %'}",
                 f"{'ID':<6} {'message':<17} {'frames':>8} {'rate Hz':>8} {'cycle':>6} {'mean ms':>8} "
                 f"{'p99 jit':>8} {'gaps':>5} {'ctr rep':>7} {'ctr skip':>8} {'CRC':>5} {'DLC':>5}  latest"]
        for stats in summary.messages:
            rate = 1000.0 / stats.cycle_mean_ms if stats.cycle_mean_ms else None
            values = ", ".join(f"{name} {_value(value)}{self.units[name]}"
                               for name, value in self.latest.get(stats.name, {}).items())
            cycle = "-" if stats.cycle_time_ms is None else f"{stats.cycle_time_ms:g}"
            lines.append(f"{id_hex(stats.frame_id, stats.extended):<6} {stats.name:<17} {stats.count:>8,} "
                         f"{number(rate, 1):>8} {cycle:>6} {number(stats.cycle_mean_ms):>8} "
                         f"{number(stats.jitter_p99_ms):>8} {count_text(stats.gaps):>5} "
                         f"{count_text(stats.counter_repeats):>7} {count_text(stats.counter_skips):>8} "
                         f"{count_text(stats.crc_errors):>5} {stats.dlc_errors:>5}  {values}")
        if summary.unknown_ids:
            lines.append("not in the DBC: " + ", ".join(f"{id_hex(u.frame_id, u.extended)}: {u.count:,}"
                                                        for u in summary.unknown_ids))
        lines.append(frame_kinds_line(summary))
        return lines

    def status_line(self, elapsed_s: float) -> str:
        """One line for a non-terminal output: totals so far."""
        summary = self.summary()
        messages = summary.messages
        kinds = summary.frame_kinds
        return (f"{elapsed_s:.1f} s: {summary.frames:,} frames, CRC errors {kinds.crc}, DLC errors {kinds.dlc}, "
                f"counter repeats {kinds.counter_repeat}, skips {kinds.counter_skip}, "
                f"gaps {sum(m.gaps or 0 for m in messages)}, unknown IDs {sum(u.count for u in summary.unknown_ids)}")


def _value(value: float) -> str:
    return str(int(value)) if value.is_integer() else f"{value:.6g}"


def run_monitor(bus: can.BusABC, monitor: BusMonitor, out: TextIO, duration_s: float | None = None,
                refresh_s: float = DEFAULT_REFRESH_S, terminal: bool | None = None) -> BusSummary:
    """Receive from ``bus`` until ``duration_s`` (None: until Ctrl-C), refreshing ``out`` every
    ``refresh_s``; print the final table and return the summary."""
    terminal = out.isatty() if terminal is None else terminal
    width = shutil.get_terminal_size().columns  # the live table is cut to the screen; the summary is not
    start = time.monotonic()
    deadline = math.inf if duration_s is None else start + duration_s
    next_refresh = start + refresh_s
    batch: list[can.Message] = []
    try:
        while (now := time.monotonic()) < deadline:
            message = bus.recv(timeout=max(0.0, min(next_refresh, deadline) - now))
            if message is not None:
                batch.append(message)
            if time.monotonic() >= next_refresh:
                monitor.add(batch)
                batch = []
                elapsed = time.monotonic() - start
                out.write((CLEAR_SCREEN + "\n".join(line[:width] for line in monitor.lines(elapsed))) if terminal
                          else monitor.status_line(elapsed))
                out.write("\n")
                out.flush()
                next_refresh = time.monotonic() + refresh_s
    except KeyboardInterrupt:
        pass
    monitor.add(batch)
    elapsed = time.monotonic() - start
    out.write(("\n" if not terminal else CLEAR_SCREEN) + "summary\n" + "\n".join(monitor.lines(elapsed)) + "\n")
    out.flush()
    return monitor.summary()
