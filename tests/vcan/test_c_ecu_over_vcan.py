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
from dataclasses import dataclass
from pathlib import Path

import can
import pytest

from can_io.codec import load_codec
from can_io.contract import INPUT_NAMES
from tools.core.nodes import make_plant_node
from tools.core.scenario import Scenario, end_us
from tools.hil import firmware
from tools.hil.child import LineProcess
from tools.hil.move import parse_move_line
from bus_edge_support import ControllerInjector
from can_io.mailbox import FD_FLAG

pytestmark = pytest.mark.vcan
ROOT = Path(__file__).resolve().parents[2]
CODEC = load_codec()
#: the ECU program of the paper's move ends this long (s) before the plant's run
ECU_END_S = 1.5
PROCESS_TIMEOUT_S = 600.0
#: headline bounds (README): peak and sway left after the reference stops, % of uncontrolled
PEAK_BOUND_PERCENT, SWAY_BOUND_PERCENT = 35.0, 3.0
SANITIZER_REPORT = re.compile(r"AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|runtime error")
SUMMARY_STATE = re.compile(r"^  ECU \((.*)\): (\d+) cycles, final state (\w+)$", re.MULTILINE)
JITTER = re.compile(r"^  ecu: \d+ activations, .*$", re.MULTILINE)
PLANT_JITTER = re.compile(r"^  plant: (\d+) activations, .*; (\d+) started 5 ms late or more.*$", re.MULTILINE)
#: the share of the plant's activations that may start 5 ms late or more in a real-time run
PLANT_LATE_SHARE = 0.01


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
@dataclass(frozen=True)
class MoveRun:
    """The paper's move, C ECU process and `ladder plant --realtime` on vcan0: their exit codes,
    outputs, candump's log and the time from the plant's first frame to the ECU's first (s)."""

    ecu_code: int
    ecu_summary: str
    ecu_errors: str
    plant: subprocess.CompletedProcess[str]
    log: Path
    joined_s: float


@pytest.fixture(scope="module")
def move_run(vcan_channel: str, sanitized_ecu: Path, candump_log, tmp_path_factory: pytest.TempPathFactory) -> MoveRun:
    """The plant starts first (its Python takes tens of seconds to start in the emulated VM);
    the ECU program starts on the plant's first frame, ready long before the lever moves (1 s
    into the run), and ends ECU_END_S before the plant (so its summary shows the state it ran
    in, not the stale inputs after the plant's end)."""
    folder = tmp_path_factory.mktemp("move")
    recording = candump_log(folder / "c_ecu_raw.log")
    inputs = [{"can_id": CODEC[name].frame_id, "can_mask": 0x7FF, "extended": False} for name in INPUT_NAMES]
    # the plant under the default scheduler: where it cannot keep real time (the VM) it must
    # not starve the ECU (SCHED_FIFO) nor this test, which starts the ECU
    command = ladder("plant", "-i", "socketcan", "-c", vcan_channel, "--realtime", "--rt-priority", "0")
    with can.Bus(interface="socketcan", channel=vcan_channel, can_filters=inputs) as watch:
        plant = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env())
        try:
            first = watch.recv(timeout=PROCESS_TIMEOUT_S)
            assert first is not None, "the plant sent no input frame"
            ecu = start_process([str(sanitized_ecu), "--channel", vcan_channel,
                                 "--duration", str(end_us(Scenario()) / 1e6 - ECU_END_S)])
            plant_out, plant_err = plant.communicate(timeout=PROCESS_TIMEOUT_S)
            code, summary, errors = finish(ecu)
        finally:
            plant.kill()
            plant.wait()
    log = recording.save(folder / "c_ecu.log")
    recording.stop()
    valve = CODEC["ValveCommand"].frame_id
    joined_s = next(m.timestamp for m in can.CanutilsLogReader(log) if m.arbitration_id == valve) - first.timestamp
    completed = subprocess.CompletedProcess(command, plant.returncode, plant_out, plant_err)
    print(f"\nC ECU: first ValveCommand {joined_s * 1000:.0f} ms after the plant's first frame\n{summary}\n"
          f"plant:\n{plant_out}")
    return MoveRun(code, summary, errors, completed, log, joined_s)


