"""Compile the fixed-point cycle with mypyc: the same Python source, as a C extension.

``python -m tools.build_native`` (``make`` runs it before ``run``, ``test`` and
``bench``) compiles ``firmware_ref.fixed.ops``, ``state_machine`` and ``cycle`` in
place: the extension modules land beside their sources, with one shared library
``firmware_ref/fixed/native__mypyc*.so``, and a manifest of the SHA-256 of the sources
they were built from (``firmware_ref/fixed/native.json``). ``firmware_ref.fixed``
imports the compiled modules only while the manifest matches the sources; otherwise, or
with ``LADDER_INTERPRETED=1``, the interpreted sources run (docs/fixed_point.md).

The compiled modules compute exactly what the interpreted ones do (mypyc keeps Python's
unbounded ints): ``tests/fixed`` runs the vectors through both. Build files go to
``build/mypyc``. ``--clean`` removes the compiled modules and the manifest.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import types
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "firmware_ref" / "fixed"
BUILD_DIR = ROOT / "build" / "mypyc"


def _native() -> types.ModuleType:
    """firmware_ref/fixed/native.py (the module names, the manifest's hashes), loaded
    without importing the package, which would import the modules being rebuilt."""
    spec = importlib.util.spec_from_file_location("_ladder_native", PACKAGE / "native.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build() -> int:
    """Compile the modules of firmware_ref.fixed.native.COMPILED_MODULES in place; 0 on success."""
    native = _native()
    try:
        from mypyc.build import mypycify
        from setuptools import setup
    except ImportError as error:
        print(f"build_native: {error.name} is not installed: install the project with "
              "`pip install -e '.[test,native]'` (or run `make`)", file=sys.stderr)
        return 3
    manifest = PACKAGE / native.MANIFEST_NAME
    manifest.unlink(missing_ok=True)  # no manifest while the modules are half built
    sources = [str((PACKAGE / f"{name}.py").relative_to(ROOT)) for name in native.COMPILED_MODULES]
    os.chdir(ROOT)
    warnings.filterwarnings("ignore", message="Support for `\\[tool.setuptools\\]`")  # setup() reads pyproject.toml
    extensions = mypycify(sources, opt_level="3", group_name="firmware_ref.fixed.native",
                          target_dir=str(BUILD_DIR))
    setup(name="ladder-native", ext_modules=extensions, script_name="build_native",
          script_args=["-q", "build_ext", "--inplace", "--build-temp", str(BUILD_DIR / "temp"),
                       "--build-lib", str(BUILD_DIR / "lib")])
    temporary = manifest.with_name(manifest.name + ".tmp")
    temporary.write_text(json.dumps(native.source_hashes(PACKAGE), indent=1, sort_keys=True) + "\n")
    temporary.replace(manifest)
    print(f"compiled {', '.join(native.COMPILED_MODULES)} (firmware_ref/fixed) with mypyc")
    return 0


def clean() -> int:
    """Remove the compiled modules and the manifest."""
    native = _native()
    (PACKAGE / native.MANIFEST_NAME).unlink(missing_ok=True)
    for path in PACKAGE.glob("*.so"):
        path.unlink()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.build_native", description=__doc__.splitlines()[0])
    parser.add_argument("--clean", action="store_true", help="remove the compiled modules instead")
    return clean() if parser.parse_args().clean else build()


if __name__ == "__main__":
    raise SystemExit(main())
