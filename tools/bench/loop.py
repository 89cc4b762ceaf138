"""Speed of the closed loop without CAN (``ladder bench loop``): plant + design controller
(``tools.core.loop.bench_realtime``), simulated s per wall s and per CPU s, median of repeats."""
from __future__ import annotations

import argparse

from tools.bench import add_repeats
from tools.core.loop import bench_realtime


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 5, "runs of the paper scenario (median)")


def run(args: argparse.Namespace) -> int:
    bench_realtime(args.repeats)
    return 0
