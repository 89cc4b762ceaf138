"""The on-line strain-gain study (docs/controller.md section 5, "On-line adaptation").

Runs ``campaigns/acceptance.toml``'s runs with ``controller = "design"`` through
``tools.campaign.evaluate`` (the figures and bounds of ``ladder run``), without the estimate
(``off``: ``ControllerConfig.adaptation`` False) and with it (``on``, the default; :data:`VARIANTS`), for ``--replicas`` seeds a run
(the seed from the run's key and its replica number), and prints one line a run and the failures.

    PYTHONPATH=. python docs/studies/online_adaptation.py [--min-length 40 | --lengths 12,40,50]
        [--replicas 1] [--first-replica 0] [--workers 2] [--variants off,on] [--controller design|fixed]

``--controller fixed`` runs the fixed-point cycle, which always estimates (variant ``on`` only):
the acceptance grid on other seeds (docs/controller.md section 8).
"""
from __future__ import annotations

import argparse
import functools
import math
import multiprocessing
from pathlib import Path

FIGURES = ("move.peak_ratio.full", "move.residual_ratio.full", "move.residual_m.full", "push.settle_periods",
           "observer.improvement.mimo")


#: the variants: name -> ControllerConfig's adaptation options
VARIANTS = {"off": {"adaptation": False}, "on": {"adaptation": True}}


def _evaluate(item: tuple[str, object]) -> dict:
    adapt, run = item
    import tools.core.scenario as scenario
    from firmware_ref.design.controller import ControllerConfig
    from tools.campaign.evaluate import evaluate, scenario_of

    # the one place the loops make their ControllerConfig (tools.core.scenario.controller_config);
    # checked, since patching a name the loops no longer use would run the committed controller
    scenario.ControllerConfig = functools.partial(ControllerConfig, **VARIANTS[adapt])  # type: ignore[misc]
    config = scenario.controller_config(scenario_of(run))  # type: ignore[arg-type]
    if config.adaptation != VARIANTS[adapt]["adaptation"]:
        raise RuntimeError("the ControllerConfig patch did not reach the loops: update _evaluate")
    row = evaluate(run)  # type: ignore[arg-type]
    row["adapt"] = adapt
    return row


def _print(row: dict) -> None:
    values = " ".join("nan" if math.isnan(row[f]) else f"{row[f]:.4g}" for f in FIGURES)
    print(f"{row['adapt']} {row['length_m']} {row['payload_kg']:.0f} {row['stiffness_factor']} "
          f"{row['lever'][6:11]} {row['replica']} {values} {'PASS' if row['pass'] else 'FAIL'}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--min-length", type=float, default=40.0)
    parser.add_argument("--replicas", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--lengths", default=None, help="comma-separated lengths (m) instead of --min-length")
    parser.add_argument("--first-replica", type=int, default=0)
    parser.add_argument("--variants", default="off,on")
    parser.add_argument("--controller", choices=("design", "fixed"), default="design")
    args = parser.parse_args()
    if args.controller == "fixed" and args.variants != "on":
        parser.error("the fixed-point cycle always estimates the strain gain: use --variants on with --controller fixed")
    lengths = None if args.lengths is None else {float(length) for length in args.lengths.split(",")}
    from tools.campaign.runs import Run
    from tools.campaign.spec import load_spec

    campaign = load_spec(Path(__file__).resolve().parents[2] / "campaigns" / "acceptance.toml")
    replicas = range(args.first_replica, args.first_replica + args.replicas)
    runs = [Run.of(run.index * len(replicas) + number, {**run.inputs, "controller": args.controller, "replica": replica})
            for run in campaign.runs
            if (float(run.inputs["length_m"]) in lengths if lengths else float(run.inputs["length_m"]) >= args.min_length)
            for number, replica in enumerate(replicas)]
    items = [(adapt, run) for adapt in args.variants.split(",") for run in runs]
    with multiprocessing.Pool(args.workers) as pool:
        rows = []
        print("adapt L payload k lever replica " + " ".join(FIGURES) + " pass", flush=True)
        for row in pool.imap(_evaluate, items, chunksize=1):
            rows.append(row)
            _print(row)
    for adapt in args.variants.split(","):
        mine = [row for row in rows if row["adapt"] == adapt]
        failing = [f"{row['length_m']}m/{row['payload_kg']:.0f}/{row['stiffness_factor']}/{row['lever'][6:11]}/"
                   f"{row['replica']}:" + ",".join(k[5:] for k, v in row.items() if k.startswith("pass.") and v is False)
                   for row in mine if not row["pass"]]
        print(f"adapt={adapt}: {len(mine) - len(failing)} pass / {len(failing)} fail: {' '.join(failing)}")


if __name__ == "__main__":
    main()
