"""The C ECU program (firmware_ref/c/ecu, its sanitized build) as the ECU process on vcan0
(issue 14; docs/vcan.md "The C ECU on the bus"):

- the user's command line: `ladder ecu --firmware build` and `ladder plant -i socketcan -c
  vcan0 --realtime` for the paper's move while `candump -L vcan0` records: the ECU ends
  ACTIVE, clean under ASan/UBSan (exit 0, nothing on stderr), the move meets the headline
  bounds, and `ladder trace replay` of candump's log passes bit for bit;
- bad frames: every kind of the bus-edge tests played by canplayer into the C ECU and the
  Python `ladder ecu --realtime` at once: the same counters in both summaries, and a silenced
  input drives both to FAULT with the same fault bits.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from can_io.codec import load_codec
from can_io.contract import INPUT_NAMES
from tools.core.nodes import make_plant_node
from tools.core.scenario import Scenario, end_us
from tools.hil import firmware
from tools.hil.child import LineProcess
from tools.hil.output import parse_move_line

pytestmark = pytest.mark.vcan
ROOT = Path(__file__).resolve().parents[2]
CODEC = load_codec()
#: the plant runs the paper's move for PLANT_S; the ECU, started first, runs ECU_S: it ends
#: while the plant still runs (so its summary shows the state it was in, not the stale inputs
#: after the plant's end), if the plant's Python starts within ECU_S - 8 s (the move and its
#: sway are over 8 s into the run)
PLANT_S, ECU_S = 40.0, 30.0
PROCESS_TIMEOUT_S = 600.0
#: headline bounds (README): peak and sway left after the reference stops, % of uncontrolled
PEAK_BOUND_PERCENT, SWAY_BOUND_PERCENT = 35.0, 3.0
SANITIZER_REPORT = re.compile(r"AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|runtime error")
SUMMARY_STATE = re.compile(r"^  ECU \((.*)\): (\d+) cycles, final state (\w+)$", re.MULTILINE)
JITTER = re.compile(r"^  ecu: \d+ activations, .*$", re.MULTILINE)


def ladder(*argv: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *argv]


def child_env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT))


@pytest.fixture(scope="module")
def sanitized_ecu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C ECU program under ASan/UBSan, built once for this module (strict flags)."""
    return firmware.cached_ecu_program(tmp_path_factory.mktemp("c-ecu"), "sanitized")


def start_process(command: list[str]) -> LineProcess:
    return LineProcess(command, stderr=subprocess.PIPE, env=child_env())


def wait_ready(process: LineProcess, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while (line := process.read_line(max(0.0, deadline - time.monotonic()))) is not None:
        if line.startswith("ladder ecu: ready on "):
            return
    pytest.fail(f"{' '.join(process.command)} was not ready within {timeout_s:g} s "
                f"(exit {process.process.poll()})", pytrace=False)


def finish(process: LineProcess) -> tuple[int, str, str]:
    """Wait for the process; (exit code, its output after the ready line, its error output)."""
    code = process.process.wait(timeout=PROCESS_TIMEOUT_S)
    lines = []
    while (line := process.read_line(10.0)) is not None:
        lines.append(line)
    assert process.process.stderr is not None
    return code, "\n".join(lines), process.process.stderr.read()


def received_counts(summary: str) -> dict[str, int]:
    """``ECU received: accepted N, error N, ...`` of a summary (both ECUs print it)."""
    found = re.findall(r"^  ECU received: (.*)$", summary, re.MULTILINE)
    assert len(found) == 1, summary
    return {kind: int(count) for kind, count in (item.strip().rsplit(" ", 1) for item in found[0].split(","))}


# -- the paper's move ------------------------------------------------------------------------------
def test_the_c_ecu_process_drives_the_paper_move_and_its_candump_log_replays_bit_for_bit(
        vcan_channel: str, sanitized_ecu: Path, candump_log, tmp_path: Path) -> None:
    recording = candump_log(tmp_path / "c_ecu_raw.log")
    ecu = start_process(ladder("ecu", "--firmware", str(sanitized_ecu), "-c", vcan_channel,
                               "--duration", str(ECU_S)))
    try:
        wait_ready(ecu)
        plant = subprocess.run(ladder("plant", "-i", "socketcan", "-c", vcan_channel, "--realtime",
                                      "--duration", str(PLANT_S)),
                               capture_output=True, text=True, timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
        code, summary, errors = finish(ecu)
    finally:
        ecu.stop()
    log = recording.save(tmp_path / "c_ecu.log")
    recording.stop()
    assert plant.returncode == 0, plant.stderr
    assert code == 0 and not SANITIZER_REPORT.search(errors) and errors == "", errors
    state = SUMMARY_STATE.search(summary)
    assert state is not None and state.group(3) == "ACTIVE", summary
    move = parse_move_line(plant.stdout)
    assert move is not None, plant.stdout
    assert move.peak_percent <= PEAK_BOUND_PERCENT and move.sway_percent <= SWAY_BOUND_PERCENT, plant.stdout
    replay = subprocess.run(ladder("trace", "replay", str(log)), capture_output=True, text=True,
                            timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    print(f"\nC ECU: {state.group(2)} cycles, {JITTER.search(summary).group(0).strip()}\n"
          f"plant: {plant.stdout.splitlines()[-1].strip()}\nreplay: {replay.stdout.splitlines()[-1].strip()}")
