"""Bad input to every verb: exit 2, one line on stderr naming the option or file, no
traceback, nothing written, and no simulation started (each case is refused in ms)."""
from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tools.cli import main

SEED_RANGE = "is out of range: give a whole number in 0..9223372036854775807"
SECONDS_RANGE = "is out of range: give a finite number > 0 and <= 86400 s"
NOT_UTF8 = "latin.toml, line 2: not UTF-8 text (byte 0xe9); save the file as UTF-8"

#: (command line as typed after `ladder`, a fragment of the one error line); {name} is a file of
#: the `inputs` fixture
BAD_COMMAND_LINES: list[tuple[str, str]] = [
    # ladder run
    ("run --seed -1", f"argument --seed: -1 {SEED_RANGE}"),
    ("run --seed 1.5", "argument --seed: '1.5' is not a whole number"),
    ("run --params {latin}", NOT_UTF8),
    ("run --scenario {latin}", NOT_UTF8),
    ("run --scenario {uses_latin}", NOT_UTF8),
    ("run --scenario {folder}", "argument --scenario: {folder}: is a folder, not a file"),
    ("run --scenario {absent}", "argument --scenario: {absent}: no such file; check the path"),
    ("run --params {empty}", "empty.toml: missing required key"),
    ("run --scenario {syntax}", "syntax.toml: TOML syntax error"),
    ("run --scenario {typo}", "typo.toml: unknown key lenght_m"),
    ("run --scenario {uses_folder}", "uses_folder.toml: params = 'folder' ({folder}): is a folder"),
    ("run --length nan", "--length: length_m = nan is not a finite number"),
    ("run --length 60", "--length: length_m = 60.0 is out of range (must be in [12, 53.2])"),
    ("run --payload 1e309", "--payload: payload_kg = inf is not a finite number"),
    ("run --profile fast", "argument --profile: invalid choice: 'fast'"),
    # ladder hil / plant / ecu
    ("hil --ecu-delay-us -100", "argument --ecu-delay-us: -100 is out of range: give a whole number in 0..9999 us"),
    ("hil --ecu-delay-us 10000", "argument --ecu-delay-us: 10000 is out of range"),
    ("hil --phase TipGyro=999999",
     "--phase TipGyro=999999: TipGyro: phase 999999 us must be an integer in 0..9999 (inside the message's 10000 us"),
    ("hil --phase LengthLoad=100000",
     "--phase LengthLoad=100000: LengthLoad: phase 100000 us must be an integer in 0..99999"),
    ("hil --phase TipGyro=-5", "--phase 'TipGyro=-5': give MESSAGE=US"),
    ("hil --duration -1", f"argument --duration: -1 {SECONDS_RANGE}"),
    ("hil --duration 0", f"argument --duration: 0 {SECONDS_RANGE}"),
    ("hil --duration 1e9", f"argument --duration: 1e9 {SECONDS_RANGE}"),
    ("hil --duration nan", "argument --duration: nan is not a finite number"),
    ("hil --duration inf", "argument --duration: inf is not a finite number"),
    ("hil --duration long", "argument --duration: 'long' is not a number"),
    ("hil --connect-timeout -1", f"argument --connect-timeout: -1 {SECONDS_RANGE}"),
    ("hil --seed -1", f"argument --seed: -1 {SEED_RANGE}"),
    (f"hil --seed {2**63}", f"argument --seed: {2**63} {SEED_RANGE}"),
    ("hil --jitter-us -1", "argument --jitter-us: -1 is out of range: give a whole number >= 0 us"),
    ("hil --jitter-us 10000", "--jitter-us 10000: HandLever: jitter 10000 us must be an integer in 0..9999"),
    ("hil --rt-priority 100", "argument --rt-priority: 100 is out of range: give a whole number in 0..99"),
    ("hil --params {latin}", NOT_UTF8),
    ("hil --params {folder}", "argument --params: {folder}: is a folder, not a file"),
    ("hil --scenario {latin}", NOT_UTF8),
    ("hil --scenario {seed_negative}",
     "seed_negative.toml: seed = -1 is out of range (must be in [0, 9223372036854775807])"),
    ("hil --start-angle 80", "--start-angle: start_angle_deg = 80.0 is out of range (must be in [-12, 75])"),
    ("hil -b 0", "argument -b/--bitrate: 0 is out of range: give a whole number >= 1 bit/s"),
    ("hil --profile wave", "argument --profile: invalid choice: 'wave'"),
    ("plant --phase HandLever=10000", "--phase HandLever=10000: HandLever: phase 10000 us"),
    ("plant --seed x", "argument --seed: 'x' is not a whole number"),
    ("ecu --duration -1", f"argument --duration: -1 {SECONDS_RANGE}"),
    ("ecu --connect-timeout 0", f"argument --connect-timeout: 0 {SECONDS_RANGE}"),
    ("ecu --rt-priority -1", "argument --rt-priority: -1 is out of range"),
    # ladder tables, bench, vectors
    ("tables generate --params {latin} --out {out}/design.py", NOT_UTF8),
    ("tables check --params {folder}", "argument --params: {folder}: is a folder, not a file"),
    ("bench nosuch", "argument NAME: invalid choice: 'nosuch'"),
    ("vectors generate --target iir_lowpass --implementation python --out {out} --seed -1",
     f"argument --seed: -1 {SEED_RANGE}"),
    ("vectors generate --target iir_lowpass --implementation python --out {out} --timeout inf",
     "argument --timeout: inf is not a finite number"),
    ("vectors verify {folder} --implementation python --timeout -3", f"argument --timeout: -3 {SECONDS_RANGE}"),
    # ladder trace
    ("trace report {folder}", "{folder}: is a directory, not a trace file"),
    ("trace report {absent} --out {out}", "{absent}: no such file"),
    ("trace report {absent} --bitrate 0", "argument --bitrate: 0 is out of range"),
    ("trace compare {absent} {folder}", "{absent}: no such file"),
    ("trace replay {folder}", "{folder}: is a directory, not a trace file"),
    ("trace monitor --refresh 1e308", f"argument --refresh: 1e308 {SECONDS_RANGE}"),
    ("trace monitor --duration -1", f"argument --duration: -1 {SECONDS_RANGE}"),
    ("trace monitor -b -500000", "argument -b/--bitrate: -500000 is out of range"),
    ("", "the following arguments are required: COMMAND"),
]


