"""The C ECU program (firmware_ref/c/ecu, its sanitized build) in lock-step with `ladder plant
-i socketcan -c vcan0` for the paper's move (issue 14; docs/vcan.md "The C ECU in lock-step"):
`ladder ecu --firmware build` (lock-step by default: ecu/ladder_ecu_lockstep.c) follows the
plant's simulated clock, so the run does not depend on the speed of the machine (the emulated
VM, where the Python plant cannot keep real time) and gives, to the byte, the plant's trace of
the in-memory Python run (`ladder hil --trace`), while `candump -L vcan0` records the bus: the
ECU ends ACTIVE with the Python ECU's counters, clean under ASan/UBSan, the move meets the
headline bounds and `ladder trace replay` of candump's log passes bit for bit. And the
protocol with the test as the plant: HELLO every 0.2 s and exit 3 without a plant; a cycle's
five frames then DONE; the report and exit 143 on SIGTERM, exit 3 after 10 s of silence.
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import can
import pytest

from can_io.codec import load_codec
from can_io.defaults import DEFAULT_ECU_OUTPUT_DELAY_US
from can_io.nodes.ecu import NODE as ECU_NODE
from can_io.nodes.frames import Frame
from can_io.nodes.sync import REPLY_ID, SYNC_ID, Reply, Sync, reply_frame, sync_frame
from tools import cli
from tools.hil import firmware
from tools.hil.child import LineProcess
from tools.hil.move import parse_move_line

pytestmark = pytest.mark.vcan
ROOT = Path(__file__).resolve().parents[2]
CODEC = load_codec()
#: the longest a process of the run may take (s): the emulated VM runs Python about 13 times slower
PROCESS_TIMEOUT_S = 900.0
#: both sides wait this long (s) for the other: the plant's Python starts in tens of seconds in the VM
CONNECT_TIMEOUT_S = 600.0
PEAK_BOUND_PERCENT, SWAY_BOUND_PERCENT = 35.0, 3.0  # headline bounds (README), % of uncontrolled
#: the ECU's lines of a report, the controller's name left out: its cycles and final state, its received frames
ECU_LINES = re.compile(r"^  ECU (?:\(.*\))?(: \d+ cycles, final state \w+|received: .*)$", re.MULTILINE)
#: the frames an ECU cycle sends: the DBC's messages of the ECU
TX_FRAMES_PER_CYCLE = sum(ECU_NODE in message.senders for message in CODEC)
LOCKSTEP_LINE = re.compile(r"^  ECU lock-step: (\d+) cycles to t = \S+ s, (\d+) frames received, (\d+) sent$",
                           re.MULTILINE)


def ladder(*argv: str) -> list[str]:
    return [sys.executable, "-m", "tools.cli", *argv]


def child_env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT))


def ended(process: LineProcess, timeout_s: float) -> tuple[int, list[str], str]:
    """Wait up to ``timeout_s`` for ``process`` to end: its exit code, the output lines not yet
    read and its error output; its pipes closed."""
    code = process.process.wait(timeout=timeout_s)
    lines = []
    while (line := process.read_line(10.0)) is not None:
        lines.append(line)
    assert process.process.stderr is not None
    errors = process.process.stderr.read()
    process.stop()
    return code, lines, errors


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
def sanitized_ecu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C ECU program under ASan/UBSan, built once for this module (strict flags)."""
    return firmware.cached_ecu_program(tmp_path_factory.mktemp("c-ecu"), "sanitized")


