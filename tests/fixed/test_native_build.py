"""The mypyc build of the fixed-point cycle (firmware_ref/fixed/native.py, tools/build_native.py).

Which build is imported: the compiled modules only while their manifest matches the
sources, the sources otherwise (with a warning when a stale build is present) or with
LADDER_INTERPRETED=1. Both builds compute the same integers: the interpreted sources, in a
subprocess, verify the controller vectors that the imported build generated.
"""
from __future__ import annotations

import importlib.machinery
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_ref.fixed import native
from tools import cli

REPO = Path(__file__).resolve().parents[2]
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]


def fake_package(root: Path, compiled: bool, manifest: str | None) -> Path:
    """firmware_ref/{fixed,generated} under ``root`` with the hashed sources; ``manifest``:
    "match", "other" or None (no manifest)."""
    package = root / "firmware_ref" / "fixed"
    for name in native.HASHED_SOURCES:
        path = root / "firmware_ref" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"# {name}\n")
    if compiled:
        for module in native.COMPILED_MODULES:
            (package / f"{module}{SUFFIX}").write_bytes(b"")
    if manifest is not None:
        hashes = native.source_hashes(package)
        if manifest == "other":
            hashes["fixed/cycle.py"] = "0" * 64
        (package / native.MANIFEST_NAME).write_text(json.dumps(hashes))
    return package


@pytest.mark.parametrize(("compiled", "manifest", "problem"), [
    (True, "match", None),
    (True, "other", "STALE"),
    (True, None, "no build manifest"),
    (False, "match", "not compiled"),
])
def test_the_compiled_build_is_taken_only_when_it_matches_its_sources(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, compiled: bool, manifest: str | None,
        problem: str | None) -> None:
    monkeypatch.delenv(native.ENVIRONMENT_SWITCH, raising=False)
    found = native._compiled_problem(fake_package(tmp_path, compiled, manifest))
    assert found == problem if problem in (None, "STALE") else problem in found


def test_the_environment_switch_forces_the_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(native.ENVIRONMENT_SWITCH, "1")
    assert native.ENVIRONMENT_SWITCH in native._compiled_problem(fake_package(tmp_path, True, "match"))


def test_a_stale_build_warns_and_the_sources_are_found_first(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(native.ENVIRONMENT_SWITCH, raising=False)
    package = fake_package(tmp_path, True, "other")
    monkeypatch.setattr(sys, "meta_path", list(sys.meta_path))
    monkeypatch.setattr(native, "IMPLEMENTATION", native.IMPLEMENTATION)
    monkeypatch.setattr(native, "REASON", native.REASON)
    with pytest.warns(RuntimeWarning, match="built from other sources"):
        native.select(package)
    assert native.IMPLEMENTATION == "interpreted"
    spec = sys.meta_path[0].find_spec("firmware_ref.fixed.cycle")
    assert spec.origin == str(package / "cycle.py")
    assert sys.meta_path[0].find_spec("firmware_ref.fixed.qformats") is None  # never compiled


def run_python(code: str, interpreted: bool) -> subprocess.CompletedProcess:
    environment = {**os.environ, native.ENVIRONMENT_SWITCH: "1" if interpreted else "0"}
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, env=environment, capture_output=True, text=True,
                          timeout=600)


def test_the_switch_imports_the_python_sources() -> None:
    result = run_python("from firmware_ref.fixed import native, cycle, ops, state_machine as sm\n"
                        "print(native.IMPLEMENTATION, cycle.__file__, ops.__file__, sm.__file__)", interpreted=True)
    implementation, *files = result.stdout.split()
    assert implementation == "interpreted", result.stderr
    assert [Path(file).name for file in files] == ["cycle.py", "ops.py", "state_machine.py"]


def test_a_present_build_is_the_one_imported() -> None:
    """After `make` (or tools.build_native) the compiled modules match their sources."""
    if not all((native.PACKAGE_DIR / f"{module}{SUFFIX}").exists() for module in native.COMPILED_MODULES):
        pytest.skip("firmware_ref/fixed is not compiled here: run `make` or `python -m tools.build_native`")
    result = run_python("from firmware_ref.fixed import native, cycle\nprint(native.IMPLEMENTATION, native.REASON)",
                        interpreted=False)
    assert result.stdout.split()[0] == "compiled", result.stdout + result.stderr


@pytest.mark.slow
def test_the_sources_verify_the_vectors_of_the_imported_build(tmp_path: Path) -> None:
    """Every cycle of every controller case, generated here by the imported build (compiled
    after `make`), verified by the interpreted sources."""
    out = tmp_path / "vectors"
    assert cli.main(["vectors", "generate", "--target", "controller", "--implementation", "python", "--out",
                     str(out)]) == 0
    result = subprocess.run([sys.executable, "-m", "tools.cli", "vectors", "verify", str(out), "--implementation",
                             "python"], cwd=REPO, env={**os.environ, native.ENVIRONMENT_SWITCH: "1"},
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
