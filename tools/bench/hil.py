"""Speed and timing of the CAN closed loop: lock-step throughput and real-time jitter.

``ladder bench hil`` prints

- the builds that ran (mypyc-compiled or interpreted: ``can_io``, ``firmware_ref.fixed``);
- lock-step: simulated s per wall s of the paper's run (20 s), both nodes in one
  process, in memory and over python-can's virtual bus, with the fixed-point firmware
  cycle and with the design controller. The four setups take turns in every repeat,
  so their medians share the machine's load and compare as ratios; from them the cost
  of the virtual bus per frame and the fixed-point cycle's share of the run;
- breakdown (``--breakdown``): where the in-memory run's time goes, per simulated s:
  each part replaced by a replay of what it did in one recorded run (the fixed-point
  cycle by its outputs, a node by its frames) or run alone on the calls it received,
  in CPU time (``time.thread_time``: less disturbed by other jobs than the wall clock);
- real time (``--realtime``): `ladder hil --realtime -i udp_multicast` (ECU and plant in
  two processes, 10 ms ECU cycle) for ``--duration`` s (default 60), with both jitter reports.

Options: ``--duration S``, ``--repeats N``, ``--breakdown``, ``--realtime``, ``--skip-lockstep``.
"""
from __future__ import annotations

import argparse
import os

from tools import argtypes
from tools.bench import add_repeats


def bench_realtime(duration_s: float = 60.0) -> int:
    """Run the real-time acceptance run over udp_multicast (two processes) and print its
    reports; without its progress bar, whose redraws would share the measured process."""
    from tools import cli

    port = 20_000 + os.getpid() % 10_000
    print(f"real time, 10 ms ECU cycle, ECU and plant in two processes over udp_multicast (port {port}), "
          f"{duration_s:g} s:", flush=True)
    return cli.main(["hil", "--realtime", "-i", "udp_multicast", "--bus-kwargs", f"port={port}",
                     "--duration", repr(duration_s), "--profile", "raise_full", "--quiet"])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 5, "lock-step repeats")
    parser.add_argument("--breakdown", action="store_true", help="also where the lock-step run's time goes")
    parser.add_argument("--realtime", action="store_true", help="also the real-time run over udp_multicast")
    parser.add_argument("--duration", type=argtypes.positive_seconds, default=60.0, metavar="S", help="real-time run length (default 60)")
    parser.add_argument("--skip-lockstep", action="store_true", help="no lock-step figures (with --realtime: that run only)")


def run(args: argparse.Namespace) -> int:
    if not args.skip_lockstep:
        from tools.bench import lockstep  # the nodes and the bus load when it runs, not for --help

        lockstep.bench_lockstep(args.repeats)
        if args.breakdown:
            lockstep.bench_breakdown(args.repeats)
    if args.realtime:
        return bench_realtime(args.duration)
    return 0
