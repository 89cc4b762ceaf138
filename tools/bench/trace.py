"""Benchmark: ``ladder trace report`` and ``trace decode`` against ``cantools decode`` and a python-can loop.

Run ``ladder bench trace`` (options: ``--help``). Every figure is a whole process on
the same candump log, start-up included: its wall time and its peak resident set size
(``ru_maxrss`` of ``os.wait4``; the process is forked from a small launcher
interpreter, so the figure is the command's own and not the benchmark's). The four
commands, at each size of ``--sizes`` (default 100k and 1M frames; 10M takes cantools
and the python-can loop minutes per run):

- ``ladder trace report LOG --quiet`` (bus statistics, E2E checks, exact bit stuffing,
  the control section where the trace has its signals);
- ``ladder trace decode LOG --to LOG.parquet --quiet`` (every signal as a column);
- ``python -m cantools decode DBC < LOG`` (prints every decoded frame);
- a python-can ``LogReader`` + cantools ``decode_message`` loop over the frames of DBC
  messages (:data:`PYTHON_CAN_LOOP`).

The trace tools keep the parsed DBC in the user cache folder (:mod:`tools.trace.dbc`): the
benchmark fills that cache before it measures, as any earlier run against the DBC has (the
first run against a new DBC parses it with cantools, 0.1-0.2 s more).

The log is a lock-step HIL run of the paper's scenario (``ladder hil``: 910 frames
per simulated second, the move then idle; :func:`tools.bench.trace_control.record_hil_trace`),
with ``--log synthetic`` :mod:`tools.trace.synth`'s (every message on its cycle, valid
E2E, random values: the control section then measures noise), or ``--log FILE`` (a
recorded candump ``-L`` log); a size above the log's frames repeats it with its times
shifted by its span. A progress bar (runs done of all) on a terminal, not with ``--quiet``.
Targets (issue 12, :data:`REPORT_TARGETS`, :data:`DECODE_TARGETS`): the report at least
5x faster than ``cantools decode`` at 100k frames and 20x at 1M, the decode at least
20x faster than the python-can loop at 1M.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from can_io.dbc import resolve_dbc_path
from tools import argtypes, progress
from tools.bench import add_repeats
from tools.bench.trace_control import record_hil_trace

ROOT = Path(__file__).resolve().parents[2]
#: frames -> least speed-up of the report over ``cantools decode`` (wall, start-up included)
REPORT_TARGETS = {100_000: 5.0, 1_000_000: 20.0}
#: frames -> least speed-up of the decode over the python-can loop
DECODE_TARGETS = {1_000_000: 20.0}
#: frames of the generated log; larger sizes repeat it
GENERATED_FRAMES = 1_000_000

#: fork, exec and wait for a command (argv[2:], stdin from argv[1] unless empty); prints wall s, peak RSS bytes, exit
_LAUNCHER = """
import os, sys, time
stdin, argv = sys.argv[1], sys.argv[2:]
start = time.perf_counter()
pid = os.fork()
if pid == 0:
    try:
        if stdin:
            os.dup2(os.open(stdin, os.O_RDONLY), 0)
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        os.execv(argv[0], argv)
    finally:
        os._exit(127)
_, status, usage = os.wait4(pid, 0)
print(time.perf_counter() - start, usage.ru_maxrss * 1024, os.waitstatus_to_exitcode(status))
"""

#: the python-can way: LogReader + cantools decode_message of every frame of a DBC message (argv: DBC, LOG)
PYTHON_CAN_LOOP = """
import sys, can, cantools
database = cantools.database.load_file(sys.argv[1])
known = {message.frame_id for message in database.messages}
for frame in can.LogReader(sys.argv[2]):
    if frame.arbitration_id in known and not frame.is_error_frame and not frame.is_remote_frame:
        database.decode_message(frame.arbitration_id, frame.data)
