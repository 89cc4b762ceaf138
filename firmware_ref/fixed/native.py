"""Which build of the fixed-point cycle runs: the mypyc-compiled modules or the sources.

``tools/build_native.py`` compiles :data:`COMPILED_MODULES` in place and records the
SHA-256 of :data:`HASHED_SOURCES` in ``native.json``. :func:`select` (called by the
package on import) keeps the compiled modules only while that record matches the
sources; otherwise, or with the environment variable ``LADDER_INTERPRETED=1``, it makes
the import system load the ``.py`` sources. Both compute the same integers; only the
speed differs. Read :data:`IMPLEMENTATION` (``"compiled"`` or ``"interpreted"``) and
:data:`REASON` after importing ``firmware_ref.fixed``.
"""
from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
import warnings
from pathlib import Path

COMPILED_MODULES = ("ops", "state_machine", "cycle")
#: the compiled modules' sources and what their types come from
HASHED_SOURCES = ("fixed/ops.py", "fixed/state_machine.py", "fixed/cycle.py", "fixed/qformats.py",
                  "generated/fixed_schedule.py")
MANIFEST_NAME = "native.json"
ENVIRONMENT_SWITCH = "LADDER_INTERPRETED"
PACKAGE_NAME = "firmware_ref.fixed"

IMPLEMENTATION = "interpreted"
REASON = "not selected yet"


PACKAGE_DIR = Path(__file__).resolve().parent


def source_path(module: str) -> Path:
    """The ``.py`` source of ``firmware_ref.fixed.<module>``, whichever build is imported
    (a compiled module's ``__file__`` does not name it)."""
    return PACKAGE_DIR / f"{module}.py"


def source_hashes(package_dir: Path) -> dict[str, str]:
    """SHA-256 (hex) of each of HASHED_SOURCES, paths relative to firmware_ref/."""
    root = package_dir.parent
    return {name: hashlib.sha256((root / name).read_bytes()).hexdigest() for name in HASHED_SOURCES}


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Finds the compiled modules' ``.py`` sources ahead of their extension modules."""

    def __init__(self, package_dir: Path) -> None:
        self._paths = {f"{PACKAGE_NAME}.{name}": package_dir / f"{name}.py" for name in COMPILED_MODULES}

    def find_spec(self, fullname, path=None, target=None):
        source = self._paths.get(fullname)
        if source is None:
            return None
        return importlib.util.spec_from_file_location(fullname, source)


def _compiled_problem(package_dir: Path) -> str | None:
    """None when the compiled modules are present and built from the current sources."""
    if os.environ.get(ENVIRONMENT_SWITCH, "") not in ("", "0"):
        return f"{ENVIRONMENT_SWITCH} is set"
    extension_suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    missing = [name for name in COMPILED_MODULES if not (package_dir / f"{name}{extension_suffix}").exists()]
    if missing:
        return "not compiled (run `make` or `python -m tools.build_native`)"
    try:
        recorded = json.loads((package_dir / MANIFEST_NAME).read_text())
    except (OSError, ValueError):
        return "no build manifest (run `python -m tools.build_native`)"
    if recorded != source_hashes(package_dir):
        return "STALE"
    return None


def select(package_dir: Path) -> None:
    """Choose the build; warn when compiled modules exist but are older than their sources."""
    global IMPLEMENTATION, REASON
    problem = _compiled_problem(package_dir)
    if problem is None:
        IMPLEMENTATION, REASON = "compiled", "mypyc build matches the sources"
        return
    if problem == "STALE":
        problem = "the compiled modules were built from other sources"
        warnings.warn(f"firmware_ref.fixed: {problem}; running the interpreted sources (rebuild with `make` or "
                      "`python -m tools.build_native`)", RuntimeWarning, stacklevel=3)
    IMPLEMENTATION, REASON = "interpreted", problem
    sys.meta_path.insert(0, _SourceFinder(package_dir))
