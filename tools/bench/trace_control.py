"""Benchmark: control metrics, figures and replay on a lock-step HIL trace.

Run ``ladder bench trace-control`` (options: ``--help``). It records the
paper's scenario (53.2 m, full cage, the 65 -> 71 deg move, then idle) for
``--seconds`` of simulated time over the in-memory lock-step bus into a candump log,
then times, median of ``--repeats`` runs: ``decode_trace`` + ``control_report``, the
three figures, and ``replay_trace`` (ECU cycles per second of wall time, the ECU's own
cycle included).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from tools import argtypes
from tools.bench import add_repeats, median_of

# The lock-step run, the trace analysis and matplotlib are imported by the functions that use
# them, so that `ladder bench trace-control --help` and `ladder bench trace --help` stay light.


def record_hil_trace(path: Path, seconds: float) -> int:
    """Record the paper's scenario for ``seconds`` of simulated time into the candump log ``path``;
    returns its frames."""
    from can_io.nodes.trace import TraceWriter
    from tools.core.nodes import run_hil
    from tools.core.scenario import Scenario

    with TraceWriter(path) as writer:
        run_hil(Scenario(duration_s=seconds), on_delivery=lambda t_us, frame: writer.record(t_us * 1e-6, frame))
    return writer.frames


def bench_control(seconds: float = 60.0, repeats: int = 3) -> dict[str, float]:
    """Measure and print the figures; returns them by name (s, cycles/s)."""
    from tools.trace.analyse import decode_trace
    from tools.trace.control import control_report
    from tools.trace.plots import all_figures
    from tools.trace.replay import replay_trace

    with tempfile.TemporaryDirectory(prefix="trace-control-bench-") as folder:
        trace = Path(folder) / "hil.log"
        start = time.perf_counter()
        frames = record_hil_trace(trace, seconds)
        figures = {"record_s": time.perf_counter() - start, "frames": float(frames)}
        report = control_report(decode_trace(trace))
        figures["control_s"] = median_of(repeats, lambda: control_report(decode_trace(trace)))
        figures["figures_s"] = median_of(repeats, lambda: all_figures([("trace", report)]))
        result = replay_trace(trace)
        if not result.passed:
            raise RuntimeError(f"the benchmark trace does not replay clean (cycle {result.first_cycle})")
        figures["replay_s"] = median_of(repeats, lambda: replay_trace(trace))
        figures["replay_cycles_s"] = result.cycles / figures["replay_s"]
        figures["cycles"] = float(result.cycles)
    print(f"control metrics of a {seconds:g} s lock-step HIL trace ({figures['frames']:,.0f} frames, recorded in "
          f"{figures['record_s']:.1f} s), medians of {repeats} runs:")
    print(f"  decode_trace + control_report: {figures['control_s']:.2f} s")
    print(f"  three figures (PNG in memory): {figures['figures_s']:.2f} s")
    print(f"  replay_trace: {figures['replay_s']:.2f} s for {figures['cycles']:,.0f} ECU cycles, "
          f"{figures['replay_cycles_s']:,.0f} cycles/s ({figures['replay_cycles_s'] / 100:.0f}x real time)")
    return figures


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=argtypes.positive_seconds, default=60.0, help="simulated seconds of the trace (default 60)")
    add_repeats(parser, 3, "runs per timing (median)")


def run(args: argparse.Namespace) -> int:
    bench_control(args.seconds, args.repeats)
    return 0
