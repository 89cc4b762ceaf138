"""Stopping a run by SIGINT or SIGTERM (tools/interrupt.py): the verbs run as processes,
get the signal mid-run, and must exit 130 / 143 with their report so far, a trace that
python-can's readers parse to its last frame, no temporary file left, no orphan child."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from can_io.files import PARTIAL_SUFFIX

ROOT = Path(__file__).resolve().parents[3]
KEPT = re.compile(r"interrupted by (SIG\w+): kept trace (\S+) \((\d+) frames\), report of the first ([\d.]+) s")


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)


def _wait_for_file(folder: Path, pattern: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not list(folder.glob(pattern)):
        assert time.monotonic() < deadline, f"no {pattern} in {folder} after {timeout_s} s"
        time.sleep(0.05)


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not: its parent has not reaped it yet)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _stop(process: subprocess.Popen[str], signum: int) -> tuple[str, str]:
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 128 + signum, (process.returncode, stdout, stderr)
    assert "Traceback" not in stderr
    return stdout, stderr


def _check_trace(folder: Path, trace: Path, stderr: str, signum: int) -> int:
    """The kept trace parses completely and holds the frames the line names; nothing else is left."""
    (kept,) = KEPT.findall(stderr)
    assert kept[0] == signal.Signals(signum).name and Path(kept[1]) == trace
    frames = int(kept[2])
    assert frames > 0 and float(kept[3]) > 0
    with can.LogReader(trace) as reader:  # the reader of the file's format
        messages = list(reader)
    assert len(messages) == frames and all(message.dlc == len(message.data) for message in messages)
    assert sorted(path.name for path in folder.iterdir()) == [trace.name]  # no .partial, no temporary
    return frames


@pytest.mark.parametrize(("signum", "suffix"), [(signal.SIGTERM, ".blf"), (signal.SIGINT, ".asc")])
def test_realtime_hil_in_one_process_keeps_its_trace_and_report(tmp_path: Path, signum: int, suffix: str) -> None:
    trace = tmp_path / f"rt{suffix}"
    process = _start(["hil", "--realtime", "--duration", "30", "--rt-priority", "0", "--trace", str(trace)], tmp_path)
    _wait_for_file(tmp_path, "*" + PARTIAL_SUFFIX)
    time.sleep(1.5)
    stdout, stderr = _stop(process, signum)
    assert "ecu: " in stdout and "plant: " in stdout and "activations" in stdout  # the jitter report so far
    assert f"trace: {trace}" in stdout
    _check_trace(tmp_path, trace, stderr, signum)


def test_lockstep_hil_stops_at_a_simulated_second_with_its_bus_figures(tmp_path: Path) -> None:
    trace = tmp_path / "ls.log"
    process = _start(["hil", "--duration", "3600", "--trace", str(trace)], tmp_path)
    _wait_for_file(tmp_path, "*" + PARTIAL_SUFFIX)
    time.sleep(1.5)
    stdout, stderr = _stop(process, signal.SIGTERM)
    figures = re.search(r"bus: (\d+) frames in (\d+) s simulated", stdout)
    assert figures is not None and 0 < int(figures[2]) < 3600
    # the trace holds what the bus figures count: every frame up to the stop
    assert _check_trace(tmp_path, trace, stderr, signal.SIGTERM) == int(figures[1])


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_realtime_hil_in_two_processes_stops_the_ecu_process_too(tmp_path: Path, signum: int, udp_port: int) -> None:
    trace = tmp_path / "two.log"
    port = udp_port
    process = _start(["hil", "-i", "udp_multicast", "--bus-kwargs", f"port={port}", "--realtime", "--duration", "30",
                      "--rt-priority", "0", "--trace", str(trace)], tmp_path)
    _wait_for_file(tmp_path, "*" + PARTIAL_SUFFIX)
    time.sleep(1.5)
    children = _children(process.pid)
    assert children, "the ECU process is not running"
    stdout, stderr = _stop(process, signum)
    assert "ecu: " in stdout and "plant: " in stdout  # the plant's report and the ECU process's
    assert "ladder ecu: interrupted by SIGTERM" in stderr  # the parent forwarded the stop
    _check_trace(tmp_path, trace, stderr, signum)
    assert not any(_alive(pid) for pid in children)


def test_the_ecu_process_ends_when_its_parent_is_killed(tmp_path: Path, udp_port: int) -> None:
    port = udp_port
    process = _start(["hil", "-i", "udp_multicast", "--bus-kwargs", f"port={port}", "--realtime", "--duration", "60",
                      "--rt-priority", "0"], tmp_path)
    deadline = time.monotonic() + 30
    while not (children := _children(process.pid)):
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.05)
    time.sleep(1.0)
    process.kill()
    process.communicate(timeout=10)
    deadline = time.monotonic() + 5
    while any(_alive(pid) for pid in children):
        assert time.monotonic() < deadline, "the ECU process outlived its killed parent"
        time.sleep(0.05)


def test_realtime_ecu_alone_keeps_its_trace(tmp_path: Path) -> None:
    trace = tmp_path / "ecu.log"
    process = _start(["ecu", "--realtime", "--duration", "30", "--rt-priority", "0", "--trace", str(trace)], tmp_path)
    assert process.stdout is not None and process.stdout.readline().startswith("ladder ecu: ready")
    time.sleep(1.0)
    stdout, stderr = _stop(process, signal.SIGINT)
    assert "ecu: " in stdout and "activations" in stdout and "ECU received" in stdout
    _check_trace(tmp_path, trace, stderr, signal.SIGINT)  # the ECU's own frames, as the tap heard them


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_interrupted_run_leaves_no_folder(tmp_path: Path, signum: int) -> None:
    process = _start(["run", "--out", "result", "--no-plots"], tmp_path)
    _wait_for_file(tmp_path, ".*")  # it started its work: the hidden staging folder is there
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 128 + signum and "Traceback" not in stderr
    assert f"ladder run: interrupted by {signal.Signals(signum).name}" in stderr
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its hidden staging folder
