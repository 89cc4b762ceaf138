"""`ladder ecu --firmware PATH` and the C ECU program (firmware_ref/c/ecu) without a bus:
the refusals of what a firmware process cannot honour, the options it is given, signals
forwarded and exit codes passed through, the program's strict builds, its bad usage (exit
2) and a bus it cannot open (exit 3), each a one-line error. On a bus: tests/vcan."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tools import cli
from tools.hil import firmware
from tools.vectors.targets import STRICT_C99

ROOT = Path(__file__).resolve().parents[3]
#: a stand-in firmware: prints its command line, then runs until SIGTERM, which it reports
STAND_IN = """#!/bin/sh
echo "argv: $*"
trap 'echo "stand-in: got SIGTERM"; exit 143' TERM
echo "stand-in: ready"
while :; do sleep 0.05; done
"""


@pytest.fixture(scope="module")
def ecu_program(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Both builds of the C ECU program (release and sanitized), once for this module."""
    cache = tmp_path_factory.mktemp("c-ecu")
    return {build: firmware.cached_ecu_program(cache, build) for build in firmware.BUILD_FLAGS}


def _script(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "firmware.sh"
    path.write_text(text)
    path.chmod(0o755)
    return path


def _ladder(*argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "tools.cli", *argv], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize(("extra", "message"), [
    (["-i", "udp_multicast"], "-i udp_multicast: --firmware runs on socketcan only"),
    (["--trace", "run.log"], "--trace cannot be used with --firmware: the firmware writes no trace; record the bus "
                             "with `candump -L vcan0`"),
    (["--params", "{params}"], "--params cannot be used with --firmware: the firmware runs the tables it was built"),
    (["--controller", "c"], "--controller cannot be used with --firmware: the firmware runs its own cycle"),
])
def test_what_a_firmware_process_cannot_honour_is_refused(extra: list[str], message: str, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    path, params = _script(tmp_path, STAND_IN), tmp_path / "plant.toml"
    params.write_text("")
    argv = ["ecu", "--firmware", str(path), *(word.format(params=params) for word in extra)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("kind", ["missing", "not executable", "a folder"])
def test_a_path_that_is_not_an_executable_file_is_refused(kind: str, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    path = {"missing": tmp_path / "nothing", "not executable": tmp_path / "plain", "a folder": tmp_path}[kind]
    if kind == "not executable":
        path.write_text(STAND_IN)
    assert cli.main(["ecu", "--firmware", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"--firmware {path}: not an executable file" in err and firmware.BUILD_HINT in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(("run", "expected"), [
    ([], "--lockstep --connect-timeout 7.5 "),  # as `ladder ecu`: lock-step by default
    (["--realtime"], ""),
])
def test_the_firmware_gets_the_options_and_a_forwarded_sigterm(run: list[str], expected: str, tmp_path: Path) -> None:
    process = _ladder("ecu", "--firmware", str(_script(tmp_path, STAND_IN)), *run, "-c", "vcan3", "--duration", "5",
                      "--connect-timeout", "7.5", "--rt-priority", "0", "--mode", "feedforward", "--observer", "paper")
    assert process.stdout is not None
    assert process.stdout.readline().strip() == (f"argv: {expected}--channel vcan3 --duration 5.0 --rt-priority 0 "
                                                 "--law feedforward --observer paper")
    assert process.stdout.readline().strip() == "stand-in: ready"
    process.send_signal(signal.SIGTERM)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 143, stderr
    assert "stand-in: got SIGTERM" in stdout


@pytest.mark.parametrize(("body", "code"), [("exit 7", 7), ("kill -KILL $$", 128 + signal.SIGKILL)])
def test_the_firmwares_exit_code_is_the_verbs(body: str, code: int, tmp_path: Path) -> None:
    process = _ladder("ecu", "--firmware", str(_script(tmp_path, f"#!/bin/sh\n{body}\n")))
    process.communicate(timeout=60)
    assert process.returncode == code


def test_the_program_builds_with_the_strict_flags(ecu_program: dict[str, Path]) -> None:
    assert {"-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"} <= set(STRICT_C99)
    assert "-fsanitize=undefined,address" in firmware.BUILD_FLAGS["sanitized"]
    for path in ecu_program.values():
        assert path.is_file() and os.access(path, os.X_OK)


@pytest.mark.parametrize("build", list(firmware.BUILD_FLAGS))
@pytest.mark.parametrize(("argv", "message"), [
    (["--law", "fast"], "ladder_ecu: --law: off, feedforward or full, got 'fast'; usage: ladder_ecu"),
    (["--duration", "-1"], "ladder_ecu: --duration: seconds, more than 0 and at most 86400, got '-1'"),
    (["--rt-priority", "100"], "ladder_ecu: --rt-priority: a whole number 0..99, got '100'"),
    (["--channel", "a_name_too_long_for_linux"], "ladder_ecu: --channel: an interface name of 1 to 15 characters"),
    (["--observer"], "ladder_ecu: missing value or unknown option '--observer'"),
    (["--speed", "2"], "ladder_ecu: unknown option '--speed'"),
    (["--lockstep", "--connect-timeout", "0"], "ladder_ecu: --connect-timeout: seconds, more than 0 and at most"),
])
def test_the_programs_bad_usage_is_one_line_and_exit_2(argv: list[str], message: str, build: str,
                                                       ecu_program: dict[str, Path]) -> None:
    done = subprocess.run([str(ecu_program[build]), *argv], capture_output=True, text=True, timeout=30, check=False)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith(message) and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("run", [[], ["--lockstep"]])
@pytest.mark.parametrize("build", list(firmware.BUILD_FLAGS))
def test_a_bus_the_program_cannot_open_is_one_line_and_exit_3(build: str, run: list[str],
                                                              ecu_program: dict[str, Path]) -> None:
    """This machine's kernel has no AF_CAN (socket() fails); one that has it has no ladder_nocan0
    (no such interface): either way the environment is at fault, exit 3, and the sanitized
    build reports nothing else, in real time as in lock-step."""
    done = subprocess.run([str(ecu_program[build]), *run, "--channel", "ladder_nocan0", "--duration", "1"],
                          capture_output=True, text=True, timeout=30, check=False)
    assert done.returncode == 3 and done.stdout == ""
    assert done.stderr.startswith("ladder_ecu: cannot open socketcan channel 'ladder_nocan0': ")
    assert len(done.stderr.strip().splitlines()) == 1


def test_ladder_ecu_firmware_passes_the_programs_exit_3_through(ecu_program: dict[str, Path],
                                                                 capfd: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["ecu", "--firmware", str(ecu_program["release"]), "-c", "ladder_nocan0"]) == 3
    assert "cannot open socketcan channel 'ladder_nocan0'" in capfd.readouterr().err
