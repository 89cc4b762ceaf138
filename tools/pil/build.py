"""The Cortex-M4 build of the C twin's vector harness and the QEMU command that runs it
(processor-in-the-loop without hardware, docs/pil.md).

``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=soft`` with the C twin's STRICT
flags compiles the cycle's sources (``CYCLE_SOURCES`` of firmware_ref/c/Makefile, unchanged,
with ``-fstack-usage -fcallgraph-info=su``) and the harness (``ladder_harness.c``, unchanged,
``-DLADDER_HARNESS_LINKED``, with ``m4/m4_port.h`` force-included), links them against
picolibc (crt0 with semihosting's command line and exit, picolibc.ld with the MPS2 AN386
memory map) and ``m4/m4_support.c`` (stdin and stdout over semihosting) into
``build/m4/<level>/ladder_harness.elf``; the counting build adds ``m4/cycle_counter.c``
around ``ladder_step`` (``--wrap``). ``python -m tools.pil.build [O2]`` builds and prints
the ``--implementation`` command line for ``ladder vectors verify``.
"""
from __future__ import annotations

import argparse
import shlex
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tools.errors import UserError
from tools.testtier import REPO_ROOT
from tools.vectors.targets import C_INCLUDE_FLAGS, C_OPS_DIR, STRICT_C99, makefile_flags

M4_DIR = C_OPS_DIR / "m4"
BUILD_DIR = REPO_ROOT / "build" / "m4"
INSTALLER = "tools/pil/install.sh"
GCC, SIZE, QEMU = "arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm"
#: the controller is integer-only: the soft-float ABI (no FPU instruction, runs on an M4 without FPU)
CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft")
#: picolibc's headers and libraries (compile and link)
PICOLIBC_SPECS = "--specs=picolibc.specs"
#: picolibc's crt0 that takes argv from semihosting and exits through it; its semihosting library
PICOLIBC_LINK_FLAGS = (PICOLIBC_SPECS, "--crt0=semihost", "--oslib=semihost")
#: the MPS2 AN386 board (QEMU -M mps2-an386): 4 MiB code SRAM at 0, 4 MiB data SRAM at 0x20000000,
#: given to picolibc.ld as its symbols; the stack at the top of RAM, 16 KiB reserved for it (the
#: harness's deepest path takes under 8 KiB, `ladder bench m4`; picolibc's default is 2 KiB)
MEMORY_MAP = {"__flash": 0x00000000, "__flash_size": 0x400000, "__ram": 0x20000000, "__ram_size": 0x400000,
              "__stack_size": 0x4000}
OPT_LEVELS = ("-O0", "-O1", "-O2", "-O3", "-Os")
CYCLE_SOURCES = makefile_flags(C_OPS_DIR / "Makefile", "CYCLE_SOURCES")
HARNESS_SOURCE = C_OPS_DIR / "ladder_harness.c"
#: QEMU's machine: no display, monitor or UART
QEMU_MACHINE = ("-M", "mps2-an386", "-cpu", "cortex-m4", "-display", "none", "-monitor", "none", "-serial", "none")
#: semihosting on, the guest's file calls on the host's files (stdin, stdout: m4/m4_support.c)
SEMIHOSTING = "enable=on,target=native"
EXIT_ENVIRONMENT = 3


class ToolchainError(UserError):
    """The build or QEMU failed (exit 3); the message says where."""

    def __init__(self, message: str) -> None:
        super().__init__(message, exit_code=EXIT_ENVIRONMENT)


class ToolchainMissing(ToolchainError):
    """The ARM toolchain, picolibc or QEMU is not installed; the message names the installer."""


@dataclass(frozen=True)
class M4Build:
    """One optimization level's build: the harness, its counting twin, the cycle's objects
    and the objects linked into the harness (each with its ``-fstack-usage`` .su and
    ``-fcallgraph-info`` .ci file beside it)."""

    opt_level: str
    harness: Path
    counting_harness: Path
    cycle_objects: tuple[Path, ...]
    linked_objects: tuple[Path, ...]

    @property
    def stack_usage_files(self) -> tuple[Path, ...]:
        """The .su files of the harness image's objects."""
        return tuple(obj.with_suffix(".su") for obj in self.linked_objects)


def tool(name: str, package: str) -> str:
    """The path of ``name`` on PATH; :class:`ToolchainMissing` names the installer if it is missing."""
    path = shutil.which(name)
    if path is None:
        raise ToolchainMissing(f"{name} not found: run 'bash {INSTALLER}' as root "
                             f"(or apt-get install {package}), then 'make test-pil'")  # fmt: skip
    return path


def _compile(gcc: str, arguments: Sequence[str], what: str) -> None:
    done = subprocess.run([gcc, *arguments], capture_output=True, text=True, check=False)
    if done.returncode == 0:
        return
    if "cannot read spec file 'picolibc.specs'" in done.stderr:
        raise ToolchainMissing(f"picolibc for arm-none-eabi is missing ({done.stderr.strip().splitlines()[0]}): "
                             f"run 'bash {INSTALLER}' as root (or apt-get install picolibc-arm-none-eabi)")
    raise ToolchainError(f"{GCC} failed on {what} (exit status {done.returncode}):\n{done.stderr.strip()}")


