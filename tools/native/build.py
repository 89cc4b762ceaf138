"""Compile the hot modules with mypyc: the same Python sources, as C extensions.

``python -m tools.native.build`` (``make`` runs it before ``run``, ``test`` and
``bench``) compiles each group of ``tools.native.groups`` (``firmware_ref.fixed``: the
fixed-point cycle; ``can_io``: the lock-step hot path) into ``build/native/``: the
extension modules at their packages' paths there, one shared library per group
(``<package>/native__mypyc*.so``), and a manifest of the SHA-256 of the sources they
were built from (``<package>/native.json``), written once that group's build
succeeded. Each group is its own mypyc build: code compiled in one calls the other's
modules through Python, so either may run interpreted. ``import tools`` selects the
compiled modules only while the manifest matches the sources; otherwise, or with
``LADDER_INTERPRETED=1``, the sources run (tools/native/select.py, docs/fixed_point.md).

The compiled modules compute exactly what the interpreted ones do (mypyc keeps Python's
unbounded ints): tests/firmware_ref/fixed and tests/can_io check both builds. Intermediate files go to
``build/mypyc``. ``--clean`` removes every group's build; ``--sources`` prints the
files a build depends on (the Makefile's prerequisites).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

from tools.native.groups import GROUPS
from tools.native.select import BUILD_ROOT, ROOT

BUILD_DIR = ROOT / "build" / "mypyc"
#: the builder's own files, relative to ROOT: a change to them rebuilds
BUILDER_FILES = ("tools/native/build.py", "tools/native/groups.py", "tools/native/imports.py",
                 "tools/native/select.py")
#: type errors count only in the compiled modules: what they import runs interpreted
MYPY_OPTIONS = ("--follow-imports=silent",)
PARALLEL_JOBS = "2"


def build_inputs() -> list[str]:
    """Every file a build depends on, relative to ROOT: hashed sources, then the builder."""
    names = [name for group in GROUPS.values() for name in group.hashed_sources]
    return list(dict.fromkeys([*names, *BUILDER_FILES]))


def build() -> int:
    """Compile every group into build/native; 0 when all built, 1 when a group's mypyc
    check failed (the others are still built)."""
    try:
        from mypyc.build import mypycify
        from setuptools import setup
    except ImportError as error:
        print(f"tools.native.build: {error.name} is not installed: install the project with "
              "`pip install -e '.[test,native]'` (or run `make`)", file=sys.stderr)
        return 3
    start = time.perf_counter()
    os.chdir(ROOT)
    extensions, built, failed = [], [], []
    for group in GROUPS.values():
        group.remove_build()  # no manifest while half built, no module left from an older list
        sources = [str(group.source_path(module).relative_to(ROOT)) for module in group.modules]
        try:
            extensions += mypycify([*MYPY_OPTIONS, *sources], opt_level="3", group_name=group.library,
                                   target_dir=str(BUILD_DIR))
        except SystemExit:  # mypyc printed the errors
            print(f"tools.native.build: {group.package} not compiled (errors above); its sources run",
                  file=sys.stderr)
            failed.append(group.package)
            continue
        built.append(group)
    if extensions:
        warnings.filterwarnings("ignore", message="Support for `\\[tool.setuptools\\]`")  # setup() reads pyproject.toml
        setup(name="ladder-native", ext_modules=extensions, script_name="tools.native.build",
              script_args=["-q", "build_ext", "--parallel", PARALLEL_JOBS, "--build-temp", str(BUILD_DIR / "temp"),
                           "--build-lib", str(BUILD_ROOT)])
    from can_io.files import write_file  # atomic: a manifest is whole or absent

    for group in built:
        write_file(group.manifest, group.manifest_text())
        print(f"compiled {', '.join(group.modules)} ({group.package}) with mypyc into {group.build_dir}")
    print(f"tools.native.build: {time.perf_counter() - start:.1f} s")
    return 1 if failed else 0


def clean() -> int:
    """Remove every group's compiled modules and manifest."""
    for group in GROUPS.values():
        group.remove_build()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.native.build", description=__doc__.splitlines()[0])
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
