"""Reading every format: round trips through python-can's writers, format detection, and the fast
candump reader against python-can's CanutilsLogReader frame for frame."""
from __future__ import annotations

import gzip
import io
import shutil
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from test_trace_control_support import hil_trace
from tools.trace.analyse import analyse_trace, decode_trace
from tools.trace.candump import read_candump
from tools.trace.errors import TraceError
from tools.trace.formats import TraceReader
from tools.trace.frames import ChannelNames, FrameBlock, block_from_messages

from trace_helpers import joined, python_can_block, write_with_python_can

FIELDS = ("arbitration_id", "is_extended", "is_remote", "is_error", "is_fd", "dlc")


def sample_messages(with_special: bool) -> list[can.Message]:
    rng = np.random.default_rng(7)
    messages = []
    for index in range(300):
        extended = index % 4 == 0
        size = int(rng.integers(0, 9))
        messages.append(can.Message(
            timestamp=1_700_000_000 + index * 0.001_25 + int(rng.integers(0, 200)) * 1e-6,
            arbitration_id=int(rng.integers(0, 1 << 29 if extended else 1 << 11)), is_extended_id=extended,
            data=rng.integers(0, 256, size).astype(np.uint8).tobytes(), channel="vcan0"))
    if with_special:
        messages.append(can.Message(timestamp=1_700_000_001.0, arbitration_id=0x123, is_extended_id=False,
                                    is_remote_frame=True, dlc=0, channel="vcan0"))
        messages.append(can.Message(timestamp=1_700_000_001.5, is_error_frame=True, channel="vcan0"))
    return messages


def expected_block(messages: list[can.Message]) -> dict[str, np.ndarray]:
    return {
        "relative_us": np.array([round((m.timestamp - messages[0].timestamp) * 1e6) for m in messages]),
        "arbitration_id": np.array([0 if m.is_error_frame else m.arbitration_id for m in messages]),
        "is_extended": np.array([m.is_extended_id and not m.is_error_frame for m in messages]),
        "is_remote": np.array([m.is_remote_frame for m in messages]),
        "is_error": np.array([m.is_error_frame for m in messages]),
        "is_fd": np.zeros(len(messages), bool),
        "dlc": np.array([m.dlc for m in messages]),
        "data": np.array([list(bytes(m.data or b"")) + [0] * (8 - len(m.data or b"")) for m in messages]),
    }


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".mf4", ".trc", ".csv", ".log.gz", ".blf.gz", ".asc.gz",
                                    ".mf4.gz"])
def test_round_trip_through_python_can_writers(tmp_path: Path, suffix: str) -> None:
    messages = sample_messages(with_special=not suffix.startswith(".trc"))  # TRCWriter skips remote/error
    plain = tmp_path / ("trace" + suffix.removesuffix(".gz"))
    write_with_python_can(plain, messages)
    path = plain
    if suffix.endswith(".gz"):
        path = tmp_path / ("trace" + suffix)
        with plain.open("rb") as source, gzip.open(path, "wb") as target:
            shutil.copyfileobj(source, target)
    with TraceReader(path) as reader:
        block = joined(reader.blocks())
        assert reader.format == {".log": "candump", ".asc": "asc", ".blf": "blf", ".mf4": "mf4", ".trc": "trc",
                                 ".csv": "csv"}[suffix[:4]]
        assert reader.detected_by == "content"
    expected = expected_block(messages)
    np.testing.assert_array_equal(block.time_us - block.time_us[0], expected["relative_us"])
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(block, name), expected[name], err_msg=name)
    np.testing.assert_array_equal(block.data[:, :8], expected["data"])


def test_content_wins_over_a_lying_extension(tmp_path: Path) -> None:
    messages = sample_messages(with_special=False)[:20]
    asc = write_with_python_can(tmp_path / "real.asc", messages)
    disguised = tmp_path / "disguised.log"
    disguised.write_bytes(asc.read_bytes())
    with TraceReader(disguised) as reader:
        assert (reader.format, reader.detected_by, reader.extension_format) == ("asc", "content", "candump")
        assert len(joined(reader.blocks())) == 20
    candump = write_with_python_can(tmp_path / "real.log", messages)
    text = tmp_path / "capture.txt"
    text.write_bytes(candump.read_bytes())
    with TraceReader(text) as reader:
        assert (reader.format, reader.extension_format) == ("candump", None)


def assert_same_frames(ours: FrameBlock, our_names: list[str], theirs: FrameBlock, their_names: list[str]) -> None:
    assert len(ours) == len(theirs)
    np.testing.assert_array_equal(ours.timestamp, theirs.timestamp)
    np.testing.assert_array_equal(ours.time_us, theirs.time_us)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), err_msg=name)
    width = max(ours.data.shape[1], theirs.data.shape[1])
    np.testing.assert_array_equal(np.pad(ours.data, ((0, 0), (0, width - ours.data.shape[1]))),
                                  np.pad(theirs.data, ((0, 0), (0, width - theirs.data.shape[1]))))
    data_frames = ~theirs.is_error  # python-can gives error frames no channel
    assert [our_names[i] for i in ours.channel[data_frames]] == [their_names[i] for i in theirs.channel[data_frames]]


def fast_read(path: Path, chunk_bytes: int = 1 << 20) -> tuple[FrameBlock, list[str]]:
    channels = ChannelNames()
    with path.open("rb") as file:
        return joined(read_candump(file, str(path), channels, chunk_bytes)), channels.names


