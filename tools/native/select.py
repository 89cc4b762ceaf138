"""Which build of a compiled group runs: the mypyc-compiled modules or their sources.

A :class:`CompiledGroup` names modules of one package that ``tools/native/build.py``
compiles into ``build/native/`` (one extension module per source, at the path of its
package there, one shared library ``<package>/native__mypyc*.so``) with the manifest
``native.json`` of the SHA-256 of the sources they were built from. Nothing of that
lies beside the sources, so the import system alone always finds the ``.py`` sources:
a program that never imports ``tools`` runs them, and no layer below ``tools`` knows a
build exists. :meth:`CompiledGroup.select` (run for every group of
``tools.native.groups`` by ``import tools``, before any layer is imported) adds a finder
that loads the compiled modules when the manifest matches the sources; otherwise, or
with ``LADDER_INTERPRETED=1``, the sources run (a finder ahead of the others makes sure
of it, even with extension files left beside them by an older in-place build). Both
builds compute the same values; only the speed differs.

:func:`describe_builds` gives the builds selected, in one line.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

from tools.native.imports import project_imports

ENVIRONMENT_SWITCH = "LADDER_INTERPRETED"
MANIFEST_NAME = "native.json"
STALE = "STALE"
EXTENSION_SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]
#: the repository (the directory holding the top-level packages)
ROOT = Path(__file__).resolve().parents[2]
#: where the builder leaves the compiled modules, mirroring the packages' paths
BUILD_ROOT = ROOT / "build" / "native"

#: package name -> its group, once selected (describe_builds)
SELECTED: dict[str, CompiledGroup] = {}


@dataclass(eq=False)
class CompiledGroup:
    """Modules of ``package`` compiled into one shared library.

    ``modules``: dotted names relative to the package (``"e2e"``, ``"nodes.lockstep"``).
    The manifest hashes their sources and :attr:`type_sources`: every project module they
    import (their types and ``Final`` constants are compiled in), found from their
    import statements. ``root``: the directory of the top-level packages; ``build_root``:
    the mirror of it where the compiled files are.
    """

    package: str
    modules: tuple[str, ...]
    root: Path = ROOT
    build_root: Path = BUILD_ROOT
    implementation: str = field(default="interpreted", init=False)
    reason: str = field(default="not selected yet", init=False)

    @property
    def package_dir(self) -> Path:
        """The package's source directory."""
        return self.root.joinpath(*self.package.split("."))

    @property
    def build_dir(self) -> Path:
        """The package's directory in the build (its extension files and manifest)."""
        return self.build_root.joinpath(*self.package.split("."))

    @property
    def library(self) -> str:
        """mypyc's group name: the shared library is ``<package>.native__mypyc``."""
        return f"{self.package}.native"

    @property
    def manifest(self) -> Path:
        return self.build_dir / MANIFEST_NAME

    @functools.cached_property
    def type_sources(self) -> tuple[str, ...]:
        """The project modules the compiled modules import (not themselves), relative to :attr:`root`."""
        own = {self.source_path(module).relative_to(self.root).as_posix() for module in self.modules}
        imported = (name for module in self.modules for name in project_imports(self.source_path(module), self.root))
        return tuple(sorted(set(imported) - own))

    @property
    def hashed_sources(self) -> tuple[str, ...]:
        """The compiled modules' sources, then :attr:`type_sources`, relative to :attr:`root`."""
        return (*(self.source_path(module).relative_to(self.root).as_posix() for module in self.modules),
                *self.type_sources)

    def source_path(self, module: str) -> Path:
        """The ``.py`` source of ``<package>.<module>``."""
        return self.package_dir.joinpath(*module.split(".")).with_suffix(".py")

    def extension_paths(self) -> dict[str, Path]:
        """Module name -> its extension file in the build: the shared library, then each module."""
        return {f"{self.library}__mypyc": self.build_dir / f"native__mypyc{EXTENSION_SUFFIX}",
                **{f"{self.package}.{module}": self.build_dir.joinpath(*module.split(".")).with_suffix(EXTENSION_SUFFIX)
                   for module in self.modules}}

    def source_hashes(self, names: Sequence[str] | None = None) -> dict[str, str]:
        """SHA-256 (hex) of each of ``names`` (default :attr:`hashed_sources`), files relative to :attr:`root`."""
        return {name: hashlib.sha256((self.root / name).read_bytes()).hexdigest()
                for name in (self.hashed_sources if names is None else names)}

    def manifest_text(self) -> str:
        """The manifest of the current sources' hashes, as the builder writes it to
        :attr:`manifest` after a successful build (tools/native/build.py)."""
        return json.dumps(self.source_hashes(), indent=1, sort_keys=True) + "\n"

    def remove_build(self) -> None:
        """Delete the manifest, then every extension file of the package, in the build and
        any left beside the sources by an older in-place build."""
        self.manifest.unlink(missing_ok=True)
        for folder in (self.build_dir, self.package_dir):
            for path in folder.rglob(f"*{EXTENSION_SUFFIX}") if folder.is_dir() else ():
                path.unlink()

    def problem(self) -> str | None:
        """None when the compiled modules are present and built from the current sources;
        :data:`STALE` when built from other sources; else why they are not used."""
        if os.environ.get(ENVIRONMENT_SWITCH, "") not in ("", "0"):
            return f"{ENVIRONMENT_SWITCH} is set"
        if not all(path.exists() for path in self.extension_paths().values()):
            return "not compiled (run `make` or `python -m tools.native.build`)"
        try:
            recorded = json.loads(self.manifest.read_text())
        except (OSError, ValueError):
            return "no build manifest (run `python -m tools.native.build`)"
        # The files the manifest names suffice: which modules the compiled code imports
        # follows from its sources, which are among them (no parsing at start-up).
        own = {self.source_path(module).relative_to(self.root).as_posix() for module in self.modules}
        try:
            matches = own <= recorded.keys() and recorded == self.source_hashes(list(recorded))
        except OSError:  # a file it was built from is gone
            matches = False
        return None if matches else STALE

    def select(self) -> None:
        """Choose the build and make the import system load it; warn when compiled modules
        exist but are older than their sources."""
        problem = self.problem()
        SELECTED[self.package] = self
        if problem is None:
            self.implementation, self.reason = "compiled", "mypyc build matches the sources"
            sys.meta_path.insert(0, _PathFinder(self.extension_paths()))
            return
        if problem == STALE:
            problem = "the compiled modules were built from other sources"
            warnings.warn(f"{self.package}: {problem}; running the interpreted sources (rebuild with `make` or "
                          "`python -m tools.native.build`)", RuntimeWarning, stacklevel=2)
        self.implementation, self.reason = "interpreted", problem
        sys.meta_path.insert(0, _PathFinder({f"{self.package}.{module}": self.source_path(module)
                                             for module in self.modules}))

    def describe(self) -> str:
        """``"<package> compiled"``, or ``"<package> interpreted (<reason>)"``."""
        if self.implementation == "compiled":
            return f"{self.package} compiled"
        return f"{self.package} {self.implementation} ({self.reason})"


class _PathFinder(importlib.abc.MetaPathFinder):
    """Finds the named modules at the given files (compiled extensions or ``.py`` sources)
    ahead of the import system's own search."""

    def __init__(self, paths: dict[str, Path]) -> None:
        self._paths = paths

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        found = self._paths.get(fullname)
        return None if found is None else importlib.util.spec_from_file_location(fullname, found)


def describe_builds() -> str:
    """The builds selected: ``"firmware_ref.fixed compiled, can_io compiled"``."""
    return ", ".join(group.describe() for group in SELECTED.values()) or "no compiled group selected"
