"""The registry of cycles that vectors are made for, and how an ``--implementation``
choice (``python``, ``c`` or a harness command line) becomes something to run."""
from __future__ import annotations

import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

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


def build_c_harness(source: Path, out_dir: Path, flags: Sequence[str] = ("-O2",)) -> Path:
    """Compiles a harness with gcc, strict C99 plus ``flags``, against fxp_ops.h and the
    generated tables; returns the executable. Raises ImplementationError when gcc is
    missing or fails."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise ImplementationError("gcc not found on PATH: '--implementation c' compiles "
                                  f"{source.name}; install gcc (Debian: apt-get install gcc) "
                                  "or pass the path of a built harness")
    executable = Path(out_dir) / source.stem
    command = [gcc, *STRICT_C99, *flags, *C_INCLUDE_FLAGS, str(source), "-o", str(executable)]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise ImplementationError(f"gcc failed on {source} (exit status {result.returncode}):"
                                  f"\n{result.stderr.strip()}")
    return executable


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