def test_the_c_ecu_process_runs_clean_under_asan_and_its_candump_log_replays_bit_for_bit(move_run: MoveRun) -> None:
    assert move_run.plant.returncode == 0, move_run.plant.stderr
    assert move_run.ecu_code == 0 and move_run.ecu_errors == "", move_run.ecu_errors  # no sanitizer report
    assert SUMMARY_STATE.search(move_run.ecu_summary) is not None, move_run.ecu_summary
    replay = subprocess.run(ladder("trace", "replay", str(move_run.log)), capture_output=True, text=True,
                            timeout=PROCESS_TIMEOUT_S, env=child_env(), check=False)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    print(f"\nreplay: {replay.stdout.strip()}")


def plant_kept_real_time(plant_report: str) -> str | None:
    """None when the plant's jitter line says it kept real time (at most PLANT_LATE_SHARE of
    its activations 5 ms late or more), else what it says."""
    found = PLANT_JITTER.search(plant_report)
    assert found is not None, plant_report
    activations, late = int(found.group(1)), int(found.group(2))
    return None if late <= PLANT_LATE_SHARE * activations else found.group(0).strip()


def test_the_c_ecu_process_ends_active_and_the_move_meets_the_headline_bounds(move_run: MoveRun) -> None:
    """Needs a plant that keeps real time: the Python plant needs about 15 % of a core natively,
    far more than the emulated VM's CPU gives (docs/vcan.md: measured there, 13 times too slow),
    so there this test skips with the plant's own jitter line; on a host with vcan it runs."""
    late = plant_kept_real_time(move_run.plant.stdout)
    if late is not None:
        pytest.skip(f"the plant did not keep real time here ({late}); the move needs a faster machine "
                    "than this emulated VM (a host with vcan: docs/vcan.md)")
    state = SUMMARY_STATE.search(move_run.ecu_summary)
    assert state is not None and state.group(3) == "ACTIVE", move_run.ecu_summary
    move = parse_move_line(move_run.plant.stdout)
    assert move is not None, move_run.plant.stdout
    assert move.peak_percent <= PEAK_BOUND_PERCENT and move.sway_percent <= SWAY_BOUND_PERCENT, move_run.plant.stdout


# -- bad frames ------------------------------------------------------------------------------------
#: the input stream: the plant alone with the ECU holding (deadman pressed, lever at rest)
BUS_EDGE_SCENARIO = Scenario(lever="hold", duration_s=11.0)
#: log times (s) of the bursts of bad frames, and from when the silenced input sends nothing
BURSTS_S, SILENCED_FROM_S, SILENCED = (4.0, 4.5, 5.0), 7.0, "TipGyro"
#: SocketCAN's can_id flags and can_io.mailbox's FD flag (receive keys)
CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_ERR_FLAG, CAN_EFF_MASK = 0x80000000, 0x40000000, 0x20000000, 0x1FFFFFFF
#: a DBC message that is no input and no ECU frame (the lock-step protocol's HilSync): ignored
IGNORED_ID = 0x6C0
#: the kinds the bursts carry, one frame of each per input message per burst
BAD_KINDS = ("error", "remote", "extended", "fd", "unknown_id", "ignored", "dlc", "crc", "counter_repeat")
ACTIVE, FAULT = 2, 3
#: after the played log, before the ECUs are stopped (s): a lagging ECU reads what is queued
#: (the Python ECU in the VM fell about 7 s behind the 11 s log)
CATCH_UP_S = 20.0


def candump_frame(key: int, data: bytes) -> str:
    """The candump -L frame of receive key ``key`` (can_io.mailbox.receive_key: SocketCAN's
    can_id flags, bit 32 CAN FD) carrying ``data``; an error frame padded to its 8 bytes."""
    identifier = key & CAN_EFF_MASK
    if key & CAN_ERR_FLAG:
        return f"{CAN_ERR_FLAG | identifier:08X}#{data.ljust(8, bytes(1)).hex()}".upper()
    if key & CAN_RTR_FLAG:
        return f"{identifier:03X}#R"
    if key & CAN_EFF_FLAG:
        return f"{identifier:08X}#{data.hex()}".upper()
    return f"{identifier:03X}{'##0' if key & FD_FLAG else '#'}{data.hex()}".upper()


