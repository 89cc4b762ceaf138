"""The harness line protocol end to end: the gcc-built C example (plain and sanitized)
and the Python reference harness against the vectors, the C cycle against the Python one
on random streams, and every way a harness can fail, each reported as such."""
from __future__ import annotations

import io
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vectors_support import double_command
from tools.vectors import Case, Executable, ImplementationError, verify
from tools.vectors.harness import serve
from tools.vectors.iir import SPEC, IirLowpass
from tools.vectors.protocol import run_case
from tools.vectors.targets import Target, build_c_harness

PYTHON_HARNESS = [sys.executable, "-m", "tools.vectors.harness", "iir_lowpass"]


def test_c_harness_passes_every_case(c_harness: Path, iir_vectors: list[Path]) -> None:
    with Executable([str(c_harness)], timeout_s=10) as harness:
        report = verify(iir_vectors, harness)
    assert report.passed, report.text()
    assert len(report.results) == 6


def test_python_harness_passes_every_case(iir_vectors: list[Path]) -> None:
    with Executable(PYTHON_HARNESS, timeout_s=20) as harness:
        report = verify(iir_vectors, harness)
    assert report.passed, report.text()


def test_comment_lines_from_a_harness_are_ignored(iir_vectors: list[Path]) -> None:
    with Executable(double_command("commented"), timeout_s=20) as harness:
        assert verify(iir_vectors[:2], harness).passed


def test_divergence_over_the_protocol(iir_vectors: list[Path]) -> None:
    with Executable(double_command("ties_to_even"), timeout_s=20, name="ties") as harness:
        report = verify(iir_vectors, harness)
    divergence = {r.case: r for r in report.results}["ties"].divergence
    assert divergence is not None
    assert (divergence.cycle, divergence.signal, divergence.expected_hex,
            divergence.actual_hex, divergence.lsb_difference) \
        == (2, "state", "00000001", "00000000", -1)
    assert report.implementation == "ties"


@st.composite
def iir_cases(draw: st.DrawFn) -> Case:
    return Case("random", "", {"alpha": draw(st.integers(0, 32767)),
                               "initial": draw(st.integers(-(1 << 23), (1 << 23) - 1))},
                [(x,) for x in draw(st.lists(st.integers(-32768, 32767), max_size=40))])


@pytest.fixture(scope="module")
def c_session(iir: Target, c_build):
    executable = c_build(iir.c_harness)
    with Executable([str(executable)], timeout_s=10) as harness:
        yield harness


@settings(max_examples=150, deadline=None, derandomize=True)
@given(case=iir_cases())
def test_c_cycle_is_the_twin_of_the_python_cycle(c_session: Executable, case: Case) -> None:
    assert run_case(c_session, SPEC, case) == run_case(IirLowpass(), SPEC, case)


# --- harnesses that fail ---------------------------------------------------------

def script(tmp_path: Path, body: str) -> list[str]:
    """A Python harness script in ``tmp_path``: ``lines`` iterates over stdin,
    ``answer(text)`` writes and flushes a line."""
    path = tmp_path / "harness.py"
    path.write_text("import os, signal, sys, time\n"
                    "def answer(text):\n    sys.stdout.write(text + '\\n')\n"
                    "    sys.stdout.flush()\n"
                    "lines = iter(sys.stdin.readline, '')\n" + body)
    return [sys.executable, str(path)]


FAILURES = {
    "crash": ("next(lines); answer('READY'); next(lines)\n"
              "sys.stderr.write('boom: bad pointer\\n'); sys.exit(3)",
              r"harness '.*' exited before answering cycle 0 of case 'step_1hz'; exit status "
              r"3; its stderr ends with:\nboom: bad pointer"),
    "signal": ("next(lines); answer('READY'); next(lines); os.kill(os.getpid(), signal.SIGSEGV)",
               r"exited before answering cycle 0 of case 'step_1hz'; exit status -11 "
               r"\(SIGSEGV\)"),
    "bad field": ("next(lines); answer('READY'); next(lines); answer('12345 00000000 00000000')",
                  r"protocol error: answer '12345 00000000 00000000' to cycle 0 of case "
                  r"'step_1hz': column 'y': field '12345' has 5 hex digits, expected 4"),
    "few fields": ("next(lines); answer('READY'); next(lines); answer('0000')",
                   r"protocol error: answer '0000' to cycle 0 of case 'step_1hz': 1 fields, "
                   r"expected 3 \(y state saturations\)"),
    "no READY": ("next(lines); answer('OK')",
                 r"protocol error: answered 'OK' to RESET of case 'step_1hz', expected "
                 r"'READY'"),
    "ERROR": ("next(lines); answer('READY'); next(lines); answer('ERROR line 2: no room')",
              r"reported an error at cycle 0 of case 'step_1hz': line 2: no room"),
    "bad exit": ("for line in lines:\n"
                 "    answer('READY' if line.startswith('RESET') else 'DONE' if line == 'END\\n'"
                 " else '0000 00000000 00000000')\nsys.exit(1)",
                 r"failed after the last case; exit status 1"),
    "silent at exit": ("for line in lines:\n"
                       "    answer('READY' if line.startswith('RESET') else 'DONE' if "
                       "line == 'END\\n' else '0000 00000000 00000000')\ntime.sleep(30)",
                       r"did not exit after the end of its input"),
}


