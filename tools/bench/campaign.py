"""Speed of a campaign (``ladder bench campaign``): runs per wall second of a small campaign (the first
--runs runs of --spec) serially in this process and on a local dask cluster of 1 and of 2 worker
processes (``tools.campaign.engine``), median of repeats, each into a new folder. A cluster's figure
includes its start-up and the workers' imports (what a user waits for); the serial one does not
include the imports (one run is evaluated first). On a shared machine compare the figures as ratios
from the same run."""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from tools import argtypes
from tools.bench import add_repeats, median_of, positive_count
from tools.errors import UserError

#: the spec measured by default (the repository's Monte Carlo campaign)
DEFAULT_SPEC = Path(__file__).resolve().parents[2] / "campaigns" / "monte_carlo.toml"
#: (label, run_campaign options) of each engine measured
ENGINES = (("serial", {"serial": True}), ("1 worker", {"workers": 1}), ("2 workers", {"workers": 2}))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--spec", type=argtypes.existing_file, default=DEFAULT_SPEC, metavar="FILE",
                        help=f"campaign file (default {DEFAULT_SPEC.parent.name}/{DEFAULT_SPEC.name})")
    parser.add_argument("--runs", type=positive_count, default=8, metavar="N",
                        help="its first N runs make the campaign measured (default 8)")
    add_repeats(parser, 1, "campaigns per engine (median)")


def run(args: argparse.Namespace) -> int:
    from tools.campaign.engine import run_campaign
    from tools.campaign.evaluate import evaluate
    from tools.campaign.runs import Campaign
    from tools.campaign.spec import load_spec

    if not args.spec.is_file():  # the default (a given --spec is checked by argparse)
        raise UserError(f"--spec {args.spec}: no such file; give a campaign file")
    whole = load_spec(args.spec)
    campaign = Campaign(whole.name, whole.source_sha256, whole.runs[:args.runs])
    count = len(campaign.runs)
    evaluate(campaign.runs[0])  # the imports and caches of this process, before the serial figure
    rates = {}
    for label, options in ENGINES:
        failed = []

        def once() -> None:
            with tempfile.TemporaryDirectory(prefix="bench-campaign-") as folder:
                failed.append(run_campaign(campaign, Path(folder) / "out", **options).failed)

        seconds = median_of(args.repeats, once)
        rates[label] = count / seconds
        raised = f"; runs that raised: {max(failed)}" if any(failed) else ""
        print(f"campaign {campaign.name}, first {count} runs, {label}: {rates[label]:.2f} runs/s "
              f"({seconds:.1f} s, median of {args.repeats}{raised})")
    print(f"2 workers / 1 worker: {rates['2 workers'] / rates['1 worker']:.2f}x; "
          f"1 worker / serial: {rates['1 worker'] / rates['serial']:.2f}x (the cluster's start-up and imports)")
    return 0