@pytest.fixture(scope="module")
def lockstep_run(vcan_channel: str, sanitized_ecu: Path, candump_log,
                 tmp_path_factory: pytest.TempPathFactory) -> LockstepRun:
    folder = tmp_path_factory.mktemp("c-ecu-lockstep")
    memory_trace, plant_trace = folder / "memory.log", folder / "plant.log"
    started = time.monotonic()
    with contextlib.redirect_stdout(io.StringIO()) as memory_report:
        assert cli.main(["hil", "--trace", str(memory_trace)]) == 0
    memory_s = time.monotonic() - started
    recording = candump_log(folder / "raw.log")
    ecu = LineProcess(ladder("ecu", "--firmware", str(sanitized_ecu), "-c", vcan_channel, "--connect-timeout",
                             str(CONNECT_TIMEOUT_S)), stderr=subprocess.PIPE, env=child_env())
    try:
        first = ecu.read_line(PROCESS_TIMEOUT_S)
        assert first is not None and first.startswith("ladder ecu: ready on socketcan "), first
        started = time.monotonic()
        plant = subprocess.run(ladder("plant", "-i", "socketcan", "-c", vcan_channel, "--trace", str(plant_trace),
                                      "--connect-timeout", str(CONNECT_TIMEOUT_S)),
                               capture_output=True, text=True, timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
        ecu_code, lines, ecu_errors = ended(ecu, PROCESS_TIMEOUT_S)
        run_s = time.monotonic() - started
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


def on_the_simulated_clock(log: Path, path: Path) -> Path:
    """candump's log ``log`` of a lock-step run written to ``path`` with every frame at its
    simulated time (from the log's first time stamp): the frames after a HilSync TIME t at t,
    those after a CYCLE t (the ECU's five and its DONE) at t + the ECU's output delay, as the
    plant's RemoteEcu hands them to its bus model. The wall clock of a lock-step run says how
    fast the machine was, not when the ECU latched; the replay checks freshness on the latter."""
    lines = log.read_text().splitlines()
    start_us = int(lines[0][1:].split(")")[0].replace(".", ""))  # candump -L: (seconds.microseconds)
    now_us, retimed = 0, []
    for line in lines:
        channel, frame = line.split(" ")[1:]
        frame_id, _, data = frame.partition("#")
        if len(frame_id) == 3 and int(frame_id, 16) == SYNC_ID and len(data) == 2 * 8:
            payload = bytes.fromhex(data)
            t_us = int.from_bytes(payload[2:8], "little")
            if payload[0] in (Sync.TIME, Sync.CYCLE):
                now_us = max(now_us, t_us + (DEFAULT_ECU_OUTPUT_DELAY_US if payload[0] == Sync.CYCLE else 0))
        stamp_us = start_us + now_us
        retimed.append(f"({stamp_us // 1_000_000}.{stamp_us % 1_000_000:06d}) {channel} {frame}\n")
    path.write_text("".join(retimed))
    return path


def test_candumps_log_replays_bit_for_bit(lockstep_run: LockstepRun, tmp_path: Path) -> None:
    """`ladder trace replay` of candump's recording, on the simulated clock its HilSync frames carry."""
    log = on_the_simulated_clock(lockstep_run.log, tmp_path / "simulated_clock.log")
    replay = subprocess.run(ladder("trace", "replay", str(log)), capture_output=True, text=True,
                            timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    print(f"\nreplay: {replay.stdout.strip()}")


# -- the protocol: the C ECU alone on vcan0, a test playing the plant ---------------------------------
def start_lockstep_ecu(program: Path, channel: str, connect_timeout_s: float) -> LineProcess:
    """The C ECU program in lock-step on ``channel``, once it has printed its ready line."""
    ecu = LineProcess([str(program), "--lockstep", "--connect-timeout", f"{connect_timeout_s:g}", "--channel", channel],
                      stderr=subprocess.PIPE)
    first = ecu.read_line(60.0)
    assert first is not None and first.startswith("ladder ecu: ready on socketcan "), first
    return ecu


def next_from_ecu(bus: can.BusABC, timeout_s: float = 30.0) -> can.Message:
    message = bus.recv(timeout_s)
    assert message is not None, f"the C ECU sent nothing within {timeout_s:g} s"
    return message


def test_without_a_plant_the_c_ecu_says_hello_then_gives_up(vcan_channel: str, sanitized_ecu: Path) -> None:
    """HELLO every 0.2 s, then after --connect-timeout one line and exit 3, clean under ASan."""
    with can.Bus(interface="socketcan", channel=vcan_channel) as plant:
        ecu = start_lockstep_ecu(sanitized_ecu, vcan_channel, 2.0)
        hellos = []
        while ecu.process.poll() is None and (message := plant.recv(0.5)) is not None:
            hellos.append(message)
        code, _, errors = ended(ecu, 30.0)
    assert code == 3 and errors.startswith("ladder_ecu: no lock-step plant started within 2 s: start `ladder plant")
    assert len(errors.strip().splitlines()) == 1
    hello = reply_frame(Reply.HELLO)
    assert 5 <= len(hellos) <= 15, len(hellos)  # 2 s at one HELLO every 0.2 s
    assert all((m.arbitration_id, bytes(m.data)) == (hello.frame_id, hello.data) for m in hellos)


@pytest.mark.parametrize("end", ["SIGTERM", "silence"])
def test_a_started_run_ends_on_a_signal_or_a_silent_plant(end: str, vcan_channel: str, sanitized_ecu: Path) -> None:
    """START, then cycle 0 at t = 20 ms after a frame announced at t = 10 ms: the five ECU frames
    then DONE (cycle 0, 5 sent, complete); then SIGTERM: the lock-step report, exit 143; or
    nothing for 10 s: one line, exit 3."""
    gyro = CODEC["TipGyro"]
    with can.Bus(interface="socketcan", channel=vcan_channel) as plant:
        ecu = start_lockstep_ecu(sanitized_ecu, vcan_channel, 60.0)
        assert next_from_ecu(plant).arbitration_id == REPLY_ID  # a HELLO
        for frame in (sync_frame(Sync.START), sync_frame(Sync.TIME, 10_000),
                      Frame(gyro.frame_id, gyro.encode_dict({"Gyro_PitchRate": 0}, 0)), sync_frame(Sync.CYCLE, 20_000, 1)):
            plant.send(can.Message(arbitration_id=frame.frame_id, data=frame.data, is_extended_id=False))
        while (message := next_from_ecu(plant)).arbitration_id == REPLY_ID and message.data[0] == Reply.HELLO:
            pass
        cycle = [message] + [next_from_ecu(plant) for _ in range(TX_FRAMES_PER_CYCLE)]
        start = time.monotonic()
        if end == "SIGTERM":
            ecu.process.send_signal(signal.SIGTERM)
        code, report, errors = ended(ecu, 60.0)
        waited_s = time.monotonic() - start
    ecu_ids = [message.frame_id for message in CODEC if ECU_NODE in message.senders]
    assert [m.arbitration_id for m in cycle] == [*ecu_ids, REPLY_ID]
    assert bytes(cycle[-1].data) == reply_frame(Reply.DONE, 0, TX_FRAMES_PER_CYCLE, True).data
    if end == "SIGTERM":
        assert code == 143, errors
        assert errors == "ladder ecu: interrupted by SIGTERM: no trace, report of the first 0.02 s\n"
        assert report[:2] == [f"ladder ecu: lock-step over socketcan {vcan_channel}",
                              f"  ECU lock-step: 1 cycles to t = 0.02 s, 1 frames received, {TX_FRAMES_PER_CYCLE} sent"]
        assert ECU_LINES.findall("\n".join(report))[1].startswith("received: accepted 1, "), report
    else:
        assert code == 3 and report == [] and 9.0 <= waited_s <= 30.0, (code, waited_s)
        assert errors.startswith("ladder_ecu: the plant sent nothing for 10 s (t = 20000 us, cycle 1)")
        assert len(errors.strip().splitlines()) == 1
