"""Speed of the closed loop without CAN (``ladder bench loop``): plant + design controller
(``tools.core.loop.simulate``), simulated s per wall s and per CPU s, median of repeats."""
from __future__ import annotations

import argparse
import statistics
import time

from tools.bench import add_repeats


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 5, "runs of the paper scenario (median)")


def run(args: argparse.Namespace) -> int:
    bench_realtime(args.repeats)
    return 0


def bench_realtime(repeats: int = 5) -> float:
    """Print and return the median speed of the closed loop (simulated s per wall s).

    Also prints simulated s per CPU s of this process, which does not count the time
    other processes take the core away (the machine is shared).
    """
    from firmware_ref.period import TS_US  # the plant and the controller load when it runs, not for --help
    from tools.core.loop import simulate
    from tools.core.scenario import Scenario

    scenario = Scenario()
    simulated_s = simulate(scenario).t.size * TS_US * 1e-6  # also warms the caches
    wall, cpu = [], []
    for _ in range(repeats):
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        simulate(scenario)
        wall.append(simulated_s / (time.perf_counter() - wall_start))
        cpu.append(simulated_s / max(time.process_time() - cpu_start, 1e-9))
    speed = statistics.median(wall)
    print(f"closed loop (plant + design controller, {scenario.mode}/{scenario.observer}, "
          f"L = {scenario.length_m:g} m, {simulated_s:g} s simulated): {speed:.0f}x real time "
          f"(median of {repeats}; min {min(wall):.0f}x, max {max(wall):.0f}x); "
          f"{statistics.median(cpu):.0f}x per CPU second")
    return speed
