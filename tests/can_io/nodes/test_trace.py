"""Traces: python-can's writers, readable by cantools and python-can, written atomically."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import asammdf
import can
import pytest

from can_io.defaults import TRACE_FORMATS
from can_io.mf4 import load_mf4
from can_io.nodes.frames import Frame
from can_io.nodes.trace import LOCKSTEP_EPOCH_S, MF4_BATCH_FRAMES, WRITERS, TraceError, TraceWriter
from tools.core.nodes import run_hil
from tools.core.scenario import Scenario

REPO = Path(__file__).resolve().parents[3]
load_mf4()  # python-can's MF4 classes, used directly below (can_io.mf4)
CANTOOLS = Path(sys.executable).with_name("cantools")


@pytest.fixture(scope="module")
def traced_run(tmp_path_factory: pytest.TempPathFactory):
    """One lock-step run written to every format at once."""
    folder = tmp_path_factory.mktemp("traces")
    writers = [TraceWriter(folder / f"run{suffix}") for suffix in WRITERS]
    sent: list[tuple[int, Frame]] = []

    def record(t_us: int, frame: Frame) -> None:
        sent.append((t_us, frame))
        for writer in writers:
            writer.record(t_us * 1e-6, frame)

    result = run_hil(Scenario(duration_s=1.0, jitter_us=100), on_delivery=record)
    for writer in writers:
        writer.close()
    return folder, sent, result


@pytest.mark.parametrize("suffix", list(WRITERS))
def test_python_can_reads_back_every_frame(traced_run, suffix: str) -> None:
    folder, sent, result = traced_run
    # ASC absolute: its times plus the date of its trigger block (local time both ways)
    read = list(can.LogReader(folder / f"run{suffix}", **({"relative_timestamp": False} if suffix == ".asc" else {})))
    assert len(read) == len(sent) == result.bus.frames
    assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in read] == [
        (f.frame_id, f.extended, f.data) for _, f in sent]
    # the lock-step epoch plus the simulated time in every format, to the microsecond in float64
    assert [round((m.timestamp - LOCKSTEP_EPOCH_S) * 1e6) for m in read] == [t for t, _ in sent]


def test_the_candump_log_holds_the_epoch_plus_every_microsecond_in_its_digits(traced_run) -> None:
    folder, sent, _ = traced_run
    stamps = [line.split()[0].strip("()").split(".") for line in (folder / "run.log").read_text().splitlines()]
    assert [(int(seconds) - LOCKSTEP_EPOCH_S) * 1_000_000 + int(micros) for seconds, micros in stamps] == [
        t for t, _ in sent]
    assert all(len(micros) == 6 for _, micros in stamps)


def asc_date(line: str, keyword: str) -> float:
    """The instant (s from the Unix epoch) an ASC header line after ``keyword`` names, in local time as written."""
    return datetime.strptime(line.removeprefix(keyword), "%a %b %d %H:%M:%S.%f %Y").timestamp()


def test_the_measurements_begin_at_the_epoch_and_the_headers_name_it(traced_run) -> None:
    folder, sent, _ = traced_run
    assert sent[0][0] > 0
    asc = (folder / "run.asc").read_text().splitlines()
    assert asc_date(asc[0], "date ") == asc_date(asc[3], "Begin Triggerblock ") == LOCKSTEP_EPOCH_S
    assert asc[4].split() == ["0.000000", "Start", "of", "measurement"]
    assert [line.split()[0] for line in asc[5:8]] == [f"{t * 1e-6:.6f}" for t, _ in sent[:3]]
    assert asammdf.MDF(folder / "run.mf4").header.start_time.timestamp() == LOCKSTEP_EPOCH_S
    assert sent[0][0] < 1000  # python-can's BLF writer starts at the first frame's millisecond: the epoch here
    assert can.BLFReader(folder / "run.blf").start_timestamp == LOCKSTEP_EPOCH_S
    # the instant docs/trace.md names: a date a real log could have
    assert datetime.fromtimestamp(LOCKSTEP_EPOCH_S, timezone.utc) == datetime(2026, 1, 1, tzinfo=timezone.utc)


def test_a_trace_without_frames_still_has_its_asc_header(tmp_path: Path) -> None:
    opened = time.time()
    TraceWriter(tmp_path / "empty.asc").close()
    lines = (tmp_path / "empty.asc").read_text().splitlines()
    assert [line.split()[0] for line in lines] == ["date", "base", "internal", "Begin", "0.000000", "End"]
    assert asc_date(lines[3], "Begin Triggerblock ") == pytest.approx(opened, abs=1.0)
    assert list(can.LogReader(tmp_path / "empty.asc")) == []


def test_a_bus_tap_keeps_the_wall_clock_and_begins_when_opened(tmp_path: Path) -> None:
    """Frames a listener hands over keep their epoch time stamps; the ASC measurement begins at the opening."""
    opened = time.time()
    with TraceWriter(tmp_path / "tap.asc") as asc, TraceWriter(tmp_path / "tap.log") as log:
        message = can.Message(timestamp=time.time() + 0.25, arbitration_id=0x100, data=bytes(4),
                              is_extended_id=False, channel="vcan0")
        asc.on_message_received(message)
        log.on_message_received(message)
    (logged,) = can.LogReader(tmp_path / "tap.log")
    assert logged.timestamp == pytest.approx(message.timestamp, abs=1e-6)
    (relative,) = [float(line.split()[0]) for line in (tmp_path / "tap.asc").read_text().splitlines()
                   if line.strip().endswith("00 00 00 00")]
    assert relative == pytest.approx(message.timestamp - opened, abs=0.05)


def test_cantools_decodes_every_frame_of_the_candump_log(traced_run) -> None:
    folder, sent, _ = traced_run
    with open(folder / "run.log", "rb") as trace:
        done = subprocess.run([str(CANTOOLS), "decode", str(REPO / "dbc" / "ladder.dbc")], stdin=trace,
                              capture_output=True, text=True, timeout=120, check=True)
    decoded = [line for line in done.stdout.splitlines() if line.startswith("(")]
    assert len(decoded) == len(sent)
    assert "Unknown" not in done.stdout
    assert sum("ValveCommand(" in line for line in done.stdout.splitlines()) == 100


def test_a_failed_run_leaves_no_trace_and_keeps_the_old_one(tmp_path: Path) -> None:
    target = tmp_path / "keep.log"
    target.write_text("old trace\n")
    with pytest.raises(RuntimeError), TraceWriter(target) as writer:
        writer.record(0.0, Frame(0x100, bytes(4)))
        raise RuntimeError("run failed")
    assert target.read_text() == "old trace\n"
    assert [path.name for path in tmp_path.iterdir()] == ["keep.log"]


@pytest.mark.parametrize(("name", "problem"), [("trace.mf5", "unknown format"), ("a_file/trace.log", "is a file")])
def test_unwritable_traces_are_clear_errors(tmp_path: Path, name: str, problem: str) -> None:
    (tmp_path / "a_file").write_text("")
    with pytest.raises(TraceError, match=problem) as caught:
        TraceWriter(tmp_path / name)
    assert caught.value.exit_code == 2


def test_the_formats_the_options_list_are_the_formats_written() -> None:
    assert list(TRACE_FORMATS) == list(WRITERS)


def test_a_trace_in_a_missing_folder_creates_it(tmp_path: Path) -> None:
    target = tmp_path / "out" / "runs" / "hil.log"
    with TraceWriter(target) as writer:
        writer.record(0.0, Frame(0x100, bytes(4)))
    assert len(list(can.LogReader(target))) == 1


def test_an_mf4_of_several_batches_keeps_every_frame_in_order(tmp_path: Path) -> None:
    frames = [(k * 0.0005, Frame(0x100 + k % 7, k.to_bytes(4, "little"))) for k in range(2 * MF4_BATCH_FRAMES + 5)]
    with TraceWriter(tmp_path / "long.mf4") as writer:
        for t_s, frame in frames:
            writer.record(t_s, frame)
    read = list(can.MF4Reader(tmp_path / "long.mf4"))
    assert [(m.arbitration_id, bytes(m.data)) for m in read] == [(f.frame_id, f.data) for _, f in frames]
    assert [m.timestamp - LOCKSTEP_EPOCH_S for m in read] == pytest.approx([t for t, _ in frames], abs=1e-6)


def test_asammdf_is_imported_with_the_first_mf4_not_with_python_can(tmp_path: Path) -> None:
    """`import tools` defers python-can's import of asammdf (~1.3 s); load_mf4 makes its MF4 classes work."""
    script = f"""
import sys, tools, can
assert "asammdf" not in sys.modules and can.io.mf4.asammdf is None
from can_io.mf4 import load_mf4
load_mf4()
with can.Logger({str(tmp_path / "x.mf4")!r}) as writer:
    writer.on_message_received(can.Message(timestamp=1.0, arbitration_id=0x100, data=b"ab", is_extended_id=False))
(message,) = can.LogReader({str(tmp_path / "x.mf4")!r})
assert (message.arbitration_id, bytes(message.data)) == (0x100, b"ab")
import asammdf
print("ok")
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0 and done.stdout == "ok\n", done.stderr
