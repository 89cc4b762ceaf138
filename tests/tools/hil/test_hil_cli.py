"""`ladder hil`, `ladder ecu`, `ladder plant`: runs, traces, and clear one-line errors."""
from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from tools import cli
from progress_support import Terminal

from tools.hil import output


def ladder(*argv: str, timeout_s: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tools.cli", *argv], capture_output=True, text=True,
                          timeout=timeout_s, check=False)


def frames_reported(output: str) -> int:
    return int(re.search(r"bus: (\d+) frames", output).group(1))


def test_hil_lockstep_run_with_trace(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = tmp_path / "out" / "run.blf"  # the folder is created, as the README's example needs
    assert cli.main(["hil", "--duration", "1", "--jitter-us", "50", "-c", "cli-test", "--trace", str(trace)]) == 0
    out = capsys.readouterr().out
    assert "lock-step over virtual (one process)" in out and "FixedCycle): 100 cycles" in out
    assert len(list(can.LogReader(trace))) == frames_reported(out) == 910  # frames a second (docs/can.md)


def test_hil_across_two_processes_over_udp_multicast(udp_port: int, tmp_path: Path) -> None:
    trace = tmp_path / "two.log"
    done = ladder("hil", "-i", "udp_multicast", "--bus-kwargs", f"port={udp_port}", "--duration", "1",
                  "--trace", str(trace))
    assert done.returncode == 0, done.stderr
    assert "lock-step over udp_multicast (two processes)" in done.stdout
    assert "ladder ecu: lock-step over udp_multicast" in done.stdout and "100 cycles" in done.stdout
    assert len(trace.read_text().splitlines()) == frames_reported(done.stdout)


def test_hil_real_time_prints_the_jitter_report(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["hil", "--realtime", "--duration", "1", "-c", "cli-realtime"]) == 0
    out = capsys.readouterr().out
    assert "real time over virtual" in out
    assert re.search(r"ecu: 100 activations, start lateness median \d+ us, p99 \d+ us, max \d+ us; "
                     r"\d+ started 10 ms late or more, \d+ overruns", out)


@pytest.mark.parametrize(("argv", "code", "message"), [
    (["hil", "-i", "socketcan", "-c", "ladder_nocan0"], 3, "cannot open CAN bus: interface 'socketcan'"),
    (["hil", "--length", "99"], 2, "--length: length_m = 99.0 is out of range (must be in [12, 53.2])"),
    (["hil", "--jitter-us", "12000"], 2, "jitter 12000 us must be an integer in 0..9999"),
    (["hil", "--phase", "Gyro=1"], 2, "--phase 'Gyro=1': give MESSAGE=US"),
    (["hil", "--trace", "/proc/t.log"], 2, "is on a kernel file system"),
    (["hil", "--controller", "fixed", "-b", "5000"], 2, "bus model: bit rate 5000"),
    (["ecu", "-i", "udp_multicast", "--bus-kwargs", "port={port}", "--connect-timeout", "0.3"], 3,
     "no lock-step plant started within 0.3 s"),
    (["plant", "-i", "udp_multicast", "--bus-kwargs", "port={port}", "--connect-timeout", "0.3"], 3,
     "no lock-step ECU answered within 0.3 s"),
])
def test_mistakes_are_one_line_errors(argv: list[str], code: int, message: str, udp_port: int,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([word.format(port=udp_port) for word in argv]) == code
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_failure_is_printed_without_traceback() -> None:
    done = ladder("hil", "-i", "socketcan", "-c", "ladder_nocan0", timeout_s=60)
    assert done.returncode == 3 and "Traceback" not in done.stderr
    assert done.stderr.startswith("ladder hil: error: cannot open CAN bus")


def test_lockstep_progress_is_a_bar_of_simulated_seconds_on_a_terminal() -> None:
    terminal = Terminal()
    with output.lockstep_progress("hil", 60_000_000, quiet=False, file=terminal) as advance:
        assert advance is not None
        time.sleep(0.15)  # tqdm redraws at most every 0.1 s
        advance(12_000_000)
    assert re.search(r"ladder hil:  20%\|.*\| 12/60 s simulated \[", terminal.getvalue())
    with output.lockstep_progress("hil", 60_000_000, quiet=True, file=terminal) as advance:
        assert advance is None  # no callback: the run checks nothing each second for a bar


def test_realtime_progress_shows_the_status_so_far(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(output, "REALTIME_REFRESH_S", 0.01)
    terminal, calls = Terminal(), []

    def status() -> str:
        calls.append(1)
        return f"ECU cycle {len(calls)}"

    with output.realtime_progress("ecu", 1.0, status, quiet=False, file=terminal):
        deadline = time.monotonic() + 10.0
        while len(calls) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
    assert "ladder ecu:" in terminal.getvalue() and "ECU cycle 3" in terminal.getvalue()


def test_no_bar_when_stderr_is_not_a_terminal() -> None:
    done = ladder("hil", "--duration", "2")
    assert done.returncode == 0 and done.stderr == ""
    assert done.stdout.startswith("ladder hil: lock-step over virtual")
