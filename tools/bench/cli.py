"""Start-up cost of the ``ladder`` command (``ladder bench cli``): CPU seconds of
``ladder --help`` and of ``ladder VERB --help`` for every verb, each in a fresh
interpreter (``python -m tools.cli ...``), against ``python -c pass``.

Each figure is the median over ``--repeats`` runs of the child's user + system CPU time
(``resource.getrusage(RUSAGE_CHILDREN)`` around it: other jobs on the machine do not
count), printed with its difference to ``python -c pass`` and their ratio. The target
(issue 11): at most :data:`TARGET_ABOVE_S` above ``python -c pass``.
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

from tools.bench import add_repeats
from tools.cli import VERBS

ROOT = Path(__file__).resolve().parents[2]
TARGET_ABOVE_S = 0.3


def child_cpu_s(command: list[str]) -> float:
    """User + system CPU seconds of one run of ``command`` (a child process)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(command, cwd=ROOT, env={**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}, stdout=subprocess.DEVNULL, check=True, timeout=120)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def bench_cli(repeats: int = 7) -> dict[str, float]:
    """Print and return the median CPU seconds per command (``"python -c pass"``,
    ``"ladder --help"``, ``"ladder VERB --help"``); the commands take turns in each repeat."""
    commands = {"python -c pass": [sys.executable, "-c", "pass"],
                "ladder --help": [sys.executable, "-m", "tools.cli", "--help"],
                **{f"ladder {verb} --help": [sys.executable, "-m", "tools.cli", verb, "--help"] for verb in VERBS}}
    samples: dict[str, list[float]] = {label: [] for label in commands}
    for _ in range(repeats):
        for label, command in commands.items():
            samples[label].append(child_cpu_s(command))
    figures = {label: statistics.median(values) for label, values in samples.items()}
    baseline = figures["python -c pass"]
    print(f"start-up CPU time (user + system, median of {repeats}), against python -c pass ({baseline:.3f} s):")
    for label, seconds in figures.items():
        above = seconds - baseline
        verdict = "" if label == "python -c pass" else (" ok" if above <= TARGET_ABOVE_S else " ABOVE TARGET")
        print(f"  {label:<24} {seconds:6.3f} s  (+{above:.3f} s, {seconds / baseline:5.1f}x){verdict}")
    worst = max(seconds - baseline for label, seconds in figures.items())
    print(f"target: at most {TARGET_ABOVE_S} s above python -c pass: {'met' if worst <= TARGET_ABOVE_S else 'NOT met'}")
    return figures


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 7, "runs of each command (median)")


def run(args: argparse.Namespace) -> int:
    bench_cli(args.repeats)
    return 0
