"""The C build cache (tools.vectors.targets.cached_c_harness) and the toolchain rules of the
tests (tests/toolchain_support.py): one build per distinct input, shared by concurrent
callers, never a half-written executable; a missing target skips with its installer's name,
or fails under CI=true."""
from __future__ import annotations

import threading
from pathlib import Path

import pytest

import toolchain_support
from toolchain_support import require_toolchain, toolchain_problem
from tools.vectors import targets
from tools.vectors.protocol import ImplementationError
from tools.vectors.targets import TARGETS, cached_c_harness

EXAMPLE = TARGETS["iir_lowpass"].c_harness


@pytest.fixture
def compiles(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, ...]]:
    """The flags of every compilation to an executable (not the -E runs), as they happen."""
    done: list[tuple[str, ...]] = []
    compile_ = targets._compile

    def counting(path, source, flags, output):
        if output[0] == "-o":
            done.append(tuple(flags))
        return compile_(path, source, flags, output)
    monkeypatch.setattr(targets, "_compile", counting)
    return done


def test_a_variant_is_built_once_and_each_input_makes_its_own(tmp_path: Path, compiles) -> None:
    header = tmp_path / "extra.h"
    header.write_text("static const int extra = 1;\n")
    first = cached_c_harness(EXAMPLE, tmp_path / "cache")
    assert cached_c_harness(EXAMPLE, tmp_path / "cache") == first and first.is_file()
    assert cached_c_harness(EXAMPLE, tmp_path / "cache", ("-O0",)) != first
    included = cached_c_harness(EXAMPLE, tmp_path / "cache", ("-O2", "-include", str(header)))
    header.write_text("static const int extra = 2;\n")  # what the compiler sees changed: another build
    assert cached_c_harness(EXAMPLE, tmp_path / "cache", ("-O2", "-include", str(header))) != included
    assert compiles == [("-O2",), ("-O0",), ("-O2", "-include", str(header)), ("-O2", "-include", str(header))]


def test_concurrent_callers_share_one_build(tmp_path: Path, compiles) -> None:
    results: list[Path] = []
    threads = [threading.Thread(target=lambda: results.append(cached_c_harness(EXAMPLE, tmp_path)))
               for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(set(results)) == 1 and len(results) == 4 and compiles == [("-O2",)]


def test_a_failed_build_leaves_no_executable_and_is_retried(tmp_path: Path, compiles) -> None:
    source = tmp_path / "broken.c"
    source.write_text("int main(void) { return 0 }\n")
    for _ in range(2):
        with pytest.raises(ImplementationError, match=r"gcc failed on .*broken\.c"):
            cached_c_harness(source, tmp_path / "cache")
    assert [path for path in (tmp_path / "cache").rglob("*") if path.is_file() and path.suffix != ".lock"] == []
    assert compiles == [("-O2",), ("-O2",)]  # a failure is not cached: the second call compiles again


def test_a_missing_compiler_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ImplementationError, match=r"clang not found on PATH: .*apt-get install clang"):
        cached_c_harness(EXAMPLE, tmp_path, compiler="clang")


def _fake_compiler(folder: Path) -> str:
    """A compiler on PATH that fails on everything (as gcc -m32 without gcc-multilib)."""
    script = folder / "fakecc"
    script.write_text("#!/bin/sh\nexit 1\n")
    script.chmod(0o755)
    return script.name


@pytest.mark.parametrize("ci", ["true", None])
def test_a_missing_target_skips_with_its_installer_or_fails_under_ci(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ci: str | None) -> None:
    monkeypatch.setenv("PATH", f"{tmp_path}:/usr/bin:/bin")
    toolchain_support._links_32_bit.cache_clear()
    compiler = _fake_compiler(tmp_path)
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    problem = toolchain_problem(compiler, ("-m32", "-O2"))
    assert "gcc-multilib" in problem and toolchain_support.INSTALLER in problem
    assert toolchain_problem(compiler, ("-O2",)) is None
    outcome = pytest.fail.Exception if ci else pytest.skip.Exception
    with pytest.raises(outcome, match="gcc-multilib") as raised:
        require_toolchain(compiler, ("-m32", "-O2"))
    assert ("under CI=true" in str(raised.value)) == bool(ci)
    monkeypatch.setenv("PATH", str(tmp_path))  # no clang either
    with pytest.raises(outcome, match=r"clang not found on PATH: install the Debian package clang"):
        require_toolchain("clang", ("-O2",))


def test_native_gcc_never_skips(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.fail.Exception, match="gcc not found on PATH.*never skip"):
        require_toolchain("gcc", ("-O2",))
