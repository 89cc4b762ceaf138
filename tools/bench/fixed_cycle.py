"""Speed of the Python fixed-point cycle (firmware_ref.fixed.cycle.step), cycles per second.

The inputs are recorded once from a closed-loop run of the paper scenario (raw sensor
integers as the plant gives them), then replayed through a fresh state, timed without
the plant. Three figures: length and load as recorded (the sensor noise changes them
every cycle, so the schedule is interpolated every cycle: the worst case), new every
10th cycle (as the ECU latches them from the LengthLoad frame, 100 ms period: the bus
case) and held at their first values (the schedule interpolated once).

Run ``ladder bench fixed-cycle [--repeats N] [--duration S] [--json]``; prints the
medians of the imported build (compiled by mypyc after ``make``; ``LADDER_INTERPRETED=1``
for the interpreted sources).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

from firmware_ref.fixed import cycle
from firmware_ref.fixed.cycle import Inputs
from tools import argtypes
from tools.bench import add_repeats
from tools.core.loop import simulate_fixed
from tools.core.scenario import Scenario
from tools.native.groups import FIXED


def recorded_inputs(scenario: Scenario | None = None) -> list[Inputs]:
    """The cycle's inputs of one closed-loop run of ``scenario`` (default: the paper's)."""
    inputs: list[Inputs] = []

    def keep(k: int, cycle_inputs: Inputs) -> Inputs:
        inputs.append(cycle_inputs)
        return cycle_inputs

    simulate_fixed(scenario or Scenario(), tamper=keep)
    return inputs


def cycles_per_second(inputs: list[Inputs], repeats: int) -> list[float]:
    """Cycles per second of ``repeats`` replays of ``inputs``, each from a fresh state."""
    speeds = []
    step = cycle.step
    for _ in range(repeats):
        state = cycle.initial_state()
        start = time.perf_counter()
        for cycle_inputs in inputs:
            state, _ = step(state, cycle_inputs)
        speeds.append(len(inputs) / (time.perf_counter() - start))
    return speeds


#: the stream the targets are judged on: length and load as the ECU latches them from the bus
BUS_STREAM = "length and load new every 10th cycle (LengthLoad's 100 ms on the bus)"


def input_streams(duration_s: float) -> dict[str, list[Inputs]]:
    """The benchmark streams of a paper run of ``duration_s``: as recorded (the no-bus
    simulation's noise changes length and load every cycle: the worst case), as on the bus
    (each value held for the 10 cycles of the LengthLoad frame's period), and held at
    their first values."""
    varying = recorded_inputs(Scenario(duration_s=duration_s))
    first = varying[0]
    on_bus = [inputs._replace(length=varying[k - k % 10].length, load=varying[k - k % 10].load)
              for k, inputs in enumerate(varying)]
    held = [inputs._replace(length=first.length, load=first.load) for inputs in varying]
    return {"schedule interpolated every cycle": varying, BUS_STREAM: on_bus, "length and load held": held}


def bench_fixed_cycle(repeats: int = 7, duration_s: float = 20.0, quiet: bool = False) -> dict[str, float]:
    """Print (unless ``quiet``) and return the median cycles per second per stream, of the
    build of firmware_ref.fixed that is imported (FIXED.implementation)."""
    figures = {}
    for label, inputs in input_streams(duration_s).items():
        speeds = cycles_per_second(inputs, repeats)
        figures[label] = statistics.median(speeds)
        if not quiet:
            print(f"fixed-point cycle ({FIXED.implementation}), {label}: {figures[label]:,.0f} cycles/s "
                  f"(median of {repeats} x {len(inputs)} cycles; min {min(speeds):,.0f}, max {max(speeds):,.0f})")
    return figures


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 7, "replays per figure")
    parser.add_argument("--duration", type=argtypes.positive_seconds, default=20.0, metavar="S", help="simulated s of the recorded run (default 20)")
    parser.add_argument("--json", action="store_true", help="print the medians as one JSON object instead")


def run(args: argparse.Namespace) -> int:
    result = bench_fixed_cycle(args.repeats, args.duration, quiet=args.json)
    if args.json:
        print(json.dumps(result))
    return 0
