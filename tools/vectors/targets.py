"""The registry of cycles that vectors are made for, how an ``--implementation``
choice (``python``, ``c`` or a harness command line) becomes something to run, and the
C harness builds (``build_c_harness``; ``cached_c_harness``: once per distinct input)."""
from __future__ import annotations

import functools
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

from filelock import FileLock

import firmware_ref
from tools.tables.files import GENERATED_DIR
from tools.vectors import controller, iir
from tools.vectors.protocol import Executable, Implementation, ImplementationError
from tools.vectors.spec import Case, CycleSpec

C_OPS_DIR = Path(firmware_ref.__file__).parent / "c"
#: the committed reference vector sets, one folder a target (docs/vectors.md, "The committed set")
COMMITTED_SETS_DIR = Path(firmware_ref.__file__).parent / "vectors"
#: the folders a C twin build includes from: the hand-written C and the generated ladder_tables.h
C_INCLUDE_FLAGS = (f"-I{C_OPS_DIR}", f"-I{GENERATED_DIR}")


def makefile_flags(makefile: Path, variable: str) -> tuple[str, ...]:
    """The words of ``VARIABLE = ...`` in ``makefile`` (a plain one-line assignment)."""
    for line in makefile.read_text().splitlines():
        name, equals, value = line.partition("=")
        if equals and name.strip() == variable:
            return tuple(value.split())
    raise ValueError(f"{makefile}: no `{variable} = ...` line")


#: the C twin's strict flags, defined once: ``STRICT`` in firmware_ref/c/Makefile
STRICT_C99 = makefile_flags(C_OPS_DIR / "Makefile", "STRICT")


@dataclass(frozen=True)
class Target:
    """A cycle under test: its spec, version, Python reference (a factory of fresh
    implementations), its cases (seed -> cases), the C harness source and the committed
    vector set (vector_set.py), if any."""

    spec: CycleSpec
    version: str
    python: Callable[[], Implementation]
    cases: Callable[[int], list[Case]]
    c_harness: Path | None = None
    committed_set: Path | None = None


#: name -> target. The name is the generator name written into the manifests, so
#: ``verify --implementation python|c`` finds a case's implementation through it.
TARGETS: dict[str, Target] = {
    "iir_lowpass": Target(iir.SPEC, iir.VERSION, iir.IirLowpass, iir.cases,
                          Path(__file__).with_name("harness_example.c")),
    "controller": Target(controller.SPEC, controller.VERSION, controller.ControllerCycle, controller.cases,
                         C_OPS_DIR / "ladder_harness.c", COMMITTED_SETS_DIR / "controller"),
}


def committed_sets() -> list[Path]:
    """The committed vector sets of the registered targets (the default of ``verify`` and
    ``regenerate``)."""
    return [target.committed_set for target in TARGETS.values() if target.committed_set is not None]


def build_c_harness(source: Path, out_dir: Path, flags: Sequence[str] = ("-O2",),
                    compiler: str = "gcc", sources: Sequence[Path] = ()) -> Path:
    """Compiles a harness with ``compiler`` (gcc or clang), strict C99 plus ``flags``, against
    fxp_ops.h and the generated tables (``sources``: further translation units linked in);
    returns the executable, named after ``source``. Raises ImplementationError when the
    compiler is missing or fails."""
    executable = Path(out_dir) / source.stem
    _compile(_compiler_path(compiler, source), (source, *sources), flags, ["-o", str(executable)])
    return executable


def cached_c_harness(source: Path, cache_dir: Path, flags: Sequence[str] = ("-O2",),
                     compiler: str = "gcc", sources: Sequence[Path] = ()) -> Path:
    """``build_c_harness`` once per distinct build: the executable lives in ``cache_dir`` under
    the hash of its inputs (the compiler's identity, ``flags`` and the preprocessed translation
    units: each source with every header and ``-include`` file it reads). Concurrent callers
    (pytest-xdist workers) share it: a file lock makes one of them compile, into a temporary
    name renamed into place, so no caller ever sees a half-written executable."""
    path = _compiler_path(compiler, source)
    units = (source, *sources)
    preprocessed = "\0".join(_compile(path, (unit,), flags, ["-E"]) for unit in units)
    digest = hashlib.sha256("\0".join([*_compiler_identity(path), *flags, preprocessed]).encode())
    folder = Path(cache_dir) / f"{source.stem}-{compiler}-{digest.hexdigest()[:16]}"
    executable = folder / source.stem
    folder.mkdir(parents=True, exist_ok=True)
    with FileLock(folder.with_suffix(".lock")):
        if not executable.exists():
            partial = folder / f".{source.stem}.partial"
            _compile(path, units, flags, ["-o", str(partial)])
            os.replace(partial, executable)
    return executable


def _compiler_path(compiler: str, source: Path) -> str:
    path = shutil.which(compiler)
    if path is None:
        raise ImplementationError(f"{compiler} not found on PATH: it compiles {source.name}; install "
                                  f"{compiler} (Debian: apt-get install {compiler}; all the C targets: bash "
                                  "tools/toolchains/install.sh)")
    return path


@functools.cache
def _compiler_identity(path: str) -> tuple[str, str]:
    """(resolved path, first line of ``--version``): a cache key part that changes with the compiler."""
    version = subprocess.run([path, "--version"], capture_output=True, text=True, check=False).stdout
    return os.path.realpath(path), version.partition("\n")[0]


def _compile(path: str, sources: Sequence[Path], flags: Sequence[str], output: Sequence[str]) -> str:
    """Runs the compiler on ``sources`` with the strict flags, ``flags`` and ``output`` (``-o FILE``
    or ``-E``); returns its standard output."""
    command = [path, *STRICT_C99, *flags, *C_INCLUDE_FLAGS, *map(str, sources), *output]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        named = ", ".join(map(str, sources))
        raise ImplementationError(f"{Path(path).name} failed on {named} (exit status {result.returncode}):"
                                  f"\n{result.stderr.strip()}")
    return result.stdout


@contextmanager
def open_implementation(choice: str, target: Target | None,
                        timeout_s: float) -> Iterator[Implementation | Executable]:
    """``python``: the target's Python reference; ``c``: its C harness, built into a
    temporary folder; anything else: a harness command line (split like a shell does,
    run without one). ``target`` may be None only for a command line."""
    if choice == "python":
        yield _registered(target, choice).python()
        return
    with ExitStack() as stack:
        if choice == "c":
            source = _registered(target, choice).c_harness
            if source is None:
                raise ImplementationError("this target has no C harness; pass the command "
                                          "line of your harness instead of 'c'")
            build_dir = stack.enter_context(tempfile.TemporaryDirectory(prefix="ladder-vectors-"))
            command, name = [str(build_c_harness(source, Path(build_dir)))], f"c ({source.name})"
        else:
            command, name = _split(choice), choice
        yield stack.enter_context(Executable(command, timeout_s, name))


def _registered(target: Target | None, choice: str) -> Target:
    if target is None:
        raise ValueError(f"'--implementation {choice}' needs a registered target")
    return target


def _split(command_line: str) -> list[str]:
    try:
        command = shlex.split(command_line)
    except ValueError as error:  # unbalanced quotes
        raise ImplementationError(f"cannot split the command line {command_line!r}: "
                                  f"{error}") from None
    if not command:
        raise ImplementationError("empty --implementation command line")
    return command