def test_fast_reader_equals_python_can_on_python_can_output(tmp_path: Path) -> None:
    messages = sample_messages(with_special=True)
    messages += [
        can.Message(timestamp=1_700_000_002.0, arbitration_id=0x1ABCDEF, is_extended_id=True, is_fd=True,
                    bitrate_switch=True, data=bytes(range(24)), channel="can1"),
        can.Message(timestamp=1_700_000_002.1, arbitration_id=0x7FF, is_extended_id=False, is_rx=False,
                    data=b"\x01\x02", channel="can1"),
    ]
    path = write_with_python_can(tmp_path / "mixed.log", messages)
    channels = ChannelNames()
    assert_same_frames(*fast_read(path), python_can_block(path, channels), channels.names)


def test_fast_reader_equals_python_can_on_hand_written_variants(tmp_path: Path) -> None:
    path = tmp_path / "variants.log"
    path.write_bytes(
        b"(1.000000) vcan0 123#DEADBEEF\r\n"
        b"\n"
        b"(1.5) vcan0 12345678#00 R\n"
        b"   \n"
        b"(2) vcan0 7FF#R\n"
        b"(.25) vcan0 7FF#r8 t\n"
        b"(3.000001)  vcan0\t 20000080#0000000000000000\n"
        b"(3.000002) vcan0 123##1001122334455667788\n"
        b"(1700000000.12345678) can10 1#11 \n"
        b"(4.0) vcan0 124#cdEF\n")
    channels = ChannelNames()
    assert_same_frames(*fast_read(path), python_can_block(path, channels), channels.names)


def test_fast_reader_with_timestamps_of_one_width_but_another_point(tmp_path: Path) -> None:
    path = tmp_path / "points.log"
    path.write_bytes(b"(25) vcan0 123#00\n(2.5) vcan0 123#01\n(.25) vcan0 123#02\n")
    channels = ChannelNames()
    ours, names = fast_read(path)
    assert ours.timestamp.tolist() == [25.0, 2.5, 0.25]
    assert_same_frames(ours, names, python_can_block(path, channels), channels.names)


def test_fast_reader_is_independent_of_chunk_boundaries(tmp_path: Path) -> None:
    path = write_with_python_can(tmp_path / "chunks.log", sample_messages(with_special=True))
    whole, names = fast_read(path)
    pieces, piece_names = fast_read(path, chunk_bytes=97)
    assert_same_frames(pieces, piece_names, whole, names)


frame_lines = st.tuples(
    st.integers(0, 10**10 - 1), st.integers(0, 6), st.sampled_from(["vcan0", "can1", "x"]),
    st.booleans(), st.integers(0, (1 << 29) - 1), st.binary(max_size=8), st.sampled_from(["", " R", " T"]),
)


@settings(max_examples=40, deadline=None)
@given(st.lists(frame_lines, min_size=1, max_size=30))
def test_fast_reader_equals_python_can_on_random_lines(lines: list[tuple]) -> None:
    text = []
    for micros, decimals, channel, extended, frame_id, data, direction in lines:
        seconds = f"{micros // 10**6}.{micros % 10**6:06d}"[: len(str(micros // 10**6)) + 1 + decimals]
        identifier = f"{frame_id:08X}" if extended else f"{frame_id & 0x7FF:03X}"
        text.append(f"({seconds.rstrip('.')}) {channel} {identifier}#{data.hex()}{direction}\n")
    raw = "".join(text).encode()
    channels, ours_channels = ChannelNames(), ChannelNames()
    ours = joined(read_candump(io.BytesIO(raw), "random.log", ours_channels, chunk_bytes=64))
    theirs = python_can_block_from_text(raw.decode(), channels)
    assert_same_frames(ours, ours_channels.names, theirs, channels.names)


def python_can_block_from_text(text: str, channels: ChannelNames) -> FrameBlock:
    return block_from_messages(list(can.CanutilsLogReader(io.StringIO(text))), channels)


def test_an_unknown_extension_and_content_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("shopping list\nmilk\n")
    with pytest.raises(TraceError, match=r"notes.txt, line 1: cannot tell the trace format .* supported: candump"):
        TraceReader(path)


def test_an_mf4_hil_trace_reports_and_decodes_as_its_candump_log() -> None:
    """`ladder hil --trace run.mf4` and `run.log` of the same run: the same statistics and columns."""
    log, mf4 = (hil_trace("mf4_pair", suffix, duration_s=1.0, jitter_us=100) for suffix in (".log", ".mf4"))
    from_log, from_mf4 = analyse_trace(log), analyse_trace(mf4)
    assert from_mf4.format == "mf4" and from_mf4.bus.frames == from_log.bus.frames > 0
    assert from_mf4.bus.messages == from_log.bus.messages and from_mf4.bus.bus_load == from_log.bus.bus_load
    columns_log, columns_mf4 = decode_trace(log), decode_trace(mf4)
    for name, decoded in columns_log.items():
        np.testing.assert_allclose(columns_mf4[name].timestamp, decoded.timestamp, rtol=0, atol=1e-6)
        for signal, values in decoded.raw.items():
            np.testing.assert_array_equal(columns_mf4[name].raw[signal], values, err_msg=f"{name}.{signal}")
