"""Analyse CAN traces of the ladder bus (candump -L .log, .asc, .blf, .trc, .csv; also .gz).

`ladder trace report TRACE` prints per-message timing (cycle, jitter, gaps), E2E errors
(alive counter, CRC, DLC), frames not in the DBC and the bus load, and writes the same
as JSON for scripts; where the trace has the signals, also the control metrics (sway,
damping, settling, tracking delay, spectra) and their figures; --html writes one
self-contained page.
`compare A B` sets two traces' control metrics side by side, `replay TRACE` checks the
ECU's recorded frames bit for bit against the fixed-point reference, `monitor` watches
a live bus.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from firmware_ref.design.choices import MODES, OBSERVER_VARIANTS
from tools import argtypes, interrupt
from tools.trace.choices import SWAY_SOURCES

PROGRESS_AFTER_S = 1.0
PROGRESS_EVERY_S = 0.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `trace` sub-commands: report, compare, replay, monitor."""
    commands = parser.add_subparsers(dest="trace_command", metavar="SUBCOMMAND", required=True)
    report = commands.add_parser(
        "report", help="per-message statistics and bus load of a trace",
        description="Per-message statistics (count, cycle time mean/min/max, p99 jitter against GenMsgCycleTime, "
                    "gaps, alive-counter repeats/skips, CRC and DLC errors), frames not in the DBC, and the bus "
                    "load (unstuffed, exact and worst-case bit stuffing). Times in ms.")
    report.add_argument("trace", metavar="TRACE", help="trace file: candump -L .log, .asc, .blf, .trc, .csv (or .gz)")
    report.add_argument("--dbc", metavar="PATH", help="DBC of the bus (default: dbc/ladder.dbc)")
    report.add_argument("--json", metavar="OUT", help="also write the report as JSON to OUT ('-': print JSON only)")
    report.add_argument("--out", metavar="DIR", help="write TRACE-NAME.report.txt and .report.json into DIR")
    report.add_argument("--channel", metavar="NAME", help="channel to analyse in a multi-channel trace")
    report.add_argument("--bitrate", metavar="BIT_S", type=argtypes.bitrate,
                        help="bus bitrate in bit/s (default: the DBC's Baudrate)")
    control = report.add_mutually_exclusive_group()
    control.add_argument("--control", dest="control", action="store_const", const=True, default=None,
                         help="require the control section (sway, damping, settling, tracking delay, spectra; "
                              "with --out also its PNG figures); by default it is added when the trace has "
                              "the signals it needs")
    control.add_argument("--no-control", dest="control", action="store_const", const=False,
                         help="bus statistics only")
    report.add_argument("--html", metavar="FILE", help="also write one self-contained HTML page with the figures")
    _add_sway_source(report)
    report.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    report.set_defaults(_trace_main=_report)

    compare = commands.add_parser(
        "compare", help="control metrics of two traces side by side (A, B, B/A) with overlaid figures",
        description="Every control metric of two traces (e.g. uncontrolled vs controlled, firmware v1 vs v2) "
                    "with A, B and the ratio B/A, and the paper's Fig. 7 and 8 (and the sensor spectra) "
                    "overlaying both.")
    compare.add_argument("traces", metavar="TRACE", nargs=2, help="the two traces, A then B")
    compare.add_argument("--labels", metavar="LABEL", nargs=2, help="names of A and B (default: the file names)")
    compare.add_argument("--out", metavar="DIR", help="write compare.txt, compare.json and the PNG figures into DIR")
    compare.add_argument("--json", metavar="OUT", help="also write the comparison as JSON to OUT ('-': JSON only)")
    compare.add_argument("--html", metavar="FILE", help="also write one self-contained HTML page")
    _add_trace_options(compare)
    _add_sway_source(compare)
    compare.set_defaults(_trace_main=_compare)

    replay = commands.add_parser(
        "replay", help="replay the ECU's recorded inputs through the fixed-point reference, compare bit for bit",
        description="For every ECU cycle of the trace, rebuild the inputs the ECU latched (the input frames "
                    "named by ValveCommand's latched alive counters, the freshness of EcuStatus), run the "
                    "fixed-point firmware cycle with the control law and observer variant the EcuStatus frames "
                    "name, and compare the ValveCommand, EcuStatus and EcuDiag* frames signal by signal. Exit 0: "
                    "every frame equal; 1: divergence (the first divergent cycle is shown); 2: bad input.")
    replay.add_argument("trace", metavar="TRACE", help="trace of an ECU run from power-up")
    replay.add_argument("--mode", choices=MODES,
                        help="the control law the ECU must have run (default: Status_Mode of the trace; another "
                             "value than the trace's is refused)")
    replay.add_argument("--observer", choices=OBSERVER_VARIANTS,
                        help="the observer variant the ECU must have run (default: Status_Observer of the trace; "
                             "another value than the trace's is refused)")
    replay.add_argument("--json", metavar="OUT", help="also write the outcome as JSON to OUT ('-': JSON only)")
    _add_trace_options(replay)
    replay.set_defaults(_trace_main=_replay)

    monitor = commands.add_parser(
        "monitor", help="watch a live bus: rates, jitter, counter and CRC errors, latest values",
        description="Per DBC message: frames, rate, mean cycle time, p99 jitter against GenMsgCycleTime, gaps, "
                    "alive-counter repeats and skips, CRC and DLC errors and the latest decoded values, redrawn "
                    "in place on a terminal (a status line per refresh otherwise); the table again on exit "
                    "(Ctrl-C or --duration).")
    monitor.add_argument("--dbc", metavar="PATH", help="DBC of the bus (default: dbc/ladder.dbc)")
    monitor.add_argument("--duration", metavar="S", type=argtypes.positive_seconds,
                         help="stop after S seconds (default: Ctrl-C)")
    monitor.add_argument("--refresh", metavar="S", type=argtypes.positive_seconds, default=0.5,
                         help="seconds between redraws (default 0.5)")
    argtypes.add_bus_arguments(monitor)
    monitor.set_defaults(_trace_main=_monitor)


