"""Bus-level statistics of a trace, accumulated block by block in bounded memory.

Per DBC message: frame count, cycle time (mean, min, max over all intervals), p99
jitter against the DBC's ``GenMsgCycleTime``, gaps (intervals over 1.5 cycles) and
the frames they lose, alive-counter repeats and skips, CRC and DLC errors. For the
bus: frames not in the DBC by ID, error and remote frames, every frame by its kind as
the ECU classifies it (:class:`FrameKinds`, docs/can.md "Frame acceptance"), and the
bus load at the DBC's bitrate without stuffing, with worst-case stuffing and with each
frame's exact stuffed length. All timing is in integer microseconds.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from can_io.codec import Codec
from can_io.e2e import COUNTER_MODULUS
from tools.trace.bitstuff import exact_bits, unstuffed_bits, worst_case_bits
from tools.trace.dbc import TraceCodec, TraceMessage
from tools.trace.decode import FD_NOT_DATA, SIMULATION, UNKNOWN, MessageSlice
from tools.trace.frames import FrameBlock

GAP_CYCLES = 1.5
JITTER_PERCENTILE = 99
#: the fields of :class:`MessageStats` that are counts, kept by each message's accumulator under the same names
MESSAGE_COUNTS = ("count", "remote_frames", "gaps", "frames_lost_in_gaps", "counter_repeats", "counter_skips",
                  "frames_lost_by_counter", "crc_errors", "dlc_errors")
#: the counts a message without a cycle time cannot have, and one without the E2E pair
_CYCLE_COUNTS = ("gaps", "frames_lost_in_gaps")
_E2E_COUNTS = ("counter_repeats", "counter_skips", "frames_lost_by_counter", "crc_errors")
#: the fields of :class:`BusSummary` that :class:`FrameCensus` counts, under the same names
CENSUS_COUNTS = ("frames", "error_frames", "remote_frames", "fd_frames", "timestamps_backwards", "first_timestamp_s",
                 "last_timestamp_s")


@dataclass(frozen=True)
class MessageStats:
    """Statistics of one DBC message (times in ms; None where there are too few frames).

    ``count`` data frames with the message's ID (wrong length and bad CRC included;
    remote frames are counted apart in ``remote_frames``). Cycle times are over all
    consecutive pairs. ``jitter_p99_ms``: 99th percentile (nearest rank) of
    ``|interval - cycle_time|`` over the intervals that are not gaps. A gap is an
    interval over 1.5 cycles; it loses ``round(interval / cycle) - 1`` frames. Alive
    counters are compared between consecutive frames of the right length and CRC:
    a repeat is a jump of 0, a skip a jump of more than 1 (losing jump - 1 frames,
    modulo 16). A message without a cycle time in the DBC has no jitter and gaps, one
    without the E2E pair no counter and CRC figures (None: not measurable).
    """

    name: str
    frame_id: int
    extended: bool
    length: int
    cycle_time_ms: float | None
    count: int
    remote_frames: int
    cycle_mean_ms: float | None
    cycle_min_ms: float | None
    cycle_max_ms: float | None
    jitter_p99_ms: float | None
    gaps: int | None
    frames_lost_in_gaps: int | None
    counter_repeats: int | None
    counter_skips: int | None
    frames_lost_by_counter: int | None
    crc_errors: int | None
    dlc_errors: int


@dataclass(frozen=True)
class UnknownId:
    """Frames whose identifier the DBC does not define."""

    frame_id: int
    extended: bool
    count: int


@dataclass(frozen=True)
class BusLoad:
    """Bits on the wire over the trace and their share of ``bitrate * duration_s``.

    ``bits_exact`` stuffs every classic frame as it was sent; CAN FD frames (other
    framing) and error frames (no fixed length) are left out and counted in
    :class:`BusStatistics`. ``dbc_unstuffed`` and ``dbc_worst_case`` are the load the
    DBC's cycle times and lengths predict.
    """

    bitrate: int
    duration_s: float
    bits_unstuffed: int
    bits_worst_case: int
    bits_exact: int
    load_unstuffed: float | None
    load_worst_case: float | None
    load_exact: float | None
    dbc_unstuffed: float
    dbc_worst_case: float


@dataclass(frozen=True)
class FrameKinds:
    """Every frame of the trace by the kind the ECU's frame acceptance gives it (docs/can.md),
    the first that applies: ``error`` frames, ``remote`` frames, ``extended`` (a 29-bit frame of
    no DBC message, whatever its number), ``fd`` (a CAN FD frame that is no FD message of the
    DBC), ``unknown_id`` (any other ID not in the DBC), then the data frames of DBC messages:
    ``dlc`` (wrong length), ``crc``, ``counter_repeat``, ``counter_skip`` (as in
    :class:`MessageStats`, summed over the messages). There is no ``ignored`` or ``stale``:
    a trace has no receiving node."""

    error: int
    remote: int
    extended: int
    fd: int
    unknown_id: int
    dlc: int
    crc: int
    counter_repeat: int
    counter_skip: int
    #: frames of the simulation-only messages (HilSync/HilReply of the lock-step protocol): known, never data
    simulation: int


@dataclass(frozen=True)
class BusSummary:
    """Frame counts over the whole (selected channel of the) trace."""

    frames: int
    error_frames: int
    remote_frames: int
    fd_frames: int
    timestamps_backwards: int
    first_timestamp_s: float | None
    last_timestamp_s: float | None
    messages: tuple[MessageStats, ...]
    unknown_ids: tuple[UnknownId, ...]
    bus_load: BusLoad
    frame_kinds: FrameKinds


class _Histogram:
    """Exact counts of integer values (sparse: memory grows with the distinct values only)."""

    def __init__(self) -> None:
        self.values = np.zeros(0, np.int64)
        self.counts = np.zeros(0, np.int64)

    #: samples spread over at most this many values are counted densely (np.bincount) before merging
    DENSE_SPREAD = 1 << 16

    def add(self, samples: np.ndarray) -> None:
        if not len(samples):
            return
        low = int(samples.min())
        if int(samples.max()) - low < self.DENSE_SPREAD:
            dense = np.bincount(samples - low)
            found = np.flatnonzero(dense)
            samples, weights = found + low, dense[found]
        else:
            weights = np.ones(len(samples), np.int64)
        values, inverse = np.unique(np.concatenate((self.values, samples)), return_inverse=True)
        weights = np.concatenate((self.counts, weights))
        self.values, self.counts = values, np.bincount(inverse.ravel(), weights, len(values)).astype(np.int64)

    def percentile(self, percent: int) -> int | None:
        """Nearest-rank percentile: the smallest value with at least ``percent`` % of the samples at or below."""
        total = int(self.counts.sum())
        if not total:
            return None
        rank = -(-percent * total // 100)
        return int(self.values[np.searchsorted(np.cumsum(self.counts), rank)])


class _MessageAccumulator:
    """Running statistics of one message."""

    def __init__(self, codec: TraceMessage) -> None:
        self.codec = codec
        self.cycle_us = codec.cycle_time_us
        self.checks_e2e = codec.e2e is not None
        self.count = self.remote_frames = self.crc_errors = self.dlc_errors = 0
        self.gaps = self.frames_lost_in_gaps = self.counter_repeats = self.counter_skips = 0
        self.frames_lost_by_counter = 0
        self.first_us: int | None = None
        self.last_us: int | None = None
        self.min_us: int | None = None
        self.max_us: int | None = None
        self.last_counter: int | None = None
        self.jitter = _Histogram()

    def add(self, piece: MessageSlice) -> None:
        self.remote_frames += piece.remote
        times = piece.time_us
        if len(times):
            self._add_times(times)
        self.dlc_errors += int(np.count_nonzero(~piece.length_ok))
        if not self.checks_e2e:
            return
        self.crc_errors += int(np.count_nonzero(~piece.crc_ok))
        counters = piece.counter[piece.crc_ok]
        if len(counters):
            previous = counters[:1] - 1 if self.last_counter is None else np.array([self.last_counter])
            jumps = np.diff(np.concatenate((previous, counters))) % COUNTER_MODULUS
            self.counter_repeats += int(np.count_nonzero(jumps == 0))
            skipped = jumps[jumps > 1]
            self.counter_skips += len(skipped)
            self.frames_lost_by_counter += int((skipped - 1).sum())
            self.last_counter = int(counters[-1])

    def _add_times(self, times: np.ndarray) -> None:
        self.count += len(times)
        if self.first_us is None:
            self.first_us = int(times[0])
            intervals = np.diff(times)
        else:
            intervals = np.diff(np.concatenate(([self.last_us], times)))
        self.last_us = int(times[-1])
        if not len(intervals):
            return
        low, high = int(intervals.min()), int(intervals.max())
        self.min_us = low if self.min_us is None else min(self.min_us, low)
        self.max_us = high if self.max_us is None else max(self.max_us, high)
        cycle = self.cycle_us
        if cycle is None:
            return
        gap = intervals > GAP_CYCLES * cycle
        lost = (2 * intervals[gap] + cycle) // (2 * cycle) - 1
        self.gaps += int(np.count_nonzero(gap))
        self.frames_lost_in_gaps += int(lost.sum())
        self.jitter.add(np.abs(intervals[~gap & (intervals >= 0)] - cycle))

    def result(self) -> MessageStats:
        codec = self.codec
        intervals = self.count - 1
        p99_us = self.jitter.percentile(JITTER_PERCENTILE)
        mean_us = (self.last_us - self.first_us) / intervals if intervals > 0 else None
        counts = {name: getattr(self, name) for name in MESSAGE_COUNTS}
        unmeasured = (*(_CYCLE_COUNTS if self.cycle_us is None else ()), *(() if self.checks_e2e else _E2E_COUNTS))
        counts.update(dict.fromkeys(unmeasured))
        return MessageStats(
            name=codec.name, frame_id=codec.frame_id, extended=codec.is_extended_frame, length=codec.length,
            cycle_time_ms=_ms(self.cycle_us), cycle_mean_ms=_ms(mean_us), cycle_min_ms=_ms(self.min_us),
            cycle_max_ms=_ms(self.max_us), jitter_p99_ms=_ms(p99_us), **counts,
        )


def _ms(microseconds: float | None) -> float | None:
    """``microseconds`` in ms (None stays None)."""
    return microseconds / 1000 if microseconds is not None else None


class FrameCensus:
    """Frame counts of a trace (cheap): kinds, IDs not in the DBC, DBC frames, time span."""

    def __init__(self) -> None:
        self.frames = self.error_frames = self.remote_frames = self.fd_frames = self.timestamps_backwards = 0
        self.not_data = {"extended": 0, "fd": 0, "unknown_id": 0, "simulation": 0}  # FrameKinds of no message
        self.known_frames = self.known_right_length = 0
        self.unknown: dict[tuple[int, bool], int] = {}
        self.first_us: int | None = None
        self.last_us: int | None = None
        self.first_timestamp_s: float | None = None
        self.last_timestamp_s: float | None = None

    def add(self, block: FrameBlock, index: np.ndarray, slices: list[MessageSlice | None]) -> None:
        """One block, with its message index and slices from :class:`~tools.trace.decode.TraceDecoder`."""
        if not len(block):
            return
        times = block.time_us
        previous = times[:1] if self.last_us is None else np.array([self.last_us])
        self.timestamps_backwards += int(np.count_nonzero(np.diff(np.concatenate((previous, times))) < 0))
        if self.first_us is None:
            self.first_us, self.first_timestamp_s = int(times[0]), float(block.timestamp[0])
        self.last_us, self.last_timestamp_s = int(times[-1]), float(block.timestamp[-1])
        self.frames += len(block)
        self.error_frames += int(np.count_nonzero(block.is_error))
        self.remote_frames += int(np.count_nonzero(block.is_remote))
        self.fd_frames += int(np.count_nonzero(block.is_fd))
        present = [piece for piece in slices if piece is not None]
        self.known_frames += sum(len(piece.time_us) for piece in present)
        self.known_right_length += sum(len(piece.timestamp) for piece in present)
        no_message = ~block.is_error & ~block.is_remote & ((index == UNKNOWN) | (index == FD_NOT_DATA))
        self.not_data["extended"] += int(np.count_nonzero(no_message & block.is_extended))
        self.not_data["fd"] += int(np.count_nonzero(no_message & ~block.is_extended & block.is_fd))
        self.not_data["unknown_id"] += int(np.count_nonzero(no_message & ~block.is_extended & ~block.is_fd))
        self.not_data["simulation"] += int(np.count_nonzero(index == SIMULATION))
        unknown = (index == UNKNOWN) & ~block.is_error
        if unknown.any():
            keys, counts = np.unique(block.arbitration_id[unknown].astype(np.int64) * 2 + block.is_extended[unknown],
                                     return_counts=True)
            for key, count in zip(keys.tolist(), counts.tolist()):
                identity = (key >> 1, bool(key & 1))
                self.unknown[identity] = self.unknown.get(identity, 0) + count

    @property
    def duration_s(self) -> float:
        return (self.last_us - self.first_us) / 1e6 if self.first_us is not None else 0.0

    def unknown_ids(self) -> tuple[UnknownId, ...]:
        """Frames not in the DBC by ID, standard IDs first, in ID order."""
        ordered = sorted(self.unknown.items(), key=lambda item: (item[0][1], item[0][0]))
        return tuple(UnknownId(frame_id, extended, count) for (frame_id, extended), count in ordered)


class BusStatistics:
    """Accumulates :class:`BusSummary` over the blocks of one channel of a trace."""

    def __init__(self, codec: Codec | TraceCodec, bitrate: int) -> None:
        self.codec = codec
        self.bitrate = bitrate
        self.census = FrameCensus()
        self._messages = [_MessageAccumulator(message) for message in codec]
        self.bits = {"unstuffed": 0, "worst_case": 0, "exact": 0}

    def add(self, block: FrameBlock, index: np.ndarray, slices: list[MessageSlice | None]) -> None:
        """One block, with its message index and slices from :class:`~tools.trace.decode.TraceDecoder`."""
        self.census.add(block, index, slices)
        for accumulator, piece in zip(self._messages, slices):
            if piece is not None:
                accumulator.add(piece)
        classic = ~block.is_error & ~block.is_fd
        if classic.all():  # the usual trace: no copies
            classic = slice(None)
        extended, remote, dlc = block.is_extended[classic], block.is_remote[classic], block.dlc[classic]
        dlc = np.minimum(dlc, 8)
        data_bytes = np.where(remote, 0, dlc).astype(np.int64)
        self.bits["unstuffed"] += int(unstuffed_bits(extended, data_bytes).sum())
        self.bits["worst_case"] += int(worst_case_bits(extended, data_bytes).sum())
        self.bits["exact"] += int(exact_bits(block.arbitration_id[classic], extended, remote, dlc,
                                             block.data[classic]).sum())

    def summary(self) -> BusSummary:
        census = self.census
        capacity = self.bitrate * census.duration_s

        def load(bits: int) -> float | None:
            return bits / capacity if capacity > 0 else None

        def predicted(bits: Callable[[bool, int], int]) -> float:
            """The load of the DBC's messages on their cycles (those with a cycle time)."""
            return sum(bits(m.is_extended_frame, m.length) * 1e6 / m.cycle_time_us
                       for m in self.codec if m.cycle_time_us) / self.bitrate

        messages = tuple(accumulator.result() for accumulator in self._messages)
        by_stuffing: dict[str, Any] = {f"bits_{stuffing}": bits for stuffing, bits in self.bits.items()}
        by_stuffing.update({f"load_{stuffing}": load(bits) for stuffing, bits in self.bits.items()})
        bus_load = BusLoad(
            bitrate=self.bitrate, duration_s=census.duration_s, **by_stuffing,
            dbc_unstuffed=float(predicted(unstuffed_bits)), dbc_worst_case=float(predicted(worst_case_bits)),
        )
        return BusSummary(
            **{name: getattr(census, name) for name in CENSUS_COUNTS},
            messages=messages,
            unknown_ids=census.unknown_ids(),
            bus_load=bus_load,
            frame_kinds=FrameKinds(
                error=census.error_frames, remote=census.remote_frames, **census.not_data,
                dlc=sum(m.dlc_errors for m in messages), crc=sum(m.crc_errors or 0 for m in messages),
                counter_repeat=sum(m.counter_repeats or 0 for m in messages),
                counter_skip=sum(m.counter_skips or 0 for m in messages)),
        )
