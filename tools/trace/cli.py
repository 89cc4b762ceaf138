"""Analyse CAN traces of the ladder bus (candump -L .log, candump -ta screen output, .asc, .blf, .mf4, .trc,
.csv; also .gz).

`ladder trace report TRACE` prints per-message timing (cycle, jitter, gaps), E2E errors
(alive counter, CRC, DLC), frames not in the DBC and the bus load, and writes the same
as JSON for scripts; where the trace has the signals, also the control metrics (sway,
damping, settling, tracking delay, spectra) and their figures; --html writes one
self-contained page.
`decode TRACE --to OUT.parquet|OUT.csv` writes the decoded signals as a table,
`compare A B` sets two traces' control metrics side by side, `replay TRACE` checks the
ECU's recorded frames bit for bit against the fixed-point reference, `monitor` watches
a live bus.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_ref.design.choices import MODES, OBSERVER_VARIANTS
from tools import argtypes, interrupt, progress
from tools.trace.choices import SWAY_SOURCES

if TYPE_CHECKING:
    from tools.trace.outputs import ReportOutput



#: options several sub-commands share: option -> add_argument keywords ("{what}": what the command writes)
SHARED_OPTIONS: dict[str, dict[str, object]] = {
    "--dbc": {"metavar": "PATH", "help": "DBC of the bus (default: dbc/ladder.dbc)"},
    "--channel": {"metavar": "NAME", "help": "channel to analyse in a multi-channel trace"},
    "--json": {"metavar": "OUT", "help": "also write {what} as JSON to OUT ('-': print JSON only)"},
    "--html": {"metavar": "FILE", "help": "also write {what} as one self-contained HTML page with the figures"},
    "--sway-source": {"choices": SWAY_SOURCES, "default": "auto",
                      "help": "sway signal: the ECU's v0_hat (EcuDiagObserver), the strain gauge as deflection, "
                              "or auto: v0_hat when present (default)"},
    "--quiet": {"action": "store_true", "help": progress.QUIET_HELP},
    "--partial": {"action": "store_true",
                  "help": "read a truncated trace (cut in the middle of a frame) up to its last whole frame, with a "
                          "warning on stderr (default: refuse it)"},
}

#: `trace decode --help`
DECODE_DESCRIPTION = ("Every frame of a DBC message with the DBC's length, in time order, as one row: 'timestamp [s]', "
                      "'message', 'crc_ok' (E2E CRC-8), the alive counter and every signal as 'Message.Signal [unit]' "
                      "(physical: raw * factor + offset; with --raw the raw integers, 'Message.Signal'), empty in "
                      "the rows of other messages. Written block by block (bounded memory); a bad trace leaves no "
                      "file.")


def _add_shared(parser: argparse.ArgumentParser, what: str, *options: str) -> None:
    """Add each of ``options`` (keys of :data:`SHARED_OPTIONS`) to ``parser``; ``what`` the
    command writes fills their help."""
    for option in options:
        keywords = dict(SHARED_OPTIONS[option])
        keywords["help"] = str(keywords["help"]).format(what=what)
        parser.add_argument(option, **keywords)  # type: ignore[arg-type]


def _subcommand(commands: argparse._SubParsersAction, name: str, main: Callable[[argparse.Namespace], int],
                help: str, description: str) -> argparse.ArgumentParser:
    """Add the sub-command ``name`` to ``commands``; ``main`` runs it (``args._trace_main``)."""
    parser: argparse.ArgumentParser = commands.add_parser(name, help=help, description=description)
    parser.set_defaults(_trace_main=main)
    return parser


class _DeferredOptions(argparse._SubParsersAction):
    """Sub-commands some of whose options come from a heavy module (``monitor``'s bus options: python-can,
    0.1-0.2 s): ``deferred`` (name -> adds them to the sub-command's parser) runs only when the command line
    chooses that sub-command, so `trace report` and `trace decode` do not import python-can for them."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.deferred: dict[str, Callable[[argparse.ArgumentParser], None]] = {}

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Sequence[Any] | str | None, option_string: str | None = None) -> None:
        name = values[0] if isinstance(values, list) and values else ""
        add_options = self.deferred.pop(name, None)  # popped: a second parse finds the options added
        if add_options is not None:
            add_options(self._name_parser_map[name])
        super().__call__(parser, namespace, values, option_string)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `trace` sub-commands: report, decode, compare, replay, monitor."""
    commands = parser.add_subparsers(dest="trace_command", metavar="SUBCOMMAND", required=True,
                                     action=_DeferredOptions)
    assert isinstance(commands, _DeferredOptions)
    report = _subcommand(
        commands, "report", _report, help="per-message statistics and bus load of a trace",
        description="Per-message statistics (count, cycle time mean/min/max, p99 jitter against GenMsgCycleTime, "
                    "gaps, alive-counter repeats/skips, CRC and DLC errors), frames not in the DBC, and the bus "
                    "load (unstuffed, exact and worst-case bit stuffing). Times in ms.")
    report.add_argument("trace", metavar="TRACE", help="trace file: candump -L .log, candump -ta screen output, .asc, "
                                                       ".blf, .mf4, .trc, .csv (or .gz)")
    report.add_argument("--out", metavar="DIR", help="write TRACE-NAME.report.txt and .report.json into DIR")
    report.add_argument("--bitrate", metavar="BIT_S", type=argtypes.bitrate,
                        help="bus bitrate in bit/s (default: the DBC's Baudrate)")
    control = report.add_mutually_exclusive_group()
    control.add_argument("--control", dest="control", action="store_const", const=True, default=None,
                         help="require the control section (sway, damping, settling, tracking delay, spectra; "
                              "with --out also its PNG figures); by default it is added when the trace has "
                              "the signals it needs")
    control.add_argument("--no-control", dest="control", action="store_const", const=False,
                         help="bus statistics only")
    _add_shared(report, "the report", "--dbc", "--channel", "--json", "--html", "--sway-source", "--partial",
                "--quiet")

    decode = _subcommand(commands, "decode", _decode, help="the decoded signals as a Parquet or CSV table (pandas, "
                         "polars)", description=DECODE_DESCRIPTION)
    decode.add_argument("trace", metavar="TRACE", help="trace file (formats as for `report`)")
    decode.add_argument("--to", metavar="OUT", required=True, help="the table: OUT.parquet or OUT.csv")
    decode.add_argument("--raw", action="store_true", help="raw integers instead of physical values")
    _add_shared(decode, "the table", "--dbc", "--channel", "--partial", "--quiet")

    compare = _subcommand(
        commands, "compare", _compare, help="control metrics of two traces side by side (A, B, B/A) with overlaid figures",
        description="Every control metric of two traces (e.g. uncontrolled vs controlled, firmware v1 vs v2) "
                    "with A, B and the ratio B/A, and the paper's Fig. 7 and 8 (and the sensor spectra) "
                    "overlaying both.")
    compare.add_argument("traces", metavar="TRACE", nargs=2, help="the two traces, A then B")
    compare.add_argument("--labels", metavar="LABEL", nargs=2, help="names of A and B (default: the file names)")
    compare.add_argument("--out", metavar="DIR", help="write compare.txt, compare.json and the PNG figures into DIR")
    _add_shared(compare, "the comparison", "--dbc", "--channel", "--json", "--html", "--sway-source", "--partial",
                "--quiet")

    replay = _subcommand(
        commands, "replay", _replay, help="replay the ECU's recorded inputs through the fixed-point reference, compare bit for bit",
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
    _add_shared(replay, "the outcome", "--dbc", "--channel", "--json", "--partial", "--quiet")

    monitor = _subcommand(
        commands, "monitor", _monitor, help="watch a live bus: rates, jitter, counter and CRC errors, latest values",
        description="Per DBC message: frames, rate, mean cycle time, p99 jitter against GenMsgCycleTime, gaps, "
                    "alive-counter repeats and skips, CRC and DLC errors and the latest decoded values, redrawn "
                    "in place on a terminal (a status line per refresh otherwise); the table again on exit "
                    "(Ctrl-C or --duration).")
    _add_shared(monitor, "", "--dbc")
    monitor.add_argument("--duration", metavar="S", type=argtypes.positive_seconds,
                         help="stop after S seconds (default: Ctrl-C)")
    monitor.add_argument("--refresh", metavar="S", type=argtypes.positive_seconds, default=0.5,
                         help="seconds between redraws (default 0.5)")
    commands.deferred["monitor"] = argtypes.add_bus_arguments


def main(args: argparse.Namespace) -> int:
    """Run the sub-command; a truncated trace read with --partial is named in one warning line on stderr."""
    from tools.trace.errors import TruncatedTraceWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedTraceWarning)
        try:
            return int(args._trace_main(args))
        finally:
            for text in dict.fromkeys(str(w.message) for w in caught if w.category is TruncatedTraceWarning):
                sys.stderr.write(f"ladder trace: warning: {text}\n")


@contextlib.contextmanager
def _progress(args: argparse.Namespace, name: str) -> Iterator[Callable[[int, int, int], None] | None]:
    """A bar of the bytes read of ``name`` on stderr (``tools.progress``: none with --quiet or
    off a terminal); yields the reader's callback (bytes read, bytes in the file, frames), None when
    no bar is drawn (tqdm is then not imported: 0.01-0.02 s of start-up)."""
    if progress.is_quiet(args) or not sys.stderr.isatty():
        yield None
        return
    with progress.bar(total=None, desc=f"trace {name}", unit="B", quiet=progress.is_quiet(args), unit_scale=True,
                      unit_divisor=1024) as shown:
        def update(done: int, total: int, frames: int) -> None:
            if total and shown.total != total:
                shown.total = total
            shown.set_postfix_str(f"{frames:,} frames", refresh=False)
            shown.update(done - shown.n)

        yield update


def _file(value: str | None) -> Path | None:
    """The file an output option names (None: not asked for)."""
    return Path(value) if value else None


def _json_file(args: argparse.Namespace) -> Path | None:
    """The file ``--json`` names (None: not asked for, or ``-``: JSON on stdout instead of the text)."""
    return _file(args.json) if args.json != "-" else None


def _print(args: argparse.Namespace, output: ReportOutput) -> None:
    """The text of ``output`` on stdout, or its JSON document with ``--json -``."""
    sys.stdout.write(json.dumps(output.document, indent=2) + "\n" if args.json == "-" else output.text)


def _report(args: argparse.Namespace) -> int:
    from can_io.files import write_files
    from tools.trace.outputs import check_out_folder, trace_report, trace_report_files

    control = args.control
    out = _file(args.out)
    if out is not None:
        check_out_folder(out)
    with _progress(args, Path(args.trace).name) as progress:
        output = trace_report(args.trace, dbc=args.dbc, channel=args.channel, bitrate=args.bitrate, control=control,
                              figures=control is not False and (out is not None or args.html is not None),
                              sway_source=args.sway_source, progress=progress, partial=args.partial)
    write_files(trace_report_files(output, args.trace, out, _json_file(args), _file(args.html)))
    _print(args, output)
    return 0


def _decode(args: argparse.Namespace) -> int:
    from tools.trace.export import check_table_path, export_text, export_trace

    check_table_path(args.to)
    with _progress(args, Path(args.trace).name) as progress:
        summary = export_trace(args.trace, args.to, dbc=args.dbc, channel=args.channel, raw=args.raw,
                               partial=args.partial, progress=progress)
    sys.stdout.write(export_text(summary, args.raw))
    return 0


def _compare(args: argparse.Namespace) -> int:
    from can_io.files import write_files
    from tools.trace.compare import compare_output, compare_traces, default_labels
    from tools.trace.outputs import check_out_folder, report_files

    out = _file(args.out)
    if out is not None:
        check_out_folder(out)
    paths = (args.traces[0], args.traces[1])
    labels = tuple(args.labels) if args.labels else default_labels(paths)
    with _progress(args, " and ".join(Path(path).name for path in paths)) as progress:
        comparison = compare_traces(paths, labels, args.dbc, args.channel, args.sway_source, progress, args.partial)
    output = compare_output(comparison, figures=out is not None or args.html is not None)
    write_files(report_files(output, f"Trace comparison: {labels[0]} vs {labels[1]}", "compare", out,
                             _json_file(args), _file(args.html)))
    _print(args, output)
    return 0


def _replay(args: argparse.Namespace) -> int:
    from can_io.files import write_files
    from tools.trace.replay import replay_json, replay_text, replay_trace

    with _progress(args, Path(args.trace).name) as progress:
        result = replay_trace(args.trace, args.dbc, channel=args.channel, mode=args.mode, observer=args.observer,
                              progress=progress, partial=args.partial)
    encoded = json.dumps(replay_json(result), indent=2) + "\n"
    json_path = _json_file(args)
    if json_path is not None:
        write_files({json_path: encoded})
    sys.stdout.write(encoded if args.json == "-" else replay_text(result))
    return 0 if result.passed else 1


def _monitor(args: argparse.Namespace) -> int:
    from can_io.bus import open_bus_from_args
    from tools.trace.dbc import load_trace_codec
    from tools.trace.monitor import BusMonitor, run_monitor

    codec = load_trace_codec(args.dbc)
    monitor = BusMonitor(codec, getattr(args, "bitrate", None) or codec.baudrate or 500_000)
    with open_bus_from_args(args) as bus:
        run_monitor(bus, monitor, sys.stdout, args.duration, args.refresh)
    return interrupt.finish("trace monitor", "summary of the frames received printed")