def bad_frames(last: dict[int, bytes], t_us: int) -> list[str]:
    """One frame of every bad kind for every input message whose last frame on the bus is in
    ``last`` (id -> data), as the bus-edge tests make them (tests/bus_edge_support.py
    ControllerInjector: the next alive counter and a good CRC, so that taken as data it would
    change the latch), plus a DBC id that is no input. ``ignored`` there is ValveCommand, which
    a real-time ECU drops uncounted as its own frame; here it is HilSync."""
    injector = ControllerInjector(None, [])  # type: ignore[arg-type] - only its frames are used
    injector.last.update(last)
    names = {CODEC[name].frame_id: name for name in INPUT_NAMES}
    frames = [candump_frame(*injector.frame(kind, names[frame_id], False, t_us))
              for frame_id in last for kind in BAD_KINDS if kind != "ignored"]
    return frames + [candump_frame(IGNORED_ID, bytes(8))] * len(last)


def bus_edge_log(path: Path) -> Path:
    """The plant's input frames of BUS_EDGE_SCENARIO (its node alone, at their transmission
    times) as a candump -L log on can0, SILENCED's left out from SILENCED_FROM_S, with a burst
    of every bad kind for every input message after its last frame before each of BURSTS_S."""
    plant = make_plant_node(BUS_EDGE_SCENARIO)
    frames = []
    while (t_us := plant.next_activation()) < end_us(BUS_EDGE_SCENARIO):
        frames += plant.activate(t_us)
    frames.sort(key=lambda sent: sent[0])
    names = {CODEC[name].frame_id: name for name in INPUT_NAMES}
    last: dict[int, bytes] = {}
    bursts = list(BURSTS_S)
    lines = []
    for t_us, frame in frames:
        while bursts and t_us >= bursts[0] * 1e6:
            lines += [f"({bursts[0]:.6f}) can0 {text}" for text in bad_frames(last, round(bursts[0] * 1e6))]
            bursts.pop(0)
        if names[frame.frame_id] == SILENCED and t_us >= SILENCED_FROM_S * 1e6:
            continue
        last[frame.frame_id] = frame.data
        lines.append(f"({t_us / 1e6:.6f}) can0 {frame.frame_id:03X}#{frame.data.hex().upper()}")
    path.write_text("".join(f"{line}\n" for line in lines))
    return path


def ecu_status_streams(log: Path) -> list[tuple[list[int], list[tuple[int, frozenset[str]]]]]:
    """(cycle numbers, (state, fault bits set)) of the EcuStatus frames of candump's ``log``, one
    pair an ECU: two ECUs on one bus send the same id, told apart by their cycle numbers
    (Status_EcuCycle): an ECU's first frame has cycle 0, every other frame continues the stream
    whose last cycle it follows most closely (a lagging recorder may have lost frames; the
    ECUs started seconds apart, so their numbers never meet)."""
    status = CODEC["EcuStatus"]
    streams: list[tuple[list[int], list[tuple[int, frozenset[str]]]]] = []
    for message in can.CanutilsLogReader(log):
        if message.arbitration_id != status.frame_id or message.is_extended_id:
            continue
        values = dict(zip(status.signal_names, status.decode(bytes(message.data))[2]))
        faults = frozenset(name for name, value in values.items() if name.startswith("Status_Fault") and value)
        cycle = values["Status_EcuCycle"]
        if cycle == 0 or not streams:
            streams.append(([], []))
        stream = min(streams, key=lambda found: (cycle - found[0][-1]) % 65536 if found[0] else 0)
        stream[0].append(cycle)
        stream[1].append((values["Status_State"], faults))
    return streams


def settled(recording, quiet_s: float = 1.0, timeout_s: float = 60.0):
    """``recording`` (a CandumpLog) once its file has not grown for ``quiet_s``: a candump that
    lagged behind (the ECUs' SCHED_FIFO loops in a 1-CPU VM) writes its backlog first."""
    deadline, count = time.monotonic() + timeout_s, -1
    while count != (count := len(recording.lines())) and time.monotonic() < deadline:
        time.sleep(quiet_s)
    return recording


