"""Run a campaign: a grid and/or Monte Carlo of runs of the ECU (docs/campaign.md).

``ladder campaign SPEC.toml`` expands the campaign file into its runs, evaluates each run (the
experiments and figures of ``ladder run``) on a local dask cluster of worker processes (one a
core, or --workers N), on a running cluster (--scheduler tcp://HOST:PORT) or in this process
(--serial), and writes one row a run to OUT/runs.parquet (OUT default: out/campaign-NAME), then
the report (OUT/report.html, OUT/*.png, OUT/worst/*.toml) unless --no-report. The folder is the
campaign's store: every run is kept as soon as it finishes, so the same command resumes a campaign
that was stopped or killed and computes only the runs that did not finish (--fresh starts again).

Exit codes: 0 every run passed every bound, 1 a run missed a bound or raised, 2 bad input,
3 the scheduler cannot be reached, 130/143 stopped by SIGINT/SIGTERM (the finished runs are kept).
"""
from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Mapping
from pathlib import Path

from tools import argtypes, progress

#: a scheduler address
SCHEDULER = re.compile(r"tcp://[^\s:/]+:\d{1,5}")
#: the report's page (among the files tools.campaign.report writes)
REPORT_PAGE = "report.html"
#: failures printed one a line (the rest are counted)
SHOWN_FAILURES = 10


def scheduler_address(text: str) -> str:
    """A ``type=`` function: a dask scheduler's ``tcp://HOST:PORT``."""
    if not SCHEDULER.fullmatch(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address: give tcp://HOST:PORT")
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=argtypes.existing_file, metavar="SPEC.toml",
                        help="the campaign file (TOML, docs/campaign.md)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="the campaign's folder: its store, runs.parquet and report (default out/campaign-NAME)")
    engines = parser.add_mutually_exclusive_group()
    engines.add_argument("--scheduler", type=scheduler_address, metavar="tcp://HOST:PORT",
                         help="run on the dask cluster of this scheduler (its workers import this checkout)")
    engines.add_argument("--workers", type=argtypes.whole_number(1), metavar="N",
                         help="worker processes of the local cluster (default: one a core)")
    engines.add_argument("--serial", action="store_true", help="run in this process, one run after another, no dask")
    parser.add_argument("--no-report", action="store_true", help="write runs.parquet only, no report")
    parser.add_argument("--fresh", action="store_true",
                        help="discard the folder's earlier results (of this or another campaign file) first")
    progress.add_quiet_argument(parser)


def main(args: argparse.Namespace) -> int:
    from tools.campaign.engine import run_campaign
    from tools.campaign.spec import load_spec

    campaign = load_spec(args.spec)
    out = args.out or Path("out") / f"campaign-{campaign.name}"
    try:
        with progress.bar(total=len(campaign.runs), desc=f"ladder campaign {campaign.name}", unit="run",
                          quiet=progress.is_quiet(args)) as shown:
            summary = run_campaign(campaign, out, scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                                   fresh=args.fresh, progress=shown.update)
    except KeyboardInterrupt:
        print(f"ladder campaign: the finished runs are kept in {out}/; the same command resumes the campaign",
              file=sys.stderr)
        raise
    computed_per_s = summary.computed / summary.wall_s if summary.wall_s > 0 else 0.0
    print(f"campaign {campaign.name}: {summary.total} runs, {summary.skipped} skipped (done before), "
          f"{summary.computed} computed, {summary.failed} failed, {_engine(args)}")
    print(f"{summary.passed} of {summary.rows} runs pass every bound; wall {summary.wall_s:.1f} s, "
          f"{computed_per_s:.2f} runs/s computed")
    if summary.ignored:
        print(f"ignored {summary.ignored} rows of the store whose inputs are no run of this campaign file")
    for failure in summary.failures[:SHOWN_FAILURES]:
        print(f"run {failure.index} (key {failure.key[:16]}) raised {failure.message}; its inputs: "
              f"{_inputs_text(campaign.runs[failure.index].inputs)}")
    if summary.failed > SHOWN_FAILURES:
        print(f"... and {summary.failed - SHOWN_FAILURES} more runs raised")
    if summary.failed:
        print("the runs that raised have no row: the same command retries them (and only them)")
    print(f"results: {summary.runs_path}")
    if not args.no_report and summary.rows:
        from tools.campaign.report import write_report

        report = write_report(summary.runs_path, out, name=campaign.name)
        page = next((path for path in report if path.name == REPORT_PAGE), report[0])
        print(f"report: {page} and {len(report) - 1} more files in {out}/")
    elif not args.no_report:
        print("no run finished: no report")
    return 1 if summary.failed or summary.passed < summary.rows else 0


def _engine(args: argparse.Namespace) -> str:
    """Where the runs ran, in words."""
    from tools.campaign.engine import default_workers

    if args.serial:
        return "serially in this process"
    if args.scheduler:
        return f"on the cluster of {args.scheduler}"
    return f"on a local cluster of {args.workers or default_workers()} worker processes"


def _inputs_text(inputs: Mapping[str, object]) -> str:
    """A run's inputs as ``name = value, ...``."""
    return ", ".join(f"{name} = {value!r}" for name, value in inputs.items())
