"""Print speed figures: each benchmark reports medians over repeats in one run.

Benchmarks are commands that print figures, not timed tests: on a shared, noisy
machine compare figures as ratios from the same run.
"""
from __future__ import annotations

import argparse
import importlib

#: name -> (module, function, help); each function prints its own figures.
BENCHMARKS: dict[str, tuple[str, str, str]] = {
    "loop": ("tools.core.loop", "bench_realtime", "plant + design controller, simulated s per wall s"),
    "ops": ("tools.bench_fixed_ops", "bench_ops", "fixed-point operators, ns per call"),
    "cycle": ("tools.bench_c_cycle", "bench_c_cycle",
              "fixed-point cycle: Python (compiled, interpreted) and the C twin, cycles/s"),
    "codec": ("tools.bench_codec", "bench_codec", "raw CAN codec vs cantools, frames/s"),
    "hil": ("tools.bench_hil", "bench_lockstep", "lock-step closed loop over the virtual bus, simulated s per wall s"),
    "trace": ("tools.trace.bench", "bench_trace", "1,000,000-frame candump log: decode vs cantools, memory"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "names", nargs="*", metavar="NAME", choices=[[], *BENCHMARKS],
        help="benchmarks to run (default: all): " + ", ".join(
            f"{name} ({text})" for name, (_, _, text) in BENCHMARKS.items()),
    )


def main(args: argparse.Namespace) -> int:
    for name in args.names or list(BENCHMARKS):
        module_name, function_name, _ = BENCHMARKS[name]
        getattr(importlib.import_module(module_name), function_name)()
        print()
    return 0
