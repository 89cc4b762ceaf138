"""Speed of the vector machinery, in cycles per second, on one example case.

    ladder bench vectors [--cycles 20000] [--repeats 3]

Prints the best of ``--repeats`` runs for writing a case, reading (validating) it, and
verifying the case read beforehand: in process, through the C harness and through the
Python reference harness (process start and, for C, compilation excluded).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from tools.bench import add_repeats, best_rate, positive_count
from tools.vectors.engine import verify
from tools.vectors.format import Case, Provenance, read_case, write_case
from tools.vectors.iir import ALPHA_1_HZ, IirLowpass
from tools.vectors.protocol import Executable, run_case
from tools.vectors.targets import TARGETS, build_c_harness


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cycles", type=positive_count, default=20_000, metavar="N",
                        help="cycles of the example case (default 20000)")
    add_repeats(parser, 3, "runs, best one counts")


def run(args: argparse.Namespace) -> int:
    target = TARGETS["iir_lowpass"]
    noise = next(case for case in target.cases(1) if case.name == "noise_1hz").inputs
    inputs = [noise[k % len(noise)] for k in range(args.cycles)]
    case = Case("bench", "benchmark", {"alpha": ALPHA_1_HZ, "initial": 0}, inputs)
    outputs = run_case(IirLowpass(), target.spec, case)
    provenance = Provenance("iir_lowpass", target.version, 1)
    with tempfile.TemporaryDirectory() as scratch:
        out_dir = Path(scratch)
        folder = write_case(out_dir, target.spec, case, outputs, provenance)
        assert target.c_harness is not None
        c_command = [str(build_c_harness(target.c_harness, out_dir))]
        python_command = [sys.executable, "-m", "tools.vectors.harness", "iir_lowpass"]
        vector = read_case(folder)
        rates = {
            "write a case": lambda: write_case(out_dir, target.spec, case, outputs, provenance),
            "read and validate a case": lambda: read_case(folder),
            "verify in process (Python reference)": lambda: verify([vector], IirLowpass()),
        }
        results = {name: best_rate(args.cycles, args.repeats, action)
                   for name, action in rates.items()}
        for name, command in (("verify through the C harness (gcc -O2)", c_command),
                              ("verify through the Python harness", python_command)):
            with Executable(command, timeout_s=30) as harness:
                results[name] = best_rate(args.cycles, args.repeats,
                                          lambda: verify([vector], harness))
    print(f"{args.cycles} cycles of the iir_lowpass example, best of {args.repeats}:")
    for name, rate in results.items():
        print(f"  {name:<42} {rate:>12,.0f} cycles/s")
    return 0
