"""Time stamps of the traces we write: wall-clock epoch for real-time runs, simulated time from the
lock-step epoch (2026-01-01T00:00:00Z) for lock-step runs, and can-utils' log2asc on both."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from can_io.nodes.frames import Frame
from can_io.nodes.trace import LOCKSTEP_EPOCH_S, TraceWriter
from test_trace_control_support import PAPER_MOVE_S, hil_trace, read_candump, write_frames
from tools.trace.analyse import decode_trace
from tools.trace.control import control_report

REPO = Path(__file__).resolve().parents[3]
LOG2ASC = shutil.which("log2asc")
needs_log2asc = pytest.mark.skipif(LOG2ASC is None, reason="can-utils' log2asc is not installed "
                                   "(apt-get install can-utils, or tools/vcan/install.sh host)")


def test_a_realtime_hil_trace_carries_wall_clock_epoch_time_stamps(tmp_path: Path) -> None:
    trace = tmp_path / "rt.log"
    before = time.time()
    done = subprocess.run([sys.executable, "-m", "tools.cli", "hil", "--realtime", "--duration", "0.3", "--trace",
                           str(trace)], capture_output=True, text=True, cwd=REPO, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    after = time.time()
    assert done.returncode == 0, done.stderr
    stamps = [message.timestamp for message in can.LogReader(trace)]
    assert len(stamps) > 100
    assert before <= stamps[0] <= stamps[-1] <= after


def test_a_lockstep_trace_counts_simulated_time_from_the_lockstep_epoch() -> None:
    stamps = [message.timestamp - LOCKSTEP_EPOCH_S for message in can.LogReader(hil_trace("epoch", duration_s=0.5))]
    assert 0 < stamps[0] < 0.01 and 0.49 < stamps[-1] < 0.5


def test_the_control_figures_do_not_depend_on_the_epoch(tmp_path: Path) -> None:
    """The paper's move at the lock-step epoch and the same frames from t = 0: equal figures, to the bit."""
    trace = hil_trace("paper_full", mode="full", duration_s=PAPER_MOVE_S)  # test_trace_control's run
    from_zero = write_frames(tmp_path / "from_zero.log", [(t_us - LOCKSTEP_EPOCH_S * 1_000_000, frame_id, data)
                                                          for t_us, frame_id, data in read_candump(trace)])
    at_epoch, at_zero = (control_report(decode_trace(path)) for path in (trace, from_zero))
    assert len(at_epoch.moves) == 1 and at_epoch.moves == at_zero.moves
    assert (at_epoch.gyro_peaks, at_epoch.strain_peaks) == (at_zero.gyro_peaks, at_zero.strain_peaks)


def asc_frames(asc: str) -> tuple[int, list[float]]:
    """(header lines `date ...`, times of the frame lines) of log2asc's output."""
    lines = asc.splitlines()
    return (sum(line.startswith("date ") for line in lines),
            [float(line.split()[0]) for line in lines if line.strip()[:1].isdigit()])


@needs_log2asc
def test_log2asc_converts_a_wall_clock_trace_without_artefacts(tmp_path: Path) -> None:
    """One header; ASC times are the .log's counted from its first frame (log2asc's origin)."""
    start = time.time()
    with TraceWriter(tmp_path / "tap.log") as writer:
        for k in range(300):
            writer.on_message_received(Frame(0x100 + k % 3, bytes([k % 256] * 4)).to_message(start + k * 0.01, "can0"))
    stamps = [message.timestamp for message in can.LogReader(tmp_path / "tap.log")]
    converted = subprocess.run([LOG2ASC, "-I", str(tmp_path / "tap.log"), "can0"], capture_output=True, text=True,
                               check=True, timeout=30)
    headers, times = asc_frames(converted.stdout)
    assert headers == 1
    assert times == pytest.approx([stamp - stamps[0] for stamp in stamps], abs=1e-6)


@needs_log2asc
def test_log2asc_converts_a_lockstep_trace_without_artefacts(tmp_path: Path) -> None:
    trace = hil_trace("epoch", duration_s=0.5)
    converted = subprocess.run([LOG2ASC, "-I", str(trace), "can0"], capture_output=True, text=True, check=True,
                               timeout=30)
    headers, times = asc_frames(converted.stdout)
    stamps = [message.timestamp for message in can.LogReader(trace)]
    assert headers == 1
    assert times == pytest.approx([stamp - stamps[0] for stamp in stamps], abs=1e-6)


def test_ladder_hil_writes_an_mf4_trace(tmp_path: Path) -> None:
    trace = tmp_path / "out" / "hil.mf4"
    done = subprocess.run([sys.executable, "-m", "tools.cli", "hil", "--duration", "0.3", "--trace", str(trace)],
                          capture_output=True, text=True, cwd=REPO, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0, done.stderr
    stamps = [message.timestamp - LOCKSTEP_EPOCH_S for message in can.MF4Reader(trace)]
    assert f"trace: {trace} ({len(stamps)} frames)" in done.stdout
    assert 0 < stamps[0] < 0.01 and stamps == sorted(stamps)