"""

COMMANDS = ("report", "decode", "cantools", "python-can")
#: the ``--log`` choices besides a file
GENERATED_LOGS = ("hil", "synthetic")


def frame_count(text: str) -> int:
    """``100k``, ``1M``, ``250000`` as a positive number of frames (argparse type)."""
    scale = {"k": 1_000, "m": 1_000_000}.get(text[-1:].lower(), 1)
    try:
        count = int(float(text[:-1] if scale > 1 else text) * scale)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is no frame count (e.g. 100k, 1M, 250000)") from None
    if count <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: the frame count must be positive")
    return count


def log_source(text: str) -> str | Path:
    """``hil``, ``synthetic`` or an existing candump ``-L`` log (argparse type)."""
    if text in GENERATED_LOGS:
        return text
    path = argtypes.existing_file(text)
    with path.open("rb") as log:
        if not log.readline().startswith(b"("):
            raise argparse.ArgumentTypeError(f"{text}: not a candump -L log (its first line does not start with "
                                             "'(TIME)'); record one with candump -L or `ladder hil --trace X.log`")
    return path


def size_list(text: str) -> list[int]:
    """A comma-separated list of :func:`frame_count` values, ascending (argparse type)."""
    sizes = sorted({frame_count(part.strip()) for part in text.split(",") if part.strip()})
    if not sizes:
        raise argparse.ArgumentTypeError("no size given (e.g. 100k,1M)")
    return sizes


def run_measured(command: list[str], stdin: Path | None = None) -> tuple[float, float]:
    """Wall seconds and peak RSS (MiB) of one run of ``command`` (its stdout discarded)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    result = subprocess.run([sys.executable, "-I", "-S", "-c", _LAUNCHER, str(stdin or ""), *command],
                            capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    wall, rss, code = result.stdout.split()
    if int(code) != 0:
        raise RuntimeError(f"{' '.join(command)} exited with {code}: {result.stderr.strip()[-300:]}")
    return float(wall), int(rss) / 2**20


def write_sized(source: Path, frames: int, target: Path) -> None:
    """The first ``frames`` lines of the candump log ``source``, repeated with shifted times if it has fewer."""
    lines = source.read_text().splitlines(keepends=True)
    stamps = [line[1:line.index(")")] for line in (lines[0], lines[-1])]
    span_us = round((float(stamps[1]) - float(stamps[0])) * 1e6) + 10_000
    with target.open("w") as out:
        for copy in range(-(-frames // len(lines))):
            shift_us = copy * span_us
            part = lines[:frames - copy * len(lines)]
            if not shift_us:
                out.writelines(part)
                continue
            for line in part:
                close = line.index(")")
                seconds, fraction = line[1:close].split(".")
                time_us = int(seconds) * 1_000_000 + int(fraction.ljust(6, "0")[:6]) + shift_us
                out.write(f"({time_us // 1_000_000}.{time_us % 1_000_000:06d}{line[close:]}")


def bench_trace(sizes: list[int], repeats: int = 3, seed: int = 1, log: str | Path = "hil",
                quiet: bool = False) -> dict[str, float]:
    """Measure and print the figures; returns them by ``COMMAND_FRAMES_wall_s`` / ``_rss_mib``."""
    from can_io.codec import load_codec  # numpy and the codecs: not for `--help`
    from tools.trace.dbc import load_trace_codec
    from tools.trace.synth import frames_per_second, synthetic_frames, write_candump

    dbc = resolve_dbc_path()
    load_trace_codec(dbc)  # the DBC cache the trace tools start from
    python = sys.executable
    figures: dict[str, float] = {}
    source = {"hil": "lock-step HIL run", "synthetic": "synthetic"}.get(str(log), str(log))
    with tempfile.TemporaryDirectory(prefix="trace-bench-") as folder, \
            progress.bar(total=len(sizes) * repeats * len(COMMANDS), desc="bench trace", unit="run",
                         quiet=quiet) as shown:
        base, generated = Path(log), min(max(sizes), GENERATED_FRAMES)
        if log in GENERATED_LOGS:
            base = Path(folder) / "base.log"
            codec = load_codec()
            if log == "synthetic":
                write_candump(base, synthetic_frames(codec, generated, seed))
            else:
                record_hil_trace(base, generated / frames_per_second(codec))
        for frames in sizes:
            log = Path(folder) / f"bench-{frames}.log"
            write_sized(base, frames, log)
            commands = {
                "report": ([python, "-m", "tools.cli", "trace", "report", str(log), "--quiet"], None),
                "decode": ([python, "-m", "tools.cli", "trace", "decode", str(log), "--to",
                            str(Path(folder) / "decoded.parquet"), "--quiet"], None),
                "cantools": ([python, "-m", "cantools", "decode", str(dbc)], log),
                "python-can": ([python, "-c", PYTHON_CAN_LOOP, str(dbc), str(log)], None),
            }
            samples: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
            for _, (name, (command, stdin)) in itertools.product(range(repeats), commands.items()):
                shown.set_postfix_str(f"{name} {frames:,}")
                samples[name].append(run_measured(command, stdin))
                shown.update(1)
            for name, runs in samples.items():
                figures[f"{name}_{frames}_wall_s"] = statistics.median(wall for wall, _ in runs)
                figures[f"{name}_{frames}_rss_mib"] = statistics.median(rss for _, rss in runs)
            log.unlink()
    _print(figures, sizes, repeats, source)
    return figures


def _print(figures: dict[str, float], sizes: list[int], repeats: int, source: str) -> None:
    print(f"trace tools as whole processes on a candump log ({source}), medians of {repeats} runs "
          "(wall s, start-up included; peak RSS MiB):")
    print(f"  {'frames':>11}" + "".join(f"  {name:>18}" for name in COMMANDS))
    for frames in sizes:
        cells = [f"{figures[f'{name}_{frames}_wall_s']:7.2f} s {figures[f'{name}_{frames}_rss_mib']:5.0f} MiB"
                 for name in COMMANDS]
        print(f"  {frames:>11,}" + "".join(f"  {cell:>18}" for cell in cells))
    for frames in sizes:
        report = figures[f"cantools_{frames}_wall_s"] / figures[f"report_{frames}_wall_s"]
        decode = figures[f"python-can_{frames}_wall_s"] / figures[f"decode_{frames}_wall_s"]
        print(f"  {frames:,} frames: report {report:.1f}x cantools decode{_verdict(report, REPORT_TARGETS, frames)}; "
              f"decode {decode:.1f}x the python-can loop{_verdict(decode, DECODE_TARGETS, frames)}")


def _verdict(ratio: float, targets: dict[int, float], frames: int) -> str:
    target = targets.get(frames)
    if target is None:
        return ""
    return f" (target {target:g}x: {'met' if ratio >= target else 'NOT met'})"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=size_list, default=[100_000, 1_000_000], metavar="N,N,...",
                        help="frames of the logs (k, M allowed; default 100k,1M; 10M takes cantools minutes a run)")
    parser.add_argument("--log", type=log_source, default="hil", metavar="hil|synthetic|FILE",
                        help="the frames: a lock-step HIL run of the paper's scenario (default), a generated log of "
                             "random signal values, or a candump -L log")
    add_repeats(parser, 3, "runs of each command per size (median)")
    parser.add_argument("--seed", type=argtypes.seed, default=1, help="seed of the --log synthetic log (default 1)")
    parser.add_argument("--json", action="store_true", help="also print the figures as JSON")


def run(args: argparse.Namespace) -> int:
    figures = bench_trace(args.sizes, args.repeats, args.seed, args.log, progress.is_quiet(args))
    if args.json:
        print(json.dumps(figures, indent=2))
    return 0
