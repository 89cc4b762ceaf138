"""``ladder vectors generate|verify`` through the ladder entry point: output, and the
exit codes 0 (all match), 1 (mismatch), 2 (bad vectors or usage), 3 (cannot run)."""
from __future__ import annotations

import json
import shlex
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import tools.cli
from progress_support import Terminal
from vectors_support import double_command, edit_manifest, require_gcc


@pytest.fixture
def ladder(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):
    """Runs ``ladder vectors ARGS``: (exit code, stdout, stderr). Only the vectors verb
    is loaded (the others are not under test here)."""
    monkeypatch.setattr(tools.cli, "VERBS", {"vectors": tools.cli.VERBS["vectors"]})

    def run(*args: object) -> tuple[int, str, str]:
        try:
            code = tools.cli.main(["vectors", *map(str, args)])
        except SystemExit as exit_:  # argparse usage errors
            code = exit_.code
        out, err = capsys.readouterr()
        assert "Traceback" not in err
        return code, out, err
    return run


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example's vectors written by the command (python reference, seed 1)."""
    out = tmp_path_factory.mktemp("cli") / "vectors"
    result = subprocess.run([sys.executable, "-c", "import sys, tools.cli; sys.exit("
                             "tools.cli.main(sys.argv[1:]))", "vectors", "generate",
                             "--target", "iir_lowpass", "--implementation", "python",
                             "--out", str(out)], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0] == f"wrote {out / 'step_1hz'} (620 cycles): new"
    return out


def test_generate_matches_the_library(generated: Path, iir_vectors: list[Path]) -> None:
    for folder in iir_vectors:
        for name in ("manifest.json", "inputs.hex", "outputs.hex"):
            assert (generated / folder.name / name).read_bytes() == (folder / name).read_bytes()


def test_generate_with_the_c_harness_gives_the_same_bytes(ladder, generated: Path,
                                                          tmp_path: Path) -> None:
    require_gcc()
    code, out, _ = ladder("generate", "--target", "iir_lowpass", "--implementation", "c",
                          "--out", tmp_path, "--case", "ties", "--case", "noise_1hz")
    assert code == 0 and out.count("wrote") == 2
    for name in ("ties", "noise_1hz"):
        assert (tmp_path / name / "outputs.hex").read_bytes() \
            == (generated / name / "outputs.hex").read_bytes()


def test_generate_options_reach_the_manifest(ladder, tmp_path: Path) -> None:
    code, _, _ = ladder("generate", "--target", "iir_lowpass", "--implementation", "python",
                        "--out", tmp_path, "--seed", "7", "--generator-version", "1-rc2",
                        "--case", "noise_1hz")
    manifest = json.loads((tmp_path / "noise_1hz" / "manifest.json").read_text())
    assert code == 0 and manifest["seed"] == "7"
    assert manifest["generator"] == {"name": "iir_lowpass", "version": "1-rc2"}


@pytest.mark.parametrize("implementation", ["python", "c", shlex.join(
    [sys.executable, "-m", "tools.vectors.harness", "iir_lowpass"])])
def test_verify_passes(ladder, generated: Path, implementation: str) -> None:
    if implementation == "c":
        require_gcc()
    code, out, err = ladder("verify", generated, "--implementation", implementation)
    assert (code, err) == (0, "")
    assert out.splitlines()[0] == "PASS alpha_max (200 cycles)"
    assert out.splitlines()[-1].endswith(": 6 passed, 0 failed")


