"""The C ECU program (firmware_ref/c/ecu, its sanitized build) in lock-step with `ladder plant
-i socketcan -c vcan0` for the paper's move (issue 14; docs/vcan.md "The C ECU in lock-step"):
`ladder ecu --firmware build` (lock-step by default: ecu/ladder_ecu_lockstep.c) follows the
plant's simulated clock, so the run does not depend on the speed of the machine (the emulated
VM, where the Python plant cannot keep real time) and gives, to the byte, the plant's trace of
the in-memory Python run (`ladder hil --trace`), while `candump -L vcan0` records the bus: the
ECU ends ACTIVE with the Python ECU's counters, clean under ASan/UBSan, the move meets the
headline bounds and `ladder trace replay` of candump's log passes bit for bit.
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from can_io.codec import load_codec
from can_io.nodes.ecu import NODE as ECU_NODE
from tools import cli
from tools.hil import firmware
from tools.hil.child import LineProcess
from tools.hil.move import parse_move_line

pytestmark = pytest.mark.vcan
ROOT = Path(__file__).resolve().parents[2]
#: the longest a process of the run may take (s): the emulated VM runs Python about 13 times slower
PROCESS_TIMEOUT_S = 900.0
#: both sides wait this long (s) for the other: the plant's Python starts in tens of seconds in the VM
CONNECT_TIMEOUT_S = 600.0
PEAK_BOUND_PERCENT, SWAY_BOUND_PERCENT = 35.0, 3.0  # headline bounds (README), % of uncontrolled
#: the ECU's lines of a report, the controller's name left out: its cycles and final state, its received frames
ECU_LINES = re.compile(r"^  ECU (?:\(.*\))?(: \d+ cycles, final state \w+|received: .*)$", re.MULTILINE)
#: the frames an ECU cycle sends: the DBC's messages of the ECU
TX_FRAMES_PER_CYCLE = sum(ECU_NODE in message.senders for message in load_codec())
LOCKSTEP_LINE = re.compile(r"^  ECU lock-step: (\d+) cycles to t = \S+ s, (\d+) frames received, (\d+) sent$",
                           re.MULTILINE)


def ladder(*argv: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *argv]


def child_env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT))


@dataclass(frozen=True)
class LockstepRun:
    """The C ECU process (through `ladder ecu --firmware`) and the plant process on vcan0, and the
    in-memory Python run of the same scenario: outputs, exit codes, traces, candump's log."""

    ecu_code: int
    ecu_summary: str
    ecu_errors: str
    plant: subprocess.CompletedProcess[str]
    plant_trace: Path
    memory_report: str
    memory_trace: Path
    log: Path


@pytest.fixture(scope="module")
def lockstep_run(vcan_channel: str, candump_log, tmp_path_factory: pytest.TempPathFactory) -> LockstepRun:
    folder = tmp_path_factory.mktemp("c-ecu-lockstep")
    sanitized = firmware.cached_ecu_program(folder / "build", "sanitized")
    memory_trace, plant_trace = folder / "memory.log", folder / "plant.log"
    started = time.monotonic()
    with contextlib.redirect_stdout(io.StringIO()) as memory_report:
        assert cli.main(["hil", "--trace", str(memory_trace)]) == 0
    memory_s = time.monotonic() - started
    recording = candump_log(folder / "raw.log")
    ecu = LineProcess(ladder("ecu", "--firmware", str(sanitized), "-c", vcan_channel, "--connect-timeout",
                             str(CONNECT_TIMEOUT_S)), stderr=subprocess.PIPE, env=child_env())
    try:
        first = ecu.read_line(PROCESS_TIMEOUT_S)
        assert first is not None and first.startswith("ladder ecu: ready on socketcan "), first
        started = time.monotonic()
        plant = subprocess.run(ladder("plant", "-i", "socketcan", "-c", vcan_channel, "--trace", str(plant_trace),
                                      "--connect-timeout", str(CONNECT_TIMEOUT_S)),
                               capture_output=True, text=True, timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
        ecu_code = ecu.process.wait(timeout=PROCESS_TIMEOUT_S)
        run_s = time.monotonic() - started
        lines = []
        while (line := ecu.read_line(10.0)) is not None:
            lines.append(line)
        assert ecu.process.stderr is not None
        ecu_errors = ecu.process.stderr.read()
    finally:
        ecu.stop()
    log = recording.save(folder / "c_ecu_lockstep.log")
    recording.stop()
    summary = "\n".join(lines)
    print(f"\nin memory: {memory_s:.1f} s; C ECU in lock-step over {vcan_channel}: {run_s:.1f} s (plant start to "
          f"ECU exit)\n{summary}\nplant:\n{plant.stdout}")
    return LockstepRun(ecu_code, summary, ecu_errors, plant, plant_trace, memory_report.getvalue(), memory_trace, log)


def test_the_plants_trace_is_the_in_memory_runs_to_the_byte(lockstep_run: LockstepRun) -> None:
    assert lockstep_run.plant.returncode == 0, lockstep_run.plant.stderr
    assert lockstep_run.plant_trace.read_bytes() == lockstep_run.memory_trace.read_bytes()


def test_the_c_ecu_runs_clean_under_asan_and_counts_as_the_python_ecu(lockstep_run: LockstepRun) -> None:
    """Exit 0 and nothing on stderr (no sanitizer report); the lock-step report of `ladder ecu`;
    the final state and the received frames by kind those of the Python ECU in memory."""
    assert lockstep_run.ecu_code == 0 and lockstep_run.ecu_errors == "", lockstep_run.ecu_errors
    assert lockstep_run.ecu_summary.startswith("ladder ecu: lock-step over socketcan "), lockstep_run.ecu_summary
    served = LOCKSTEP_LINE.search(lockstep_run.ecu_summary)
    assert served is not None, lockstep_run.ecu_summary
    cycles, received, sent = (int(value) for value in served.groups())
    assert sent == TX_FRAMES_PER_CYCLE * cycles and received > 0
    python_lines = ECU_LINES.findall(lockstep_run.memory_report)
    c_lines = ECU_LINES.findall(lockstep_run.ecu_summary)
    assert len(c_lines) == 2 and c_lines == python_lines, (c_lines, python_lines)
    assert c_lines[0].endswith("final state ACTIVE") and c_lines[0] == f": {cycles} cycles, final state ACTIVE"


def test_the_move_meets_the_headline_bounds(lockstep_run: LockstepRun) -> None:
    move = parse_move_line(lockstep_run.plant.stdout)
    assert move is not None, lockstep_run.plant.stdout
    assert move.peak_percent <= PEAK_BOUND_PERCENT and move.sway_percent <= SWAY_BOUND_PERCENT, lockstep_run.plant.stdout


def test_candumps_log_replays_bit_for_bit(lockstep_run: LockstepRun) -> None:
    replay = subprocess.run(ladder("trace", "replay", str(lockstep_run.log)), capture_output=True, text=True,
                            timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    print(f"\nreplay: {replay.stdout.strip()}")
