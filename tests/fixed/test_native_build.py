"""The mypyc builds (firmware_ref/native.py, tools/build_native.py): firmware_ref.fixed's
cycle and can_io's lock-step hot path, each a CompiledGroup.

Which build is imported: the compiled modules only while their manifest matches the
sources, the sources otherwise (with a warning when a stale build is present) or with
LADDER_INTERPRETED=1. Both builds compute the same integers: the interpreted sources, in a
subprocess, verify the controller vectors that the imported build generated
(tests/can/test_can_native_build.py: the same HIL run from both).
"""
from __future__ import annotations

import ast
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import can_io.native
import firmware_ref.native as generic
from firmware_ref.fixed import native
from tools import build_native, cli

REPO = Path(__file__).resolve().parents[2]
DECLARED = {"firmware_ref.fixed": native.GROUP, "can_io": can_io.native.GROUP}
#: for the selection tests, can_io's group with a dotted module (can_io.nodes.lockstep)
GROUPS = {"firmware_ref.fixed": native.GROUP,
          "can_io, dotted": dataclasses.replace(can_io.native.GROUP,
                                                modules=tuple(dict.fromkeys((*can_io.native.GROUP.modules,
                                                                             "nodes.lockstep"))))}


def fake_group(root: Path, group: generic.CompiledGroup, compiled: bool,
               manifest: str | None) -> generic.CompiledGroup:
    """``group`` under ``root`` with its hashed sources; ``manifest``: "match", "other"
    or None (no manifest)."""
    fake = dataclasses.replace(group, package_dir=root / group.package_dir.relative_to(group.root))
    for name in fake.hashed_sources:
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"# {name}\n")
    if compiled:
        for path in fake.extension_paths():
            path.write_bytes(b"")
    if manifest is not None:
        hashes = fake.source_hashes()
        if manifest == "other":
            hashes[fake.hashed_sources[-1]] = "0" * 64
        fake.manifest.write_text(json.dumps(hashes))
    return fake


@pytest.mark.parametrize("group", GROUPS.values(), ids=GROUPS.keys())
@pytest.mark.parametrize(("compiled", "manifest", "problem"), [
    (True, "match", None),
    (True, "other", generic.STALE),
    (True, None, "no build manifest"),
    (False, "match", "not compiled"),
])
def test_the_compiled_build_is_taken_only_when_it_matches_its_sources(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, group: generic.CompiledGroup, compiled: bool,
        manifest: str | None, problem: str | None) -> None:
    monkeypatch.delenv(generic.ENVIRONMENT_SWITCH, raising=False)
    found = fake_group(tmp_path, group, compiled, manifest).problem()
    assert found == problem if problem in (None, generic.STALE) else problem in found


@pytest.mark.parametrize("group", GROUPS.values(), ids=GROUPS.keys())
def test_the_environment_switch_forces_the_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   group: generic.CompiledGroup) -> None:
    monkeypatch.setenv(generic.ENVIRONMENT_SWITCH, "1")
    assert generic.ENVIRONMENT_SWITCH in fake_group(tmp_path, group, True, "match").problem()


@pytest.mark.parametrize("group", GROUPS.values(), ids=GROUPS.keys())
def test_a_stale_build_warns_and_the_sources_are_found_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             group: generic.CompiledGroup) -> None:
    monkeypatch.delenv(generic.ENVIRONMENT_SWITCH, raising=False)
    monkeypatch.setattr(sys, "meta_path", list(sys.meta_path))
    monkeypatch.setattr(generic, "SELECTED", dict(generic.SELECTED))
    fake = fake_group(tmp_path, group, True, "other")
    with pytest.warns(RuntimeWarning, match=f"{group.package}: the compiled modules were built from other sources"):
        fake.select()
    assert fake.implementation == "interpreted" and fake.describe().startswith(f"{group.package} interpreted (")
    for module in group.modules:  # dotted ones too: can_io.nodes.lockstep is can_io/nodes/lockstep.py
        spec = sys.meta_path[0].find_spec(f"{group.package}.{module}")
        assert spec.origin == str(fake.package_dir.joinpath(*module.split(".")).with_suffix(".py"))
    assert sys.meta_path[0].find_spec(f"{group.package}.native") is None  # never compiled


@pytest.mark.parametrize("group", DECLARED.values(), ids=DECLARED.keys())
def test_the_manifest_hashes_every_project_module_the_compiled_code_imports(group: generic.CompiledGroup) -> None:
    """Their types and Final constants are compiled in: a change must make the build stale."""
    imported = set()
    for module in group.modules:
        for node in ast.walk(ast.parse(group.source_path(module).read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:
                continue
            imported.update(f"{name.replace('.', '/')}.py" for name in names
                            if (group.root / f"{name.replace('.', '/')}.py").is_file())
    assert imported <= set(group.hashed_sources)
    assert set(group.hashed_sources) <= set(build_native.build_inputs())  # the Makefile's prerequisites


def test_describe_builds_names_every_imported_group() -> None:
    for group in DECLARED.values():
        assert group.describe() in generic.describe_builds().split(", ")
        assert group.describe().startswith(f"{group.package} {group.implementation}")


def run_python(code: str, interpreted: bool) -> subprocess.CompletedProcess:
    environment = {**os.environ, generic.ENVIRONMENT_SWITCH: "1" if interpreted else "0"}
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, env=environment, capture_output=True, text=True,
                          timeout=600)


def test_the_switch_imports_the_python_sources() -> None:
    result = run_python("from firmware_ref.fixed import native, cycle, ops, state_machine as sm\n"
                        "print(native.IMPLEMENTATION, cycle.__file__, ops.__file__, sm.__file__)", interpreted=True)
    implementation, *files = result.stdout.split()
    assert implementation == "interpreted", result.stderr
    assert [Path(file).name for file in files] == ["cycle.py", "ops.py", "state_machine.py"]


@pytest.mark.parametrize("group", DECLARED.values(), ids=DECLARED.keys())
def test_a_present_build_is_the_one_imported(group: generic.CompiledGroup) -> None:
    """After `make` (or tools.build_native) the compiled modules match their sources."""
    if not all(path.exists() for path in group.extension_paths()):
        pytest.skip(f"{group.package} is not compiled here: run `make` or `python -m tools.build_native`")
    result = run_python(f"from {group.package} import native\nprint(native.IMPLEMENTATION, native.REASON)",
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
                             "python"], cwd=REPO, env={**os.environ, generic.ENVIRONMENT_SWITCH: "1"},
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