def test_verify_counts_the_cases_on_a_terminal_and_keeps_stdout(ladder, generated: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    quiet_code, quiet_out, _ = ladder("verify", generated, "--implementation", "python", "--quiet")
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    code, out, _ = ladder("verify", generated, "--implementation", "python")
    cases = len(list(generated.iterdir()))
    assert code == quiet_code == 0 and out == quiet_out  # the bar leaves the report lines alone
    assert "ladder vectors verify:   0%|" in terminal.getvalue() and f"0/{cases} [" in terminal.getvalue()
    monkeypatch.setattr(sys, "stderr", quiet_terminal := Terminal())
    ladder("verify", generated, "--implementation", "python", "--quiet")
    assert quiet_terminal.getvalue() == ""


def test_verify_mismatch_exits_1_with_the_divergence(ladder, generated: Path) -> None:
    code, out, _ = ladder("verify", generated / "ties", generated / "alpha_zero",
                          "--implementation", shlex.join(double_command("ties_to_even")))
    assert code == 1
    lines = out.splitlines()
    assert lines[0].startswith("FAIL ties: cycle 2, signal state: expected 00000001, actual "
                               "00000000 (-1 LSB); ")
    assert lines[1] == "PASS alpha_zero (50 cycles)"
    assert lines[2].endswith(": 1 passed, 1 failed")


def test_bad_vectors_exit_2(ladder, generated: Path, tmp_path: Path) -> None:
    case = tmp_path / "ties"
    case.mkdir()
    for name in ("manifest.json", "inputs.hex"):
        (case / name).write_bytes((generated / "ties" / name).read_bytes())
    code, out, err = ladder("verify", case, "--implementation", "python")
    assert (code, out) == (2, "")
    assert err == (f"ladder vectors: error: {case / 'outputs.hex'}: missing (listed in "
                   "manifest.json); regenerate the case with 'ladder vectors generate' or "
                   "restore the folder from version control\n")


@pytest.mark.parametrize(("args", "fragment"), [
    (["verify", "{tmp}/absent", "--implementation", "python"], "no such folder"),
    (["verify", "{tmp}", "--implementation", "python"], "no vector case here"),
    (["verify", "{gen}", "--implementation", "python", "--timeout", "0"], "argument --timeout: 0 is out of range"),
    (["verify", "{gen}"], "the following arguments are required: --implementation"),
    (["generate", "--target", "iir_lowpass", "--implementation", "python", "--out", "{tmp}",
      "--case", "nope"], "no case ['nope'] in target 'iir_lowpass'"),
    (["generate", "--target", "no_such_target", "--implementation", "python", "--out", "{tmp}"],
     "invalid choice: 'no_such_target'"),
    ([], "the following arguments are required: ACTION"),
])
def test_usage_errors_exit_2(ladder, generated: Path, tmp_path: Path, args: list[str],
                             fragment: str) -> None:
    code, out, err = ladder(*[arg.format(tmp=tmp_path, gen=generated) for arg in args])
    assert code == 2 and fragment in err


def test_unregistered_generator_exits_2(ladder, case_copy: Callable[[str], Path]) -> None:
    case = case_copy("ties")
    edit_manifest(lambda manifest: manifest["generator"].update(name="someone_else"))(case)
    code, _, err = ladder("verify", case, "--implementation", "python")
    assert code == 2
    assert "made by generator 'someone_else', which is not a registered target" in err


def test_stale_spec_exits_2(ladder, case_copy: Callable[[str], Path]) -> None:
    case = case_copy("ties")
    edit_manifest(lambda manifest: manifest.update(rounding="an older rule"))(case)
    code, _, err = ladder("verify", case, "--implementation", "c")
    assert code == 2 and "differ from target 'iir_lowpass'" in err and "regenerate" in err


@pytest.mark.parametrize(("implementation", "fragment"), [
    ("/nonexistent/harness", "cannot start harness '/nonexistent/harness': not found"),
    ("'unbalanced", "cannot split the command line"),
    (shlex.join([sys.executable, "-c", "import sys; sys.exit(4)"]),
     "exited before answering RESET of case 'alpha_max'; exit status 4"),
])
def test_implementation_that_cannot_run_exits_3(ladder, generated: Path, implementation: str,
                                                fragment: str) -> None:
    code, out, err = ladder("verify", generated, "--implementation", implementation)
    assert (code, out) == (3, "")
    assert err.startswith("ladder vectors: error: the implementation cannot be run: ")
    assert fragment in err
