"""Speed of the fixed-point cycle in Python (firmware_ref.fixed.cycle) and of its C twin
(firmware_ref/c/ladder_cycle.c), cycles per second, in one run.

The inputs are recorded once from a closed-loop run of the paper scenario (raw sensor
integers as the plant gives them, 60 s = 6000 cycles) and replayed, without the plant,
through a fresh state: in Python by ``tools.bench.fixed_cycle.cycles_per_second`` (the
build imported, compiled by mypyc after ``make``, and the interpreted sources in a
subprocess with ``LADDER_INTERPRETED=1``), in C
by the harness's benchmark mode (``ladder_harness --bench``, built with gcc -O2 and -O3;
fxp_ops.h forces its operators inline, so plain -O2 inlines them; timed inside the C
program with clock_gettime around the loop over the recorded stream). The three streams
of ``tools.bench.fixed_cycle.input_streams``: length and load as recorded (noise changes
them every cycle, so the schedule is interpolated every cycle: the worst case), new every
10th cycle (as latched from the bus, where LengthLoad comes every 100 ms) and held.

Run ``ladder bench cycle [--repeats N] [--c-repeats M]``; prints medians (C:
over 5 rounds of M replays, the builds interleaved), the C -O2 / Python ratio and the
issues' targets, met or not per build: Python 1e5 and C 1e7 cycles/s on the bus stream, C 5e6
with the schedule interpolated every cycle (judged on -O2, the firmware's build; -O3 printed too).
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
from pathlib import Path

import firmware_ref
from firmware_ref.fixed import cycle
from firmware_ref.fixed.cycle import Inputs
from tools.bench import add_repeats, interpreted_json
from tools.native.groups import FIXED
from tools.bench.fixed_cycle import BUS_STREAM, cycles_per_second, input_streams
from tools.vectors.controller import SPEC
from tools.vectors.format import format_row
from tools.vectors.targets import build_c_harness

HARNESS = Path(firmware_ref.__file__).parent / "c" / "ladder_harness.c"
MAX_C_REPEATS = 64  # ladder_harness.c MAX_BENCH_REPEATS
C_ROUNDS = 5
DURATION_S = 60.0  # the recorded paper run: 6000 cycles
PYTHON_TARGET, C_TARGET = 1e5, 1e7  # issue 3, cycles/s, on the bus stream
INTERPOLATED_STREAM = "schedule interpolated every cycle"
C_INTERPOLATED_TARGET = 5e6  # issue 13, cycles/s, the schedule interpolated every cycle
#: label -> gcc flags
C_BUILDS = {"-O2": ("-O2",), "-O3": ("-O3",)}


def c_cycles_per_second(executable: Path, inputs: list[Inputs], repeats: int) -> list[float]:
    """Cycles per second of ``repeats`` replays of ``inputs`` inside the C harness."""
    text = "".join(format_row(SPEC.inputs, row) + "\n" for row in inputs)
    result = subprocess.run([str(executable), "--bench", str(repeats), str(cycle.LAW_FULL),
                             str(cycle.OBSERVER_MIMO)], input=text, capture_output=True, text=True,
                            check=True, timeout=600)
    label, *speeds = result.stdout.splitlines()[0].split()
    if label != "cycles_per_second" or len(speeds) != repeats:
        raise RuntimeError(f"unexpected benchmark output from {executable}: {result.stdout!r}")
    return [float(speed) for speed in speeds]


def interpreted_cycles_per_second(repeats: int) -> dict[str, float]:
    """Median cycles per second per stream of the interpreted sources (``interpreted_json``)."""
    return interpreted_json("fixed-cycle", "--repeats", str(repeats), "--duration", repr(DURATION_S))


def bench_c_cycle(repeats: int = 7, c_repeats: int = 31) -> dict[str, dict[str, float]]:
    """Print and return the median cycles per second per stream: Python as imported
    (compiled after ``make``), the interpreted sources, and C per build, with the ratio
    C -O2 / Python and the issue's targets."""
    streams = input_streams(DURATION_S)
    interpreted = interpreted_cycles_per_second(repeats) if FIXED.implementation == "compiled" else None
    figures = {}
    with tempfile.TemporaryDirectory(prefix="bench-c-cycle-") as build_dir:
        executables = {}
        for index, (label, flags) in enumerate(C_BUILDS.items()):
            folder = Path(build_dir) / str(index)
            folder.mkdir()
            executables[label] = build_c_harness(HARNESS, folder, flags)
        for label, inputs in streams.items():
            row = {"python": statistics.median(cycles_per_second(inputs, repeats))}
            row["python interpreted"] = row["python"] if interpreted is None else interpreted[label]
            speeds: dict[str, list[float]] = {build: [] for build in executables}
            for _ in range(C_ROUNDS):  # builds interleaved: they see the same load from other jobs
                for build, executable in executables.items():
                    speeds[build] += c_cycles_per_second(executable, inputs, c_repeats)
            row |= {build: statistics.median(values) for build, values in speeds.items()}
            row["ratio"] = row["-O2"] / row["python"]
            figures[label] = row
            c_text = ", ".join(f"C {build} {row[build]:,.0f}" for build in C_BUILDS)
            python_text = (f"Python {FIXED.implementation} {row['python']:,.0f}" if interpreted is None else
                           f"Python compiled {row['python']:,.0f} (interpreted {row['python interpreted']:,.0f})")
            print(f"{label} ({len(inputs)} cycles): {python_text}, {c_text} cycles/s "
                  f"(medians of {repeats} / {C_ROUNDS} x {c_repeats} replays); C -O2 / Python {row['ratio']:,.0f}x")
    bus, interpolated = figures[BUS_STREAM], figures[INTERPOLATED_STREAM]
    print(f"targets, on the bus stream: Python ({FIXED.implementation}) >= {PYTHON_TARGET:,.0f}: "
          f"{_verdict(bus['python'], PYTHON_TARGET)}; C >= {C_TARGET:,.0f}: {_c_verdicts(bus, C_TARGET)}; "
          f"interpolated every cycle: C >= {C_INTERPOLATED_TARGET:,.0f}: "
          f"{_c_verdicts(interpolated, C_INTERPOLATED_TARGET)} (judged on -O2, the firmware's build)")
    return figures


def _verdict(figure: float, target: float) -> str:
    return "met" if figure >= target else "NOT met"


def _c_verdicts(row: dict[str, float], target: float) -> str:
    """The verdict of each C build on ``target`` cycles/s: "-O2 met, -O3 NOT met"."""
    return ", ".join(f"{build} {_verdict(row[build], target)}" for build in C_BUILDS)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 7, "Python replays per figure")
    parser.add_argument("--c-repeats", type=int, default=31, choices=range(1, MAX_C_REPEATS + 1),
                        metavar=f"1..{MAX_C_REPEATS}", help="C replays per figure (default 31)")


def run(args: argparse.Namespace) -> int:
    bench_c_cycle(args.repeats, args.c_repeats)
    return 0
