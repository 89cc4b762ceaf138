"""The C twin built for an ARM Cortex-M4 (docs/pil.md): code size, worst-case stack,
instructions per control cycle under QEMU and the cycle time they mean at 168 MHz.

    ladder bench m4 [--vectors DIR] [--level O2] [--duration 20] [--mhz 168]

Method:

- size: ``arm-none-eabi-size`` (text, of which .rodata, data, bss in bytes) of the cycle's objects
  (``CYCLE_SOURCES``: what the firmware links) and of the whole harness image (with
  picolibc, stdio and the harness's 1.5 MB benchmark buffer in bss: not the firmware's);
- stack: the deepest call path from ``ladder_step`` (and from the harness's ``main``),
  gcc's ``-fstack-usage`` frames along gcc's ``-fcallgraph-info`` edges, library
  functions' frames from the image's disassembly (tools/pil/stack.py);
- instructions: every case of the vector folder through the counting build under
  ``qemu-system-arm -icount shift=10`` (each instruction 2^10 ns of virtual time, counted
  by SysTick around each ``ladder_step`` call, calibrated on a loop of known length:
  tools/pil/instructions.py); mean and worst per case and over all;
- cycle time: instructions x CPI / clock. CPI 1.0 is the floor of the Cortex-M4
  (single-issue, one instruction per clock at best). The ceiling CPI 2.0 assumes code
  and tables in flash behind 5 wait states at 168 MHz (an STM32F4's) with its
  prefetch and cache (ART) hiding most of them; loads 2 cycles (1 when pipelined);
  taken branches 2-4 cycles (pipeline refill); MUL/MLA/SMULL/SMLAL 1 cycle (the M4's
  single-cycle 32x32 -> 64 multiplier); 64-bit divisions in software (libgcc's
  __aeabi_ldivmod, its instructions counted). It is an estimate, not a measurement on
  silicon: QEMU counts instructions, not clock cycles.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from firmware_ref.fixed import cycle
from tools import argtypes
from tools.bench.fixed_cycle import BUS_STREAM, input_streams
from tools.errors import UserError
from tools.pil import stack
from tools.pil.build import OPT_LEVELS, SIZE, WRAPPED, build_m4, tool
from tools.pil.instructions import ICOUNT_SHIFT, TickReport, count_instructions
from tools.vectors.controller import SPEC
from tools.vectors.format import find_cases, read_case
from tools.vectors.spec import Case, VectorFormatError
from tools.vectors.targets import TARGETS

#: the controller's committed reference set (docs/vectors.md)
DEFAULT_VECTORS = TARGETS["controller"].committed_set
PERIOD_US = 10_000.0  # the 10 ms control cycle
CPI_RANGE = (1.0, 2.0)
SIZE_COLUMN_WIDTHS = (8, 9, 8, 10)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vectors", type=Path, default=DEFAULT_VECTORS, metavar="DIR",
                        help="controller vector cases whose inputs are counted (default "
                             "firmware_ref/vectors/controller)")  # fmt: skip
    parser.add_argument("--level", default="O2", choices=[level.lstrip("-") for level in OPT_LEVELS],
                        help="gcc optimization level of the build (default O2)")
    parser.add_argument("--duration", type=argtypes.positive_seconds, default=20.0, metavar="S",
                        help="simulated s of the recorded paper run whose three streams are counted (default 20)")
    parser.add_argument("--mhz", type=argtypes.finite_number(0.0, unit="MHz", exclusive_low=True), default=168.0,
                        help="the M4's clock for the estimate (default 168)")


def sizes(paths: list[Path]) -> dict[Path, tuple[int, int, int, int]]:
    """text, .rodata (part of text), data and bss bytes of each object or image (arm-none-eabi-size)."""
    size = tool(SIZE, "binutils-arm-none-eabi")
    berkeley = subprocess.run([size, *map(str, paths)], capture_output=True, text=True, check=True).stdout
    figures = {}
    for path, row in zip(paths, berkeley.splitlines()[1:]):
        text, data, bss = (int(value) for value in row.split()[:3])
        sections = subprocess.run([size, "-A", str(path)], capture_output=True, text=True, check=True).stdout
        rodata = sum(int(line.split()[1]) for line in sections.splitlines() if line.startswith(".rodata"))
        figures[path] = (text, rodata, data, bss)
    return figures


def _columns(row: tuple[int, ...]) -> str:
    return "".join(f"{value:>{width}}" for value, width in zip(row, SIZE_COLUMN_WIDTHS))


def _print_sizes(build_paths: list[Path], image: Path) -> None:
    figures = sizes([*build_paths, image])
    print(f"  {'size (bytes)':<34}" + "".join(f"{name:>{width}}" for name, width in
                                            zip(("text", ".rodata", "data", "bss"), SIZE_COLUMN_WIDTHS)))  # fmt: skip
    for path, row in figures.items():
        print(f"  {path.name:<34}{_columns(row)}")
    cycle = tuple(sum(figures[path][k] for path in build_paths) for k in range(4))
    print(f"  {'the cycle (its objects)':<34}{_columns(cycle)}")
    print("  (text includes .rodata: the cycle's tables; the image's .rodata is merged into its text)")


def _print_stack(build_su: list[Path], image: Path) -> None:
    frames, edges = stack.merged_graph(build_su, [path.with_suffix(".ci") for path in build_su], image, WRAPPED)
    for function, what in (("ladder_step", "the cycle"), ("main", "the harness")):
        path = stack.deepest_path(function, frames, edges)
        print(f"  worst-case stack of {function} ({what}): {path.total_bytes} bytes: {path.describe(frames)}")
    dynamic = sorted(name for name, frame in frames.items() if "dynamic" in frame.source)
    print(f"  frames not static (-fstack-usage): {', '.join(dynamic) or 'none'}")


def _print_counts(heading: str, reports: dict[str, TickReport], total: bool) -> tuple[float, float]:
    """One row per report (and with ``total`` one for all): cycles, mean, min, max instructions per
    cycle, where the longest was; returns the mean and the most over all."""
    width = max(len(heading), *map(len, reports)) + 2
    print(f"    {heading:<{width}}{'cycles':>8}{'mean':>9}{'min':>9}{'max':>9}  longest at cycle")
    for name, report in reports.items():
        print(f"    {name:<{width}}{report.cycles:>8}{report.mean_instructions:>9.0f}{report.min_instructions:>9.0f}"
              f"{report.max_instructions:>9.0f}  {report.max_cycle}")  # fmt: skip
    cycles = sum(report.cycles for report in reports.values())
    mean = sum(report.mean_instructions * report.cycles for report in reports.values()) / cycles
    worst_name, worst = max(reports.items(), key=lambda item: item[1].max_instructions)
    if total:
        print(f"    {'all':<{width}}{cycles:>8}{mean:>9.0f}"
              f"{min(report.min_instructions for report in reports.values()):>9.0f}{worst.max_instructions:>9.0f}"
              f"  {worst_name}, cycle {worst.max_cycle}")  # fmt: skip
    return mean, worst.max_instructions


def _print_cycle_time(label: str, instructions: float, mhz: float) -> None:
    low, high = (instructions * cpi / mhz for cpi in CPI_RANGE)
    print(f"  cycle time at {mhz:g} MHz, {label}: {instructions:.0f} instructions x CPI "
          f"{CPI_RANGE[0]:g}..{CPI_RANGE[1]:g} = {low:.1f}..{high:.1f} us = "
          f"{100 * low / PERIOD_US:.2f}..{100 * high / PERIOD_US:.2f} % of the 10 ms period")  # fmt: skip


def paper_run_cases(duration_s: float) -> dict[str, Case]:
    """The three streams of ``ladder bench cycle`` (a recorded paper run: length and load as
    recorded, new every 10th cycle as on the bus, held), full law and MIMO observer."""
    params = {"law": cycle.LAW_FULL, "observer": cycle.OBSERVER_MIMO}
    return {label: Case(f"paper_run_{index}", label, params, [tuple(row) for row in inputs])
            for index, (label, inputs) in enumerate(input_streams(duration_s).items())}  # fmt: skip


def run(args: argparse.Namespace) -> int:
    try:
        vectors = [read_case(path) for path in find_cases([args.vectors])]
    except VectorFormatError as error:
        print(f"ladder bench m4: error: {error} (pass --vectors DIR, a folder of controller cases, or "
              "restore firmware_ref/vectors/controller)", file=sys.stderr)  # fmt: skip
        return 2
    streams = paper_run_cases(args.duration)
    try:
        build = build_m4(f"-{args.level}")
        print(f"M4 build -{args.level}: {build.harness} (arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb "
              "-mfloat-abi=soft, picolibc; docs/pil.md)")  # fmt: skip
        _print_sizes(list(build.cycle_objects), build.harness)
        _print_stack(list(build.stack_usage_files), build.harness)
        cases = {vector.case.name: count_instructions(build.counting_harness, vector.spec, vector.case)
                 for vector in vectors}  # fmt: skip
        runs = {label: count_instructions(build.counting_harness, SPEC, case) for label, case in streams.items()}
    except UserError as error:
        print(f"ladder bench m4: error: {error}", file=sys.stderr)
        return error.exit_code
    print(f"  instructions per ladder_step (QEMU -icount shift={ICOUNT_SHIFT}, SysTick, "
          f"{next(iter(cases.values())).ticks_per_instruction:.3f} ticks per instruction):")  # fmt: skip
    cases_mean, cases_most = _print_counts("vector case", cases, total=True)
    _print_counts(f"paper run of {args.duration:g} s (full law, MIMO observer)", runs, total=False)
    _print_cycle_time("worst (vector cases)", cases_most, args.mhz)
    _print_cycle_time("mean (vector cases)", cases_mean, args.mhz)
    _print_cycle_time("mean (paper run, bus stream)", runs[BUS_STREAM].mean_instructions, args.mhz)
    return 0