@pytest.fixture
def inputs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Bad input files in ``tmp_path/in``; the working directory is the empty
    ``tmp_path/cwd``; ``out`` is a path under it that must not come to exist."""
    folder = tmp_path / "in"
    (folder / "folder").mkdir(parents=True)
    files = {
        "latin.toml": b"# ok\n# L\xe9nge\n",  # latin-1, not UTF-8
        "empty.toml": b"",
        "syntax.toml": b"length_m =\n",
        "typo.toml": b"lenght_m = 40.0\n",
        "uses_latin.toml": b'params = "latin.toml"\n',
        "uses_folder.toml": b'params = "folder"\n',
        "seed_negative.toml": b"seed = -1\n",
    }
    for name, content in files.items():
        (folder / name).write_bytes(content)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    paths = {name.removesuffix(".toml"): str(folder / name) for name in files}
    return {**paths, "folder": str(folder / "folder"), "absent": str(folder / "absent.log"), "out": str(cwd / "out")}


def snapshot(root: Path) -> list[tuple[str, int]]:
    return sorted((str(path.relative_to(root)), path.stat().st_size) for path in root.rglob("*"))


@pytest.mark.parametrize(("command_line", "fragment"), BAD_COMMAND_LINES,
                         ids=[command_line for command_line, _ in BAD_COMMAND_LINES])
def test_bad_input_is_one_line_and_exit_2(command_line: str, fragment: str, inputs: dict[str, str], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    before = snapshot(tmp_path)
    try:
        code = main([word.format(**inputs) for word in shlex.split(command_line)])
    except SystemExit as usage_error:  # argparse: the option's type refused the value
        code = usage_error.code
    out, err = capsys.readouterr()
    assert code == 2, err
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    assert fragment.format(**inputs) in err
    assert "Traceback" not in err and out == ""
    assert snapshot(tmp_path) == before  # nothing written, not even an empty folder


def test_a_non_utf8_file_names_the_line_of_the_bad_byte(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    params = tmp_path / "ladder.toml"
    params.write_bytes(b"[beam]\n# fine\n# L\xe4nge\n")
    assert main(["run", "--params", str(params), "--out", str(tmp_path / "out")]) == 2
    assert f"{params}, line 3: not UTF-8 text (byte 0xe4)" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["hil", "--ecu-delay-us", "-100"], ["run", "--scenario", "{latin}"]])
def test_as_a_process_bad_input_prints_one_line_and_no_traceback(argv: list[str], inputs: dict[str, str]) -> None:
    done = subprocess.run([sys.executable, "-m", "tools.cli", *(word.format(**inputs) for word in argv)],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.splitlines()) == 1 and done.stderr.startswith(f"ladder {argv[0]}: error: ")
    assert "Traceback" not in done.stderr
