"""Benchmark: decode a 1,000,000-frame candump log, against ``cantools decode``, with peak memory.

Run ``ladder bench trace`` (options: ``--help``). The log holds every message
of ``dbc/ladder.dbc`` on its cycle with valid E2E (:mod:`tools.trace.synth`). Timed
in this process, median of ``--repeats`` runs: ``decode_trace`` (per-signal columns
by message, with the E2E checks) and ``analyse_trace`` (the report: statistics, exact bit stuffing).
``cantools decode DBC < slice.log`` runs as a subprocess on the first
``--cantools-frames`` lines, median of ``--repeats`` runs, also with its start-up time
(the same command on an empty input) taken off. Peak memory is the maximum resident
set size (``VmHWM``, Linux) of a fresh subprocess that imports the package and then
decodes, and the peak heap tracemalloc saw during the call (numpy arrays included),
at two file sizes to show whether it grows with the file.
"""
from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from can_io.codec import load_codec
from can_io.dbc import resolve_dbc_path
from tools import argtypes
from tools.bench import add_repeats, median_of, positive_count, timings
from tools.trace.analyse import analyse_trace, decode_trace
from tools.trace.synth import synthetic_frames, write_candump

_MEMORY_PROBE = """
import sys, tracemalloc
from tools.trace.analyse import analyse_trace, decode_trace

def peak_rss():  # VmHWM: this process's own peak (ru_maxrss can carry the parent's over fork+exec)
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmHWM:"))

before = peak_rss()
tracemalloc.start()
result = {function}(sys.argv[1])
heap = tracemalloc.get_traced_memory()[1]
print(before, peak_rss(), heap)
"""

def bench_trace(frames: int = 1_000_000, cantools_frames: int = 100_000, repeats: int = 3,
                seed: int = 1) -> dict[str, float]:
    """Measure and print the figures; returns them by name (frames/s, seconds, MiB)."""
    codec = load_codec()
    dbc = resolve_dbc_path()
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="trace-bench-") as folder:
        log = Path(folder) / "bench.log"
        figures["generate_s"] = timings(1, lambda: write_candump(log, synthetic_frames(codec, frames, seed)))[0]
        small = Path(folder) / "slice.log"
        with log.open() as source, small.open("w") as target:
            target.writelines(itertools.islice(source, cantools_frames))
        empty = Path(folder) / "empty.log"
        empty.touch()
        decode_trace(small)  # warm-up: the DBC is parsed and the codec prepared once per process
        figures["decode_s"] = median_of(repeats, lambda: decode_trace(log))
        figures["report_s"] = median_of(repeats, lambda: analyse_trace(log))
        cantools = [sys.executable, "-m", "cantools", "decode", str(dbc)]
        figures["cantools_s"] = median_of(repeats, lambda: _run(cantools, small))
        figures["cantools_startup_s"] = median_of(repeats, lambda: _run(cantools, empty))
        figures["decode_frames_s"] = frames / figures["decode_s"]
        figures["report_frames_s"] = frames / figures["report_s"]
        figures["cantools_frames_s"] = cantools_frames / figures["cantools_s"]
        figures["cantools_net_frames_s"] = cantools_frames / (figures["cantools_s"] - figures["cantools_startup_s"])
        for function in ("analyse_trace", "decode_trace"):
            for name, path in (("slice", small), ("full", log)):
                before, after, heap = _peak_memory_mib(function, path)
                figures["import_rss_mib"] = before
                figures[f"{function}_{name}_rss_mib"] = after
                figures[f"{function}_{name}_heap_mib"] = heap
        size_mb = log.stat().st_size / 1e6
    _print(figures, frames, cantools_frames, size_mb, repeats)
    return figures


def _print(figures: dict[str, float], frames: int, cantools_frames: int, size_mb: float, repeats: int) -> None:
    ratio = figures["decode_frames_s"] / figures["cantools_frames_s"]
    net_ratio = figures["decode_frames_s"] / figures["cantools_net_frames_s"]
    print(f"trace decoding, candump log of {frames:,} frames ({size_mb:.1f} MB, generated in "
          f"{figures['generate_s']:.1f} s), medians of {repeats} runs:")
    print(f"  decode_trace (columns, E2E checks): {figures['decode_s']:.2f} s, "
          f"{figures['decode_frames_s'] / 1e6:.2f} M frames/s")
    print(f"  analyse_trace (report, exact stuffing): {figures['report_s']:.2f} s, "
          f"{figures['report_frames_s'] / 1e6:.2f} M frames/s")
    print(f"  cantools decode on the first {cantools_frames:,} lines: {figures['cantools_s']:.2f} s, "
          f"{figures['cantools_frames_s'] / 1e3:.1f} k frames/s "
          f"({figures['cantools_net_frames_s'] / 1e3:.1f} k frames/s without its "
          f"{figures['cantools_startup_s']:.2f} s start-up)")
    print(f"  decode_trace / cantools decode: {ratio:.1f}x ({net_ratio:.1f}x against cantools without start-up)")
    print(f"  peak memory, fresh process (MiB; RSS after the imports {figures['import_rss_mib']:.0f}):")
    for function in ("analyse_trace", "decode_trace"):
        print(f"    {function}: {cantools_frames:,} frames: heap {figures[f'{function}_slice_heap_mib']:.1f}, "
              f"RSS {figures[f'{function}_slice_rss_mib']:.0f}; {frames:,} frames: heap "
              f"{figures[f'{function}_full_heap_mib']:.1f}, RSS {figures[f'{function}_full_rss_mib']:.0f}")


def _run(command: list[str], stdin: Path) -> None:
    with stdin.open("rb") as source:
        subprocess.run(command, stdin=source, stdout=subprocess.DEVNULL, check=True)


def _peak_memory_mib(function: str, path: Path) -> tuple[float, float, float]:
    """Peak RSS after the imports, peak RSS after ``function(path)`` and the peak heap
    traced by tracemalloc during the call (numpy arrays included) of a fresh interpreter, MiB."""
    result = subprocess.run([sys.executable, "-c", _MEMORY_PROBE.format(function=function), str(path)],
                            capture_output=True, text=True, check=True)
    before, after, heap = (int(value) / 2**20 for value in result.stdout.split())
    return before, after, heap


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=positive_count, default=1_000_000, metavar="N",
                        help="frames in the generated log (default 1000000)")
    parser.add_argument("--cantools-frames", type=positive_count, default=100_000, metavar="N",
                        help="lines given to cantools decode (default 100000)")
    add_repeats(parser, 3, "runs per timing (median)")
    parser.add_argument("--seed", type=argtypes.seed, default=1, help="seed of the generated trace (default 1)")
    parser.add_argument("--json", action="store_true", help="also print the figures as JSON")


def run(args: argparse.Namespace) -> int:
    figures = bench_trace(args.frames, args.cantools_frames, args.repeats, args.seed)
    if args.json:
        print(json.dumps(figures, indent=2))
    return 0
