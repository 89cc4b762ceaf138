"""The mypyc builds (tools/native: select.py, groups.py, build.py): firmware_ref.fixed's
cycle and can_io's lock-step hot path, each a CompiledGroup built into build/native.

Which build is imported (``import tools`` selects): the compiled modules only while their
manifest matches the sources, the sources otherwise (with a warning when a stale build is
present), with LADDER_INTERPRETED=1, or in a program that never imports tools. Both builds compute the same integers: the interpreted sources, in a
subprocess, verify the controller vectors that the imported build generated
(tests/tools/native/test_can_native_build.py: the same HIL run from both).
"""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import tools.native.select as generic
from tools.native import build
from tools.native.groups import CAN_IO, GROUPS as DECLARED
from tools.native.imports import project_imports

REPO = Path(__file__).resolve().parents[3]
#: for the selection tests, can_io's group with a dotted module (can_io.nodes.lockstep)
GROUPS = {"firmware_ref.fixed": DECLARED["firmware_ref.fixed"],
          "can_io, dotted": dataclasses.replace(CAN_IO, modules=tuple(dict.fromkeys((*CAN_IO.modules,
                                                                                      "nodes.lockstep"))))}


def fake_group(root: Path, group: generic.CompiledGroup, compiled: bool,
               manifest: str | None) -> generic.CompiledGroup:
    """``group`` under ``root`` (build under ``root/build``) with copies of its hashed
    sources; ``manifest``: "match", "other" or None (no manifest)."""
    fake = dataclasses.replace(group, root=root, build_root=root / "build")
    for name in group.hashed_sources:
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes((group.root / name).read_bytes())
    if compiled:
        for path in fake.extension_paths().values():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(b"")
    if manifest is not None:
        hashes = fake.source_hashes()
        if manifest == "other":
            hashes[fake.hashed_sources[-1]] = "0" * 64
        fake.manifest.parent.mkdir(parents=True, exist_ok=True)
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


def test_the_imports_found_are_the_project_modules_a_source_names(tmp_path: Path) -> None:
    for name in ("pkg/__init__.py", "pkg/a.py", "pkg/sub/__init__.py", "pkg/sub/b.py", "pkg/sub/c.py"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("")
    source = tmp_path / "pkg" / "user.py"
    source.write_text("import os\nimport pkg.a\nfrom pkg.sub import b, CONSTANT\nfrom pkg.sub.c import f\n"
                      "from . import a\nimport numpy\n")
    assert project_imports(source, tmp_path) == ["pkg/a.py", "pkg/sub/b.py", "pkg/sub/c.py"]


@pytest.mark.parametrize("group", DECLARED.values(), ids=DECLARED.keys())
def test_the_manifest_hashes_every_project_module_the_compiled_code_imports(group: generic.CompiledGroup) -> None:
    """Their types and Final constants are compiled in: a change must make the build stale."""
    expected = {"firmware_ref.fixed": {"firmware_ref/fixed/qformats.py", "firmware_ref/generated/fixed_schedule.py"},
                "plant_emulator": {"plant_emulator/params.py", "plant_emulator/beam.py", "plant_emulator/disturbances.py"},
                "can_io": {"firmware_ref/period.py", "firmware_ref/fixed/ops.py", "plant_emulator/plant.py"}}
    assert expected[group.package] <= set(group.type_sources)
    assert not {group.source_path(module).relative_to(group.root).as_posix()
                for module in group.modules} & set(group.type_sources)
    assert set(group.hashed_sources) <= set(build.build_inputs())  # the Makefile's prerequisites


@pytest.mark.parametrize("group", GROUPS.values(), ids=GROUPS.keys())
def test_a_change_to_an_imported_module_makes_the_build_stale(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                               group: generic.CompiledGroup) -> None:
    monkeypatch.delenv(generic.ENVIRONMENT_SWITCH, raising=False)
    fake = fake_group(tmp_path, group, True, "match")
    assert fake.problem() is None
    imported = tmp_path / fake.type_sources[0]
    imported.write_text(imported.read_text() + "\n# changed\n")
    assert fake.problem() == generic.STALE


@pytest.mark.parametrize("group", GROUPS.values(), ids=GROUPS.keys())
def test_a_manifest_without_a_compiled_source_or_with_a_lost_file_is_stale(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, group: generic.CompiledGroup) -> None:
    monkeypatch.delenv(generic.ENVIRONMENT_SWITCH, raising=False)
    fake = fake_group(tmp_path, group, True, "match")
    recorded = json.loads(fake.manifest.read_text())
    own = fake.source_path(group.modules[0]).relative_to(tmp_path).as_posix()
    fake.manifest.write_text(json.dumps({name: digest for name, digest in recorded.items() if name != own}))
    assert fake.problem() == generic.STALE
    fake.manifest.write_text(json.dumps(recorded))
    (tmp_path / fake.type_sources[0]).unlink()
    assert fake.problem() == generic.STALE


def test_describe_builds_names_every_imported_group() -> None:
    for group in DECLARED.values():
        assert group.describe() in generic.describe_builds().split(", ")
        assert group.describe().startswith(f"{group.package} {group.implementation}")


def run_python(code: str, interpreted: bool) -> subprocess.CompletedProcess:
    environment = {**os.environ, generic.ENVIRONMENT_SWITCH: "1" if interpreted else "0"}
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, env=environment, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.parametrize("program", ["import tools\n", ""], ids=["switch", "without tools"])
def test_the_switch_or_a_program_without_tools_imports_the_python_sources(program: str) -> None:
    result = run_python(program + "from firmware_ref.fixed import cycle, ops, state_machine as sm\n"
                        "print(cycle.__file__, ops.__file__, sm.__file__)", interpreted=bool(program))
    assert [Path(file).name for file in result.stdout.split()] == ["cycle.py", "ops.py", "state_machine.py"], \
        result.stderr


@pytest.mark.parametrize("group", DECLARED.values(), ids=DECLARED.keys())
def test_a_present_build_is_the_one_imported(group: generic.CompiledGroup) -> None:
    """After `make` (or tools.native.build) the compiled modules match their sources and are imported."""
    if not all(path.exists() for path in group.extension_paths().values()):
        pytest.skip(f"{group.package} is not compiled here: run `make` or `python -m tools.native.build`")
    module = f"{group.package}.{group.modules[-1]}"
    result = run_python(f"import importlib, tools.native.groups as g\nmodule = importlib.import_module({module!r})\n"
                        f"print(g.GROUPS[{group.package!r}].implementation, module.__file__)", interpreted=False)
    implementation, file = result.stdout.split()
    assert implementation == "compiled", result.stdout + result.stderr
    assert Path(file) == group.extension_paths()[module]


@pytest.mark.slow
def test_the_sources_verify_the_vectors_of_the_imported_build(controller_vectors: Path) -> None:
    """Every cycle of every controller case, generated by the imported build (compiled after
    `make`; the session's vector set, tests/conftest.py), verified by the interpreted sources."""
    result = subprocess.run([sys.executable, "-m", "tools.cli", "vectors", "verify", str(controller_vectors),
                             "--implementation", "python"], cwd=REPO, env={**os.environ, generic.ENVIRONMENT_SWITCH: "1"},
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
