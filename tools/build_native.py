"""Compile the hot modules with mypyc: the same Python sources, as C extensions.

``python -m tools.build_native`` (``make`` runs it before ``run``, ``test`` and
``bench``) compiles each group of ``GROUP_FILES`` (``firmware_ref.fixed``: the
fixed-point cycle; ``can_io``: the lock-step hot path) in place: the extension modules
land beside their sources, with one shared library per group
(``<package>/native__mypyc*.so``), and a manifest of the SHA-256 of the sources they
were built from (``<package>/native.json``), written once that group's build
succeeded. Each group is its own mypyc build: code compiled in one calls the other's
modules through Python, so either may run interpreted. The package imports its
compiled modules only while the manifest matches the sources; otherwise, or with
``LADDER_INTERPRETED=1``, the sources run (firmware_ref/native.py, docs/fixed_point.md).

The compiled modules compute exactly what the interpreted ones do (mypyc keeps Python's
unbounded ints): tests/fixed and tests/can check both builds. Build files go to
``build/mypyc``. ``--clean`` removes every group's build; ``--sources`` prints the
files a build depends on (the Makefile's prerequisites).
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
import warnings
from pathlib import Path

from firmware_ref.native import CompiledGroup

ROOT = Path(__file__).resolve().parent.parent
BUILD_DIR = ROOT / "build" / "mypyc"
#: the modules declaring the groups, relative to ROOT
GROUP_FILES = ("firmware_ref/fixed/native.py", "can_io/native.py")
#: type errors count only in the compiled modules: what they import runs interpreted
MYPY_OPTIONS = ("--follow-imports=silent",)
PARALLEL_JOBS = "2"


def groups() -> list[CompiledGroup]:
    """Each of GROUP_FILES' ``GROUP``, loaded without importing its package (which would
    select a build, or import the modules being rebuilt)."""
    loaded = []
    for name in GROUP_FILES:
        spec = importlib.util.spec_from_file_location(f"_ladder_native_{len(loaded)}", ROOT / name)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        loaded.append(module.GROUP)
    return loaded


def build_inputs() -> list[str]:
    """Every file a build depends on, relative to ROOT: hashed sources, declarations, tools."""
    names = [name for group in groups() for name in group.hashed_sources]
    names += [*GROUP_FILES, "firmware_ref/native.py", "tools/build_native.py"]
    return list(dict.fromkeys(names))


def build() -> int:
    """Compile every group in place; 0 when all built, 1 when a group's mypyc check failed
    (the others are still built)."""
    try:
        from mypyc.build import mypycify
        from setuptools import setup
    except ImportError as error:
        print(f"build_native: {error.name} is not installed: install the project with "
              "`pip install -e '.[test,native]'` (or run `make`)", file=sys.stderr)
        return 3
    start = time.perf_counter()
    os.chdir(ROOT)
    extensions, built, failed = [], [], []
    for group in groups():
        group.remove_build()  # no manifest while half built, no module left from an older list
        sources = [str(group.source_path(module).relative_to(ROOT)) for module in group.modules]
        try:
            extensions += mypycify([*MYPY_OPTIONS, *sources], opt_level="3", group_name=group.library,
                                   target_dir=str(BUILD_DIR))
        except SystemExit:  # mypyc printed the errors
            print(f"build_native: {group.package} not compiled (errors above); its sources run", file=sys.stderr)
            failed.append(group.package)
            continue
        built.append(group)
    if extensions:
        warnings.filterwarnings("ignore", message="Support for `\\[tool.setuptools\\]`")  # setup() reads pyproject.toml
        setup(name="ladder-native", ext_modules=extensions, script_name="build_native",
              script_args=["-q", "build_ext", "--inplace", "--parallel", PARALLEL_JOBS,
                           "--build-temp", str(BUILD_DIR / "temp"), "--build-lib", str(BUILD_DIR / "lib")])
    # imported here: importing can_io selects its build, which must not see a half-removed one
    from can_io.files import write_file

    for group in built:
        write_file(group.manifest, group.manifest_text())
        print(f"compiled {', '.join(group.modules)} ({group.package}) with mypyc")
    print(f"build_native: {time.perf_counter() - start:.1f} s")
    return 1 if failed else 0


def clean() -> int:
    """Remove every group's compiled modules and manifest."""
    for group in groups():
        group.remove_build()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.build_native", description=__doc__.splitlines()[0])
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--clean", action="store_true", help="remove the compiled modules instead")
    action.add_argument("--sources", action="store_true", help="print the files a build depends on, one a line")
    arguments = parser.parse_args()
    if arguments.sources:
        print("\n".join(build_inputs()))
        return 0
    return clean() if arguments.clean else build()


if __name__ == "__main__":
    raise SystemExit(main())