@pytest.mark.parametrize("kind", sorted(FAILURES))
def test_failing_harness_is_reported(kind: str, tmp_path: Path, iir_vectors: list[Path]) -> None:
    body, message = FAILURES[kind]
    with pytest.raises(ImplementationError, match=message):
        with Executable(script(tmp_path, body), timeout_s=1.0) as harness:
            verify(iir_vectors[:1], harness)


def test_hung_harness_times_out_and_is_ended(tmp_path: Path, iir_vectors: list[Path]) -> None:
    pid_file = tmp_path / "pid"
    command = script(tmp_path, f"open({str(pid_file)!r}, 'w').write(str(os.getpid()))\n"
                               "time.sleep(30)")
    started = time.monotonic()
    with pytest.raises(ImplementationError, match=r"timeout: no answer to RESET of case "
                                                  r"'step_1hz' within 1 s"):
        with Executable(command, timeout_s=1.0) as harness:
            verify(iir_vectors[:1], harness)
    assert time.monotonic() - started < 5
    with pytest.raises(ProcessLookupError):  # killed and reaped, not left behind
        os.kill(int(pid_file.read_text()), 0)


def test_missing_and_non_executable_harness(tmp_path: Path) -> None:
    with pytest.raises(ImplementationError, match=r"cannot start harness "
                                                  r"'/nonexistent/harness': not found"):
        Executable(["/nonexistent/harness"]).__enter__()
    plain = tmp_path / "harness"
    plain.write_text("#!/bin/sh\n")
    plain.chmod(stat.S_IRUSR | stat.S_IWUSR)
    with pytest.raises(ImplementationError, match=r"not executable \(chmod \+x\?\)"):
        Executable([str(plain)]).__enter__()


def test_missing_gcc_is_reported(iir: Target, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ImplementationError, match="gcc not found on PATH"):
        build_c_harness(iir.c_harness, tmp_path)


def test_compile_errors_are_reported(tmp_path: Path) -> None:
    source = tmp_path / "broken.c"
    source.write_text("int main(void) { return x; }\n")
    with pytest.raises(ImplementationError,
                       match=r"(?s)gcc failed on .*broken\.c \(exit status 1\):\n.*undeclared"):
        build_c_harness(source, tmp_path)


# --- the harnesses refuse bad requests -------------------------------------------

BAD_REQUESTS = {
    "cycle before RESET": ("0000\n", "before RESET"),
    "missing parameter": ("RESET c alpha=1\n", "initial"),
    "unknown parameter": ("RESET c alpha=1 initial=0 gain=2\n", "gain"),
    "not decimal": ("RESET c alpha=0x10 initial=0\n", "alpha"),
    "bad field": ("RESET c alpha=1 initial=0\n00G0\n", "'x'"),
    "extra field": ("RESET c alpha=1 initial=0\n0000 0000\n", "fields"),
}


@pytest.mark.parametrize("kind", sorted(BAD_REQUESTS))
def test_python_harness_refuses_bad_requests(kind: str) -> None:
    requests, fragment = BAD_REQUESTS[kind]
    answers = io.StringIO()
    assert serve(IirLowpass(), SPEC, io.StringIO(requests), answers) == 2
    last = answers.getvalue().splitlines()[-1]
    assert last.startswith(f"ERROR line {requests.count(chr(10))}: ") and fragment in last


def test_python_harness_refuses_out_of_range_input() -> None:
    answers = io.StringIO()
    assert serve(IirLowpass(), SPEC, io.StringIO("RESET c alpha=40000 initial=0\n"),
                 answers) == 2
    assert "parameter column 'alpha': value 40000 is outside" in answers.getvalue()


@pytest.mark.parametrize("kind", sorted(BAD_REQUESTS))
def test_c_harness_refuses_bad_requests(kind: str, c_harness: Path) -> None:
    requests, fragment = BAD_REQUESTS[kind]
    result = subprocess.run([str(c_harness)], input=requests, capture_output=True, text=True,
                            timeout=10, check=False)
    assert result.returncode == 2
    last = result.stdout.splitlines()[-1]
    assert last.startswith(f"ERROR line {requests.count(chr(10))}: ") and fragment in last


def test_c_harness_answers_a_session(c_harness: Path) -> None:
    """Two cases in one process, CR LF tolerated, EOF ends it with status 0."""
    requests = ("RESET a alpha=16384 initial=3\n0000\n0000\n0000\nEND\n"
                "RESET b initial=-3 alpha=16384\r\n0000\r\nEND\n")
    result = subprocess.run([str(c_harness)], input=requests, capture_output=True, text=True,
                            timeout=10, check=False)
    assert (result.returncode, result.stderr) == (0, "")
    assert result.stdout.splitlines() == [
        "READY", "0000 00000002 00000000", "0000 00000001 00000000", "0000 00000001 00000000",
        "DONE", "READY", "0000 FFFFFFFF 00000000", "DONE"]


def test_python_harness_reports_implementation_failures() -> None:
    class Exploding(IirLowpass):
        def step(self, inputs: tuple[int, ...]) -> tuple[int, int, int]:
            raise OverflowError("int64 accumulator overflow")

    answers = io.StringIO()
    assert serve(Exploding(), SPEC, io.StringIO("RESET c alpha=1 initial=0\n0000\n"),
                 answers) == 2
    assert answers.getvalue() == ("READY\nERROR line 2: OverflowError: int64 accumulator "
                                  "overflow\n")
