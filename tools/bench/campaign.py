"""Speed of a campaign (``ladder bench campaign``): runs per wall second of a small campaign (the first
--runs runs of --spec) serially in this process and on a local dask cluster of 1 and of 2 worker
processes (``tools.campaign.engine``), median of repeats, each into a new folder. The cluster
figures are of a warm cluster (started, and the campaign run once, before the repeats: the workers
have imported the project); the first campaign on a new cluster is printed apart, start-up and
imports included (what a user waits for once). The serial figure's process has evaluated one run
first. On a shared machine compare the figures as ratios from the same run."""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from tools import argtypes
from tools.bench import add_repeats, median_of, positive_count
from tools.errors import UserError

#: the spec measured by default (the repository's Monte Carlo campaign)
DEFAULT_SPEC = Path(__file__).resolve().parents[2] / "campaigns" / "monte_carlo.toml"
#: worker counts of the local clusters measured
WORKER_COUNTS = (1, 2)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--spec", type=argtypes.existing_file, default=DEFAULT_SPEC, metavar="FILE",
                        help=f"campaign file (default {DEFAULT_SPEC.parent.name}/{DEFAULT_SPEC.name})")
    parser.add_argument("--runs", type=positive_count, default=8, metavar="N",
                        help="its first N runs make the campaign measured (default 8)")
    add_repeats(parser, 3, "campaigns per engine (median)")


def run(args: argparse.Namespace) -> int:
    from tools.campaign.engine import default_workers, local_cluster, run_campaign
    from tools.campaign.evaluate import evaluate
    from tools.campaign.runs import Campaign
    from tools.campaign.spec import load_spec

    if not args.spec.is_file():  # the default (a given --spec is checked by argparse)
        raise UserError(f"--spec {args.spec}: no such file; give a campaign file")
    whole = load_spec(args.spec)
    campaign = Campaign(whole.name, whole.source_sha256, whole.runs[:args.runs])
    count = len(campaign.runs)
    raised: list[int] = []

    def once(**options: Any) -> None:
        with tempfile.TemporaryDirectory(prefix="bench-campaign-") as folder:
            raised.append(run_campaign(campaign, Path(folder) / "out", **options).failed)

    def line(label: str, seconds: float, how: str) -> float:
        print(f"campaign {campaign.name}, first {count} runs, {label}: {count / seconds:.2f} runs/s "
              f"({seconds:.1f} s, {how})")
        return count / seconds

    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {default_workers()} cores")
    evaluate(campaign.runs[0])  # the imports and caches of this process, before the serial figure
    rates = {"serial": line("serial", median_of(args.repeats, lambda: once(serial=True)), f"median of {args.repeats}")}
    for workers in WORKER_COUNTS:
        label = f"{workers} worker{'s' if workers > 1 else ''}"
        start = time.perf_counter()
        with local_cluster(workers) as cluster:
            address = cluster.scheduler_address
            once(scheduler=address)
            line(f"{label}, a new cluster", time.perf_counter() - start, "its start-up and the workers' imports included")
            rates[label] = line(f"{label}, warm", median_of(args.repeats, lambda: once(scheduler=address)),
                                f"median of {args.repeats}")
    print(f"2 workers / 1 worker: {rates['2 workers'] / rates['1 worker']:.2f}x; "
          f"1 worker / serial: {rates['1 worker'] / rates['serial']:.2f}x"
          + (f"; runs that raised: {max(raised)}" if any(raised) else ""))
    return 0
