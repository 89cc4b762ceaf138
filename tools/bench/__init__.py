"""Print speed figures: ``ladder bench NAME [options]`` runs one benchmark, ``ladder bench`` all.

Each benchmark is a module of this package (``BENCHMARKS``: name -> module, one line)
with ``add_arguments(parser)`` (its options, each with a default) and ``run(args) -> int``
(prints its figures, the targets it checks as met or NOT met; its exit code is that of the run,
non-zero only when the run itself failed, e.g. a real-time HIL run). Only the chosen
benchmark's module is imported (``tools.commands``); ``ladder bench`` runs every one
with its defaults. ``python -m tools.bench NAME`` is the same without the ``ladder``
command (one process, one build: ``ladder bench cycle`` runs ``fixed-cycle`` so, with
the interpreted sources).

Benchmarks are commands that print figures, not timed tests: on a shared, noisy
machine compare figures as ratios from the same run. Timings use :func:`timings`
(wall seconds of each repeat) and :func:`median_of`.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

from tools import argtypes, progress
from tools.commands import CommandTable, add_commands, load_command

#: name -> (module, one-line help); each module prints its own figures.
BENCHMARKS: CommandTable = {
    "cli": ("tools.bench.cli", "start-up of `ladder --help` and `ladder VERB --help`, CPU s above `python -c pass`"),
    "loop": ("tools.bench.loop", "plant + fixed-point cycle / design controller, x real time (compiled, interpreted)"),
    "plant": ("tools.bench.plant", "plant emulator + sensors, us per 10 ms cycle (compiled, interpreted); beam modal sets"),
    "ops": ("tools.bench.ops", "fixed-point operators, ns per call"),
    "fixed-cycle": ("tools.bench.fixed_cycle", "fixed-point cycle in Python (the imported build), cycles/s"),
    "cycle": ("tools.bench.cycle", "fixed-point cycle: Python (compiled, interpreted) and the C twin, cycles/s"),
    "codec": ("tools.bench.codec", "raw CAN codec vs cantools, frames/s"),
    "ecu": ("tools.bench.ecu", "the C ECU node (firmware_ref/c/ecu) against the Python ECU node in lock-step"),
    "hil": ("tools.bench.hil", "lock-step closed loop over the virtual bus, simulated s per wall s"),
    "trace": ("tools.bench.trace", "trace report and decode against cantools decode and a python-can loop: wall, peak RSS"),
    "trace-control": ("tools.bench.trace_control", "control report, figures and replay of a recorded lock-step trace"),
    "vectors": ("tools.bench.vectors", "test vectors: write, read, verify in process and through harnesses, cycles/s"),
    "campaign": ("tools.bench.campaign", "a small campaign serially and on local dask clusters of 1 and 2 workers, runs/s"),
    "m4": ("tools.bench.m4", "the C twin on a Cortex-M4 (QEMU): size, worst-case stack, instructions and time per cycle"),
}


def timings(repeats: int, action: Callable[[], object]) -> list[float]:
    """Wall seconds of each of ``repeats`` calls of ``action``."""
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        seconds.append(time.perf_counter() - start)
    return seconds


def median_of(repeats: int, action: Callable[[], object]) -> float:
    """Median wall seconds of ``repeats`` calls of ``action``."""
    return statistics.median(timings(repeats, action))


def best_rate(count: int, repeats: int, action: Callable[[], object]) -> float:
    """``count`` (frames, cycles, ...) per second of the fastest of ``repeats`` calls of ``action``."""
    return count / min(timings(repeats, action))


def interpreted_json(name: str, *options: str) -> Any:
    """The figures of ``python -m tools.bench NAME OPTIONS --json`` (its last line of output, JSON)
    run on the interpreted sources: a subprocess with LADDER_INTERPRETED=1 (one process
    imports one build), for a benchmark to print beside those of the compiled build."""
    from tools.native.select import ENVIRONMENT_SWITCH

    result = subprocess.run([sys.executable, "-m", "tools.bench", name, *options, "--json"],
                            env={**os.environ, ENVIRONMENT_SWITCH: "1"}, capture_output=True, text=True, check=True,
                            timeout=1200)
    return json.loads(result.stdout.splitlines()[-1])


#: a ``type=`` function for a repeat or size count: a whole number >= 1
positive_count = argtypes.whole_number(1)

def add_repeats(parser: argparse.ArgumentParser, default: int, what: str = "runs per figure (median)") -> None:
    """The ``--repeats N`` option every benchmark has (N >= 1)."""
    parser.add_argument("--repeats", type=positive_count, default=default, metavar="N", help=f"{what} (default {default})")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    progress.add_quiet_argument(parser)
    add_commands(parser, BENCHMARKS, dest="bench", metavar="NAME", entry="run", target="_bench_run",
                 required=False)
    for action in parser._actions:  # `ladder bench NAME --quiet` as well as `ladder bench --quiet NAME`
        if isinstance(action, argparse._SubParsersAction):
            for benchmark in action.choices.values():
                progress.add_quiet_argument(benchmark, default=argparse.SUPPRESS)


def main(args: argparse.Namespace) -> int:
    """One benchmark, or every one with its defaults under a bar of benchmarks on stderr
    (``tools.progress``); the worst exit code."""
    if args.bench is not None:
        return int(args._bench_run(args) or 0)
    worst = 0
    quiet = progress.is_quiet(args)
    with progress.bar(total=len(BENCHMARKS), desc="ladder bench", unit="benchmark", quiet=quiet) as shown:
        for name, (module_name, _) in BENCHMARKS.items():
            shown.set_postfix_str(name)
            print(f"== ladder bench {name}", flush=True)
            parser = argparse.ArgumentParser(prog=f"ladder bench {name}")
            run = load_command(module_name, parser, "run")
            progress.add_quiet_argument(parser)
            worst = max(worst, int(run(parser.parse_args(["--quiet"] if quiet else [])) or 0))
            print()
            shown.update(1)
    return worst