def _add_trace_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dbc", metavar="PATH", help="DBC of the bus (default: dbc/ladder.dbc)")
    parser.add_argument("--channel", metavar="NAME", help="channel to analyse in a multi-channel trace")
    parser.add_argument("--quiet", action="store_true", help="no progress messages on stderr")


def _add_sway_source(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sway-source", choices=SWAY_SOURCES, default="auto",
                        help="sway signal: the ECU's v0_hat (EcuDiagObserver), the strain gauge as deflection, "
                             "or auto: v0_hat when present (default)")


def main(args: argparse.Namespace) -> int:
    return int(args._trace_main(args))


def _progress(args: argparse.Namespace, name: str) -> _Progress | None:
    return None if args.quiet else _Progress(name)


def _report(args: argparse.Namespace) -> int:
    from can_io.files import write_files
    from tools.trace.outputs import check_out_folder, trace_report, trace_report_files

    control = args.control
    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_folder(out)
    progress = _progress(args, Path(args.trace).name)
    try:
        output = trace_report(args.trace, dbc=args.dbc, channel=args.channel, bitrate=args.bitrate, control=control,
                              figures=control is not False and (out is not None or args.html is not None),
                              sway_source=args.sway_source, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    json_path = Path(args.json) if args.json and args.json != "-" else None
    write_files(trace_report_files(output, args.trace, out, json_path, Path(args.html) if args.html else None))
    sys.stdout.write(json.dumps(output.document, indent=2) + "\n" if args.json == "-" else output.text)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from can_io.files import write_files
    from tools.trace.compare import compare_output, compare_traces, default_labels
    from tools.trace.outputs import check_out_folder, report_files

    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_folder(out)
    paths = (args.traces[0], args.traces[1])
    labels = tuple(args.labels) if args.labels else default_labels(paths)
    progress = _progress(args, " and ".join(Path(path).name for path in paths))
    try:
        comparison = compare_traces(paths, labels, args.dbc, args.channel, args.sway_source, progress)
    finally:
        if progress is not None:
            progress.close()
    output = compare_output(comparison, figures=out is not None or args.html is not None)
    json_path = Path(args.json) if args.json and args.json != "-" else None
    write_files(report_files(output, f"Trace comparison: {labels[0]} vs {labels[1]}", "compare", out, json_path,
                             Path(args.html) if args.html else None))
    sys.stdout.write(json.dumps(output.document, indent=2) + "\n" if args.json == "-" else output.text)
    return 0


def _replay(args: argparse.Namespace) -> int:
    from can_io.files import write_files
    from tools.trace.replay import replay_json, replay_text, replay_trace

    progress = _progress(args, Path(args.trace).name)
    try:
        result = replay_trace(args.trace, args.dbc, channel=args.channel, mode=args.mode, observer=args.observer,
                              progress=progress)
    finally:
        if progress is not None:
            progress.close()
    encoded = json.dumps(replay_json(result), indent=2) + "\n"
    if args.json and args.json != "-":
        write_files({Path(args.json): encoded})
    sys.stdout.write(encoded if args.json == "-" else replay_text(result))
    return 0 if result.passed else 1


def _monitor(args: argparse.Namespace) -> int:
    from can_io.bus import open_bus_from_args
    from can_io.codec import load_codec
    from tools.trace.monitor import BusMonitor, run_monitor

    codec = load_codec(args.dbc)
    monitor = BusMonitor(codec, getattr(args, "bitrate", None) or codec.baudrate or 500_000)
    with open_bus_from_args(args) as bus:
        run_monitor(bus, monitor, sys.stdout, args.duration, args.refresh)
    return interrupt.finish("trace monitor", "summary of the frames received printed")


class _Progress:
    """Progress of a long read on stderr: after 1 s, at most twice a second (one updating line on a terminal)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.started = self.last = time.monotonic()
        self.shown = False
        self.terminal = sys.stderr.isatty()

    def __call__(self, done: int, total: int, frames: int) -> None:
        now = time.monotonic()
        if now - self.started < PROGRESS_AFTER_S or now - self.last < PROGRESS_EVERY_S:
            return
        self.last = now
        share = f"{100 * done / total:.0f} % of " if total else ""
        message = f"trace {self.name}: {share}{total / 1e6:.1f} MB read, {frames:,} frames"
        sys.stderr.write(f"\r{message}" if self.terminal else f"{message}\n")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.terminal:
            sys.stderr.write("\n")
