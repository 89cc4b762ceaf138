"""Which build of a compiled group runs: the mypyc-compiled modules or their sources.

A :class:`CompiledGroup` names modules of one package that ``tools/build_native.py``
compiles in place (one extension module beside each source, one shared library
``<package>/native__mypyc*.so``) and the manifest ``native.json`` of the SHA-256 of
the sources they were built from. :meth:`CompiledGroup.select` (called by the package
on import) keeps the compiled modules only while that manifest matches the sources;
otherwise, or with ``LADDER_INTERPRETED=1`` (every group), it makes the import system
load the ``.py`` sources. Both builds compute the same values; only the speed differs.

Groups: ``firmware_ref.fixed.native.GROUP`` and ``can_io.native.GROUP``; each package's
``native`` module also answers ``IMPLEMENTATION`` (``"compiled"`` or ``"interpreted"``)
and ``REASON``. :func:`describe_builds` gives the builds selected so far in one line.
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
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

ENVIRONMENT_SWITCH = "LADDER_INTERPRETED"
MANIFEST_NAME = "native.json"
STALE = "STALE"
EXTENSION_SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]

#: package name -> its group, once selected (describe_builds)
SELECTED: dict[str, CompiledGroup] = {}


@dataclass(eq=False)
class CompiledGroup:
    """Modules of ``package`` (directory ``package_dir``) compiled into one shared library.

    ``modules``: dotted names relative to the package (``"e2e"``, ``"nodes.lockstep"``);
    ``type_sources``: files, relative to :attr:`root`, that the compiled code takes types
    or ``Final`` constants from (every project module it imports); both make the manifest.
    A group owns every extension file under its package directory.
    """

    package: str
    package_dir: Path
    modules: tuple[str, ...]
    type_sources: tuple[str, ...] = ()
    implementation: str = field(default="interpreted", init=False)
    reason: str = field(default="not selected yet", init=False)

    @property
    def root(self) -> Path:
        """The directory holding the top-level package (the repository)."""
        return self.package_dir.parents[self.package.count(".")]

    @property
    def library(self) -> str:
        """mypyc's group name: the shared library is ``<package>.native__mypyc``."""
        return f"{self.package}.native"

    @property
    def manifest(self) -> Path:
        return self.package_dir / MANIFEST_NAME

    @property
    def hashed_sources(self) -> tuple[str, ...]:
        """The compiled modules' sources, then ``type_sources``, relative to :attr:`root`."""
        return (*(self.source_path(module).relative_to(self.root).as_posix() for module in self.modules),
                *self.type_sources)

    def source_path(self, module: str) -> Path:
        """The ``.py`` source of ``<package>.<module>``, whichever build is imported (a
        compiled module's ``__file__`` does not name it)."""
        return self.package_dir.joinpath(*module.split(".")).with_suffix(".py")

    def extension_paths(self) -> list[Path]:
        """The shared library and each module's extension, as the build leaves them."""
        return [self.package_dir / f"native__mypyc{EXTENSION_SUFFIX}",
                *(self.source_path(module).with_suffix(EXTENSION_SUFFIX) for module in self.modules)]

    def source_hashes(self) -> dict[str, str]:
        """SHA-256 (hex) of each of :attr:`hashed_sources`."""
        return {name: hashlib.sha256((self.root / name).read_bytes()).hexdigest() for name in self.hashed_sources}

    def manifest_text(self) -> str:
        """The manifest of the current sources' hashes, as the builder writes it to
        :attr:`manifest` after a successful build (tools/build_native.py)."""
        return json.dumps(self.source_hashes(), indent=1, sort_keys=True) + "\n"

    def remove_build(self) -> None:
        """Delete the manifest, then every extension file under the package directory."""
        self.manifest.unlink(missing_ok=True)
        for path in self.package_dir.rglob("*.so"):
            path.unlink()

    def problem(self) -> str | None:
        """None when the compiled modules are present and built from the current sources;
        :data:`STALE` when built from other sources; else why they are not used."""
        if os.environ.get(ENVIRONMENT_SWITCH, "") not in ("", "0"):
            return f"{ENVIRONMENT_SWITCH} is set"
        if not all(path.exists() for path in self.extension_paths()):
            return "not compiled (run `make` or `python -m tools.build_native`)"
        try:
            recorded = json.loads(self.manifest.read_text())
        except (OSError, ValueError):
            return "no build manifest (run `python -m tools.build_native`)"
        return None if recorded == self.source_hashes() else STALE

    def select(self) -> None:
        """Choose the build; warn when compiled modules exist but are older than their sources."""
        problem = self.problem()
        SELECTED[self.package] = self
        if problem is None:
            self.implementation, self.reason = "compiled", "mypyc build matches the sources"
            return
        if problem == STALE:
            problem = "the compiled modules were built from other sources"
            warnings.warn(f"{self.package}: {problem}; running the interpreted sources (rebuild with `make` or "
                          "`python -m tools.build_native`)", RuntimeWarning, stacklevel=2)
        self.implementation, self.reason = "interpreted", problem
        sys.meta_path.insert(0, _SourceFinder({f"{self.package}.{module}": self.source_path(module)
                                               for module in self.modules}))

    def describe(self) -> str:
        """``"<package> compiled"``, or ``"<package> interpreted (<reason>)"``."""
        if self.implementation == "compiled":
            return f"{self.package} compiled"
        return f"{self.package} {self.implementation} ({self.reason})"

    def module_attribute(self, name: str) -> str:
        """``IMPLEMENTATION`` and ``REASON``: the ``__getattr__`` of the declaring module."""
        if name == "IMPLEMENTATION":
            return self.implementation
        if name == "REASON":
            return self.reason
        raise AttributeError(f"module {self.library!r} has no attribute {name!r}")


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Finds the compiled modules' ``.py`` sources ahead of their extension modules."""

    def __init__(self, paths: dict[str, Path]) -> None:
        self._paths = paths

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        source = self._paths.get(fullname)
        return None if source is None else importlib.util.spec_from_file_location(fullname, source)


def describe_builds() -> str:
    """The builds selected so far, in import order: ``"firmware_ref.fixed compiled, can_io compiled"``."""
    return ", ".join(group.describe() for group in SELECTED.values()) or "no compiled group imported"
