"""Time stamps of the traces we write: wall-clock epoch for real-time runs, simulated time for lock-step
runs, and can-utils' log2asc on both."""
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
from can_io.nodes.trace import TraceWriter
from test_trace_control_support import hil_trace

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


def test_a_lockstep_trace_counts_simulated_time_from_zero() -> None:
    stamps = [message.timestamp for message in can.LogReader(hil_trace("epoch", duration_s=0.5))]
    assert 0 < stamps[0] < 0.01 and 0.49 < stamps[-1] < 0.5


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
@pytest.mark.xfail(strict=True, reason="can-utils 2020.11's log2asc takes a frame in second 0 for 'no frame yet' "
                   "(its start time 0 doubles as that flag): a lock-step trace, simulated time from 0, gets the "
                   "ASC header again for every frame of its first second; fixing it needs a lock-step epoch other "
                   "than 0 (docs/trace.md, 'Time stamps')")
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
    stamps = [message.timestamp for message in can.MF4Reader(trace)]
    assert f"trace: {trace} ({len(stamps)} frames)" in done.stdout
    assert 0 < stamps[0] < 0.01 and stamps == sorted(stamps)
