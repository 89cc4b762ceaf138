"""candump and cantools as peers of a HIL run over vcan0 (issue 4, section 5; docs/vcan.md).

``candump -L`` records a lock-step HIL run on vcan0 (plant and ECU nodes in this
process, one socket each) while the run writes its own trace (TraceWriter, as
``ladder hil --trace``): python-can's reader and the project's trace reader and
decoder read the same frames (ids, data, order) from both, and ``cantools decode``
names every frame of candump's log as the trace's.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from hil_support import CYCLES, PROCESS_TIMEOUT_S, LiveRun, RecordedFrame, python_can_frames

from can_io.codec import load_codec
from tools.trace.analyse import decode_trace
from tools.trace.formats import TraceReader

pytestmark = pytest.mark.vcan

REPO = Path(__file__).resolve().parents[2]
DBC = REPO / "dbc" / "ladder.dbc"
CANTOOLS = Path(sys.executable).with_name("cantools")


def project_frames(path: Path) -> list[RecordedFrame]:
    with TraceReader(path) as reader:
        return [(int(frame_id), bool(extended), bytes(data[:length]))
                for block in reader.blocks()
                for frame_id, extended, length, data in zip(block.arbitration_id, block.is_extended, block.dlc,
                                                            block.data)]


def test_candump_log_of_a_hil_run_holds_the_runs_own_trace(live_run: LiveRun) -> None:
    ours = python_can_frames(live_run.trace)
    assert ours == [(frame.frame_id, frame.extended, frame.data) for frame in live_run.delivered]
    assert python_can_frames(live_run.candump) == ours
    assert project_frames(live_run.candump) == project_frames(live_run.trace) == ours
    assert {m.channel for m in can.CanutilsLogReader(live_run.candump)} == {"vcan0"}
    assert [frame_id for frame_id, _, _ in ours].count(load_codec()["ValveCommand"].frame_id) == CYCLES
    columns_of_candump, columns_of_trace = decode_trace(live_run.candump), decode_trace(live_run.trace)
    for name, theirs in columns_of_candump.items():
        ours_decoded = columns_of_trace[name]
        assert theirs.crc_ok.all() and np.array_equal(theirs.counter, ours_decoded.counter), name
        assert all(np.array_equal(theirs.raw[signal], ours_decoded.raw[signal]) for signal in theirs.raw), name


def test_cantools_decode_names_every_frame_of_candumps_log(live_run: LiveRun) -> None:
    with open(live_run.candump, "rb") as log:
        done = subprocess.run([str(CANTOOLS), "decode", str(DBC)], stdin=log, capture_output=True, text=True,
                              timeout=PROCESS_TIMEOUT_S, check=True)
    decoded = [line for line in done.stdout.splitlines() if line.startswith("(")]
    assert len(decoded) == len(live_run.delivered) and "Unknown" not in done.stdout
    codec = load_codec()
    expected = [codec.by_id[frame.frame_id].name for frame in live_run.delivered]
    assert re.findall(r"::\s*(\w+)\(", done.stdout) == expected
    assert set(expected) == {message.name for message in codec}