@pytest.fixture
def large_receive_queues() -> Iterator[None]:
    """Sockets opened meanwhile get a receive queue of 8 MB (net.core.rmem_default, restored
    after): the Python ECU's socket holds seconds of frames while its Python lags in the
    emulated VM, so it counts every frame the C ECU counts. Where it cannot be changed (not
    root), nothing changes."""
    setting = Path("/proc/sys/net/core/rmem_default")
    before = setting.read_text()
    try:
        setting.write_text(str(8 << 20))
    except OSError:
        yield
        return
    try:
        yield
    finally:
        setting.write_text(before)


def test_bad_frames_give_the_same_counters_and_faults_in_the_c_and_the_python_ecu(
        vcan_channel: str, sanitized_ecu: Path, can_utils, candump_log, large_receive_queues, tmp_path: Path) -> None:
    played = bus_edge_log(tmp_path / "bus_edge.log")
    recording = candump_log(tmp_path / "bus_edge_raw.log")
    ecus = {"c": start_process([str(sanitized_ecu), "--channel", vcan_channel, "--duration", str(PROCESS_TIMEOUT_S)]),
            # the Python ECU under the default scheduler: where it lags (the VM) it must not starve candump
            "python": start_process(ladder("ecu", "-i", "socketcan", "-c", vcan_channel, "--fd", "--realtime",
                                           "--duration", str(PROCESS_TIMEOUT_S), "--rt-priority", "0"))}
    try:
        for process in ecus.values():
            wait_ready(process)
        # canplayer above both ECUs (SCHED_FIFO 20): its frames come on time, whoever lags
        can_utils.run("chrt", "-f", "20", "canplayer", "-I", str(played), f"{vcan_channel}=can0",
                      timeout_s=PROCESS_TIMEOUT_S)
        time.sleep(CATCH_UP_S)  # a lagging ECU (the Python one in the VM) reads the last frames
        for process in ecus.values():
            process.process.terminate()  # SIGTERM: each stops at its next cycle and reports
        results = {name: finish(process) for name, process in ecus.items()}
    finally:
        for process in ecus.values():
            process.stop()
    log = settled(recording).save(tmp_path / "bus_edge_candump.log")
    recording.stop()
    for name, (code, summary, errors) in results.items():
        assert code == 143 and not SANITIZER_REPORT.search(errors), f"{name} ECU: exit {code}\n{summary}\n{errors}"
    counts = {name: received_counts(summary) for name, (_, summary, _) in results.items()}
    # stale counts each ECU's latches before the first input frame: it started at its own time
    without_stale = {name: {kind: n for kind, n in found.items() if kind != "stale"} for name, found in counts.items()}
    assert without_stale["c"] == without_stale["python"], counts
    injected = len(BURSTS_S) * len(INPUT_NAMES)
    assert all(counts["c"][kind] == injected for kind in BAD_KINDS), counts["c"]
    states = {name: SUMMARY_STATE.search(summary).group(3) for name, (_, summary, _) in results.items()}
    assert states == {"c": "FAULT", "python": "FAULT"}, states
    # each ECU's EcuStatus frames: ACTIVE without faults through the bursts, then FAULT on the silenced input
    streams = ecu_status_streams(log)
    runs = [(cycles[0], cycles[-1], len(cycles)) for cycles, _ in streams]
    assert len(streams) == 2, f"EcuStatus streams (first cycle, last cycle, frames) in candump's log: {runs}"
    changes = [[(cycles[index], value) for index, value in enumerate(stream) if index == 0 or stream[index - 1] != value]
               for cycles, stream in streams]
    for changed in changes:
        values = [value for _, value in changed]
        assert (ACTIVE, frozenset()) in values, changes
        after_active = values[values.index((ACTIVE, frozenset())):]
        assert after_active[:2] == [(ACTIVE, frozenset()), (FAULT, frozenset({"Status_FaultGyroStale"}))], changes
    jitter = {name: JITTER.search(summary).group(0).strip() for name, (_, summary, _) in results.items()}
    print(f"\nbad frames: C ECU {counts['c']}\n  Python ECU {counts['python']}\n  EcuStatus streams {runs}\n"
          f"C ECU {jitter['c']}\nPython ECU {jitter['python']}")
