"""Statistics on synthetic traces with injected faults give exactly the expected counts; decoded
columns equal the raw codec; bus load equals a hand computation."""
from __future__ import annotations

from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from can_io.codec import Codec
from can_io.dbc import DEFAULT_DBC
from tools.trace.analyse import analyse_trace, decode_trace
from tools.trace.bitstuff import frame_bits
from tools.trace.synth import candump_line, synthetic_frames
from trace_helpers import literal_stuffed_length, write_with_python_can

FAULT_FIELDS = ("gaps", "frames_lost_in_gaps", "counter_repeats", "counter_skips", "frames_lost_by_counter",
                "crc_errors", "dlc_errors", "remote_frames")


def nth(frames: list[list], frame_id: int, n: int) -> int:
    """Index in ``frames`` of the n-th frame (0-based) with ``frame_id``."""
    return [i for i, frame in enumerate(frames) if frame[1] == frame_id][n]


@pytest.fixture(scope="module")
def faulty_trace(tmp_path_factory: pytest.TempPathFactory, codec: Codec) -> tuple[Path, list[list]]:
    """A 3000-frame trace with one fault of each kind, and the frames (time us, id, payload, extra)."""
    frames = [[t, frame_id, data, ""] for t, frame_id, data in synthetic_frames(codec, 3000, seed=3)]
    lever, gyro, strain, encoder = (codec[name] for name in ("HandLever", "TipGyro", "StrainGauge", "AngleEncoder"))
    for _ in range(3):  # HandLever frames 100..102 lost: one gap of 4 cycles, counter jumps by 4
        del frames[nth(frames, lever.frame_id, 100)]
    repeat = nth(frames, gyro.frame_id, 50)  # TipGyro frame 50 repeats the counter of frame 49
    status, counter, values = gyro.decode(frames[repeat][2])
    frames[repeat][2] = gyro.encode(values, counter - 1)
    damaged = nth(frames, strain.frame_id, 70)  # one data bit of StrainGauge frame 70 flipped
    frames[damaged][2] = frames[damaged][2][:3] + bytes([frames[damaged][2][3] ^ 0x10]) + frames[damaged][2][4:]
    short = nth(frames, encoder.frame_id, 30)  # AngleEncoder frame 30 one byte short
    frames[short][2] = frames[short][2][:4]
    start, end = frames[0][0], frames[-1][0]
    extra = [[start + k * 100_003, 0x123, b"\x01", ""] for k in range(5)]
    extra += [[start + k * 200_001 + 7, 0x18FF0001, b"\x02\x03", "extended"] for k in range(2)]
    extra += [[(start + end) // 2 + 11, codec["EcuStatus"].frame_id, b"", "remote"], [end - 13, 0, b"", "error"]]
    frames = sorted(frames + extra, key=lambda frame: frame[0])
    lines = []
    for t, frame_id, data, kind in frames:
        line = candump_line(t, frame_id, data, extended=kind == "extended")
        if kind == "remote":
            line = line.replace("#\n", "#R\n")
        if kind == "error":
            line = candump_line(t, 0x20000080, bytes(8), extended=True)
        lines.append(line)
    path = tmp_path_factory.mktemp("faults") / "faults.log"
    path.write_text("".join(lines))
    return path, frames


def test_injected_faults_are_counted_exactly(faulty_trace: tuple[Path, list[list]], codec: Codec) -> None:
    report = analyse_trace(faulty_trace[0])
    expected = {name: dict.fromkeys(FAULT_FIELDS, 0) for name in (m.name for m in codec)}
    expected["HandLever"].update(gaps=1, frames_lost_in_gaps=3, counter_skips=1, frames_lost_by_counter=3)
    # the repeated counter is a repeat, and the next frame then jumps by 2
    expected["TipGyro"].update(counter_repeats=1, counter_skips=1, frames_lost_by_counter=1)
    # frames failing CRC or length are left out of the counter sequence: the next one jumps by 2
    expected["StrainGauge"].update(crc_errors=1, counter_skips=1, frames_lost_by_counter=1)
    expected["AngleEncoder"].update(dlc_errors=1, counter_skips=1, frames_lost_by_counter=1)
    expected["EcuStatus"].update(remote_frames=1)
    got = {m.name: {field: getattr(m, field) for field in FAULT_FIELDS} for m in report.bus.messages}
    assert got == expected
    assert [(u.frame_id, u.extended, u.count) for u in report.bus.unknown_ids] == [(0x123, False, 5),
                                                                                  (0x18FF0001, True, 2)]
    bus = report.bus
    assert (bus.frames, bus.error_frames, bus.remote_frames, bus.fd_frames, bus.timestamps_backwards) == (
        3000 - 3 + 9, 1, 1, 0, 0)


def test_timing_statistics_equal_a_direct_computation(faulty_trace: tuple[Path, list[list]], codec: Codec) -> None:
    path, frames = faulty_trace
    report = analyse_trace(path)
    for stats in report.bus.messages:
        message = codec[stats.name]
        times = np.array([f[0] for f in frames if f[1] == message.frame_id and f[3] != "remote"])
        intervals = np.diff(times)
        cycle = message.cycle_time_us
        regular = intervals[intervals <= 1.5 * cycle]
        assert stats.count == len(times)
        assert stats.cycle_mean_ms == (times[-1] - times[0]) / (len(times) - 1) / 1000
        assert (stats.cycle_min_ms, stats.cycle_max_ms) == (intervals.min() / 1000, intervals.max() / 1000)
        assert stats.jitter_p99_ms == np.percentile(np.abs(regular - cycle), 99, method="inverted_cdf") / 1000


def test_same_statistics_from_every_format(tmp_path: Path, faulty_trace: tuple[Path, list[list]]) -> None:
    path, frames = faulty_trace
    reference = analyse_trace(path).bus
    messages = []
    for t, frame_id, data, kind in frames:
        messages.append(can.Message(timestamp=t / 1e6, arbitration_id=frame_id, data=data, channel="vcan0",
                                    is_extended_id=kind == "extended", is_remote_frame=kind == "remote",
                                    is_error_frame=kind == "error"))
    for suffix in (".blf", ".asc", ".csv"):
        bus = analyse_trace(write_with_python_can(tmp_path / f"faults{suffix}", messages)).bus
        assert bus.messages == reference.messages, suffix
        assert bus.unknown_ids == reference.unknown_ids
        assert bus.bus_load.bits_exact == reference.bus_load.bits_exact


def test_decoded_columns_equal_the_raw_codec_and_cantools(faulty_trace: tuple[Path, list[list]],
                                                          codec: Codec) -> None:
    path, frames = faulty_trace
    columns = decode_trace(path)
    database = cantools.database.load_file(DEFAULT_DBC)
    assert set(columns) == {m.name for m in codec}
    for message in codec:
        decoded = columns[message.name]
        rows = [f for f in frames if f[1] == message.frame_id and f[3] == "" and len(f[2]) == message.length]
        np.testing.assert_array_equal(decoded.timestamp, [int(f[0]) / 1e6 for f in rows])
        reference = [message.decode(f[2]) for f in rows]
        np.testing.assert_array_equal(decoded.crc_ok, [r.status.name == "OK" for r in reference])
        np.testing.assert_array_equal(decoded.counter, [r.counter for r in reference])
        for number, name in enumerate(message.signal_names):
            np.testing.assert_array_equal(decoded.raw[name], [r.values[number] for r in reference])
            assert decoded.raw[name].dtype == np.int64 and decoded.physical[name].dtype == np.float64
            physical = [database.decode_message(message.frame_id, f[2], decode_choices=False)[name] for f in rows]
            np.testing.assert_allclose(decoded.physical[name], physical, rtol=1e-12, atol=1e-12)


def test_bus_load_equals_a_hand_computation(tmp_path: Path, codec: Codec) -> None:
    valve = codec["ValveCommand"]
    payloads = [valve.encode([k, -1000 * k, k, 0, 0, 0, 0], k) for k in range(11)]
    path = tmp_path / "eleven.log"
    path.write_text("".join(candump_line(1_000_000 + 10_000 * k, 0x0A0, p) for k, p in enumerate(payloads)))
    load = analyse_trace(path).bus.bus_load
    # 11 standard frames of 8 bytes in 0.1 s at 500 kbit/s: a capacity of 50,000 bits
    assert load.duration_s == 0.1
    assert (load.bits_unstuffed, load.bits_worst_case) == (11 * (47 + 64), 11 * (47 + 64 + 24))
    exact = sum(literal_stuffed_length(frame_bits(0x0A0, False, False, 8, p).tolist()) + 13 for p in payloads)
    assert load.bits_exact == exact
    assert (load.load_unstuffed, load.load_worst_case, load.load_exact) == (1221 / 50_000, 1485 / 50_000,
                                                                            exact / 50_000)
    # the DBC's messages each on their cycle: sum of (47 + 8 DLC) bits per cycle, by hand from docs/can.md
    per_second = (111 * 100 + 79 * 100 + 87 * 100 + 87 * 100 + 79 * 100 + 111 * 100 + 95 * 10 + 111 * 100
                  + 103 * 100 + 111 * 100)
    assert load.dbc_unstuffed == pytest.approx(per_second / 500_000, rel=1e-12)
    assert round(100 * load.dbc_unstuffed, 1) == 17.8 and round(100 * load.dbc_worst_case, 1) == 21.5


def test_synthetic_trace_is_reproducible_from_its_seed(codec: Codec) -> None:
    first, again, other = (list(synthetic_frames(codec, 500, seed)) for seed in (11, 11, 12))
    assert first == again and first != other
    assert all(codec.by_id[frame_id].decode(data).status.name == "OK" for _, frame_id, data in first)