def _level_dir(opt_level: str, build_dir: Path) -> Path:
    if opt_level not in OPT_LEVELS:
        raise UserError(f"optimization level {opt_level!r} is not one of {', '.join(OPT_LEVELS)}")
    out = build_dir / opt_level.lstrip("-")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _compile_flags(opt_level: str) -> tuple[str, ...]:
    """The C twin's strict C99 at ``opt_level`` for the M4 (the picolibc specs and CPU come with LINK_FLAGS)."""
    return (*STRICT_C99, opt_level, *C_INCLUDE_FLAGS)


#: functions m4_support.c replaces (-Wl,--wrap=NAME: calls of NAME land in __wrap_NAME)
WRAPPED = ("fgets",)
#: picolibc's start-up and semihosting, the board's memory map, m4_support.c's standard fgets
LINK_FLAGS = (*PICOLIBC_LINK_FLAGS, *CPU_FLAGS,
              *(f"-Wl,--defsym={name}={value:#x}" for name, value in MEMORY_MAP.items()),
              *(f"-Wl,--wrap={name}" for name in WRAPPED))  # fmt: skip


def build_m4(opt_level: str = "-O2", build_dir: Path = BUILD_DIR) -> M4Build:
    """Compile and link the M4 harness and its counting twin at ``opt_level`` into
    ``build_dir/<level>``; :class:`ToolchainMissing` when the toolchain is missing,
    :class:`ToolchainError` when it fails."""
    out = _level_dir(opt_level, build_dir)
    gcc = tool(GCC, "gcc-arm-none-eabi")
    objects: dict[str, Path] = {}
    # object stem -> (source, its own flags)
    sources: dict[str, tuple[Path, tuple[str, ...]]] = {
        Path(name).stem: (C_OPS_DIR / name, ()) for name in CYCLE_SOURCES
    }
    sources["ladder_harness"] = (HARNESS_SOURCE, ("-DLADDER_HARNESS_LINKED", "-include", str(M4_DIR / "m4_port.h")))
    sources["m4_support"] = (M4_DIR / "m4_support.c", ())
    sources["cycle_counter"] = (M4_DIR / "cycle_counter.c", ())
    for stem, (source, extra) in sources.items():
        objects[stem] = out / f"{stem}.o"
        _compile(gcc, [PICOLIBC_SPECS, *CPU_FLAGS, *_compile_flags(opt_level), *extra, "-fstack-usage",
                       "-fcallgraph-info=su", "-c", str(source), "-o", str(objects[stem])], str(source))  # fmt: skip
    cycle_objects = tuple(objects[Path(name).stem] for name in CYCLE_SOURCES)
    linked = (objects["ladder_harness"], *cycle_objects, objects["m4_support"])
    harness, counting = out / "ladder_harness.elf", out / "ladder_harness_counting.elf"
    _compile(gcc, [*LINK_FLAGS, *map(str, linked), "-o", str(harness)], f"the link of {harness.name}")
    _compile(gcc, [*LINK_FLAGS, "-Wl,--wrap=ladder_step", *map(str, linked), str(objects["cycle_counter"]),
                   "-o", str(counting)], f"the link of {counting.name}")  # fmt: skip
    return M4Build(opt_level, harness, counting, cycle_objects, linked)


def build_m4_single(source: Path, opt_level: str = "-O2", build_dir: Path = BUILD_DIR) -> Path:
    """A harness that is one translation unit (``tools/vectors/harness_example.c``: it holds
    its cycle) built for the M4 with m4_support.c at ``opt_level``; its ELF."""
    out = _level_dir(opt_level, build_dir)
    elf = out / f"{source.stem}.elf"
    _compile(tool(GCC, "gcc-arm-none-eabi"), [*_compile_flags(opt_level), *LINK_FLAGS, str(source),
                                              str(M4_DIR / "m4_support.c"), "-o", str(elf)], str(source))  # fmt: skip
    return elf


def qemu_command(elf: Path, icount_shift: int | None = None, arguments: Sequence[str] = ()) -> list[str]:
    """The QEMU command that runs ``elf`` with its stdin and stdout on QEMU's own, its exit
    status QEMU's; ``icount_shift``: each instruction takes 2^shift ns of virtual time
    (``-icount shift=N``); ``arguments``: the program's argv[1:], as semihosting's ``arg=``
    (picolibc's crt0 puts a placeholder in argv[0]; without ``arg=`` QEMU passes the ELF's
    path as argv[1], which the harness ignores)."""
    semihosting = SEMIHOSTING + "".join(f",arg={argument.replace(',', ',,')}" for argument in arguments)
    command = [tool(QEMU, "qemu-system-arm"), *QEMU_MACHINE, "-semihosting-config", semihosting]
    if icount_shift is not None:
        command += ["-icount", f"shift={icount_shift}"]
    return [*command, "-kernel", str(elf)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.pil.build", description=__doc__.split("\n\n")[0])
    parser.add_argument("level", nargs="?", default="O2", choices=[level.lstrip("-") for level in OPT_LEVELS],
                        help="gcc optimization level, -LEVEL (default O2)")
    args = parser.parse_args(argv)
    try:
        build = build_m4(f"-{args.level}")
        command = shlex.join(qemu_command(build.harness))
    except UserError as error:
        print(f"python -m tools.pil.build: error: {error}", file=sys.stderr)
        return error.exit_code
    print(f"built {build.harness} and {build.counting_harness.name}")
    print(f"ladder vectors verify DIR --implementation {shlex.quote(command)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
