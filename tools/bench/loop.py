"""Speed of the closed loop without CAN (``ladder bench loop``): plant + fixed-point cycle
(``tools.core.loop.simulate_fixed``), plant + the cycle's C twin (``simulate_c``: the same
results bit for bit, the campaigns' ``controller = "c"``) and plant + design controller (``simulate``), on the
paper scenario (20 s simulated), as simulated s per wall s and per CPU s of this process
(the figure per core: it does not count the time other processes take the core away),
median of repeats.

The builds imported (compiled by mypyc after ``make``: firmware_ref.fixed and
plant_emulator, tools/native/groups.py) and, when anything is compiled, the interpreted
sources in a subprocess with ``LADDER_INTERPRETED=1`` (one process imports one build: ``tools.bench.interpreted_json``),
with the ratio of the two. The issue's target: the fixed-point loop at least 500x real
time per core, judged on the CPU-second figure of the imported build's faster fixed-point loop.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

from tools.bench import add_repeats, interpreted_json

#: the issue's target (#15): simulated s per CPU s of the fixed-point loop
TARGET_REAL_TIME = 500.0
#: figure label -> the tools.core.loop function it times
LOOPS = {"fixed-point": "simulate_fixed", "fixed-point C twin": "simulate_c", "design": "simulate"}
#: the loops of the fixed-point ECU (bit-identical results: the Python cycle and its C twin, tools.core.loop.SIMULATORS)
FIXED_POINT = ("fixed-point", "fixed-point C twin")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 5, "runs of the paper scenario per loop (median)")
    parser.add_argument("--json", action="store_true",
                        help="print the figures of the imported build as one JSON object instead")


def run(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps(measure(args.repeats)))
    else:
        bench_realtime(args.repeats)
    return 0


def measure(repeats: int = 5) -> dict[str, dict[str, float]]:
    """Per loop of LOOPS: median simulated s per wall s (``wall``) and per CPU s (``cpu``),
    the slowest and the fastest run per wall s, of the build imported."""
    from firmware_ref.period import TS_US  # the plant and the controllers load when it runs, not for --help
    from tools.core import loop
    from tools.core.scenario import Scenario

    scenario = Scenario()
    figures = {}
    for label, name in LOOPS.items():
        simulate = getattr(loop, name)
        simulated_s = simulate(scenario).t.size * TS_US * 1e-6  # also warms the caches
        wall, cpu = [], []
        for _ in range(repeats):
            wall_start, cpu_start = time.perf_counter(), time.process_time()
            simulate(scenario)
            wall.append(simulated_s / (time.perf_counter() - wall_start))
            cpu.append(simulated_s / max(time.process_time() - cpu_start, 1e-9))
        figures[label] = {"wall": statistics.median(wall), "cpu": statistics.median(cpu), "min": min(wall),
                          "max": max(wall), "simulated_s": simulated_s}
    return figures


def bench_realtime(repeats: int = 5) -> dict[str, dict[str, float]]:
    """Print and return the figures of :func:`measure`: the build imported and, when any
    group is compiled, the interpreted sources (key ``"<loop> interpreted"``), the ratios
    and the 500x target."""
    from tools.native.groups import GROUPS
    from tools.native.select import describe_builds

    figures = measure(repeats)
    compiled = any(group.implementation == "compiled" for group in GROUPS.values())
    interpreted = interpreted_json("loop", "--repeats", str(repeats)) if compiled else {}
    print(f"builds: {describe_builds()}")
    for label, row in list(figures.items()):
        print(f"closed loop, plant + {label} controller (paper scenario, {row['simulated_s']:g} s simulated): "
              f"{row['wall']:.0f}x real time (median of {repeats}; min {row['min']:.0f}x, max {row['max']:.0f}x), "
              f"{row['cpu']:.0f}x per CPU second")
        if label in interpreted:
            other = figures[f"{label} interpreted"] = interpreted[label]
            print(f"  interpreted sources: {other['wall']:.0f}x real time, {other['cpu']:.0f}x per CPU second; "
                  f"compiled / interpreted {row['cpu'] / other['cpu']:.1f}x (per CPU second)")
    fastest = max(FIXED_POINT, key=lambda label: figures[label]["cpu"])
    fixed = figures[fastest]["cpu"]
    print(f"target: fixed-point loop >= {TARGET_REAL_TIME:.0f}x real time per core: "
          f"{'met' if fixed >= TARGET_REAL_TIME else 'NOT met'} ({fixed:.0f}x per CPU second, {fastest}, plant "
          f"{'compiled' if compiled else 'interpreted'})")
    return figures
