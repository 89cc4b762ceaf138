"""The pil tier's machinery and the M4 build's errors (run in ``make test``, need no ARM
toolchain): a missing tool names the installer; without the toolchain the tier skips with
its reason outside CI and fails in CI; a failed build is exit 3; nothing collected fails;
QEMU's arguments carry the program's argv."""
from __future__ import annotations

import pytest

from tools import cli, testtier
from tools.pil import build, tier


def test_a_missing_tool_names_its_package_and_the_installer(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(build.ToolchainMissing, match=r"arm-none-eabi-gcc not found: run 'bash tools/pil/install.sh'"):
        build.build_m4()


def test_qemu_gets_the_program_arguments_through_semihosting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(build.shutil, "which", lambda name: f"/usr/bin/{name}")
    command = build.qemu_command(build.BUILD_DIR / "x.elf", icount_shift=10, arguments=["--bench", "a,b"])
    assert command[0] == "/usr/bin/qemu-system-arm" and command[-2:] == ["-kernel", str(build.BUILD_DIR / "x.elf")]
    assert command[command.index("-semihosting-config") + 1] == "enable=on,target=native,arg=--bench,arg=a,,b"
    assert command[command.index("-icount") + 1] == "shift=10"


def _no_root() -> None:
    raise build.ToolchainMissing("installing the ARM toolchain and QEMU failed (no root)")


@pytest.mark.parametrize(("ci", "exit_code", "verdict"), [
    ("", 0, "test-pil: SKIPPED (no ARM toolchain or QEMU here): installing"),
    ("true", tier.EXIT_ENVIRONMENT,
     "test-pil: FAILED: the pil tier must run here (CI=true or LADDER_PIL_REQUIRED=1), but"),
])  # fmt: skip
def test_without_a_toolchain_the_tier_skips_outside_ci_and_fails_in_ci(monkeypatch, capsys, ci: str, exit_code: int,
                                                                       verdict: str) -> None:
    monkeypatch.setattr(tier, "install", _no_root)
    monkeypatch.setenv("CI", ci)
    monkeypatch.delenv(tier.REQUIRED_ENV, raising=False)
    assert tier.main([]) == exit_code
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith(verdict) and error.rstrip().endswith("failed (no root)")


def test_a_failed_build_is_exit_3_with_the_compiler_message(monkeypatch, capsys) -> None:
    def broken_build() -> None:
        raise build.ToolchainError("arm-none-eabi-gcc failed on ladder_cycle.c (exit status 1):\nerror: x")

    monkeypatch.setattr(tier, "install", lambda: None)
    monkeypatch.setattr(tier, "build_m4", broken_build)
    monkeypatch.setenv("CI", "true")
    assert tier.main([]) == tier.EXIT_ENVIRONMENT
    assert capsys.readouterr().err.startswith("test-pil: error: arm-none-eabi-gcc failed on ladder_cycle.c")


def test_nothing_collected_fails_and_pytest_arguments_pass_through(monkeypatch, capsys) -> None:
    asked = []
    monkeypatch.setattr(tier, "install", lambda: None)
    monkeypatch.setattr(tier, "build_m4", lambda: None)
    monkeypatch.setattr(testtier, "run_pytest", lambda *args: asked.append(args) or testtier.PYTEST_NO_TESTS_COLLECTED)
    assert tier.main(["--", "-k", "no_such_test"]) == testtier.EXIT_FAILED
    assert asked == [("pil", "tests/pil", tier.REQUIRED_ENV, ["-k", "no_such_test"])]
    assert "test-pil: FAILED: pytest collected no pil test in tests/pil" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "problem"), [
    (["--vectors", "no/such/folder"], "no/such/folder: no such folder"),
    (["--mhz", "0"], "--mhz: 0 is"),
    (["--level", "O9"], "invalid choice: 'O9'"),
])  # fmt: skip
def test_bench_m4_refuses_bad_input_in_one_line(argv: list[str], problem: str, capsys) -> None:
    """Before any build: exit 2, one line saying what and what to do."""
    try:
        code = cli.main(["bench", "m4", *argv])
    except SystemExit as stopped:
        code = stopped.code
    error = capsys.readouterr().err.strip()
    assert code == 2 and problem in error and "Traceback" not in error
    assert len(error.splitlines()) == 1
