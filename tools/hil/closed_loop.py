"""Closed loop over CAN: the plant node and the ECU node on one bus (docs/hil.md).

Default: lock-step on a simulated clock (reproducible to the bit from --seed), both
nodes in this process on python-can's virtual bus. With -i udp_multicast the ECU runs
in a second process (`ladder ecu`) and follows the plant's clock through the lock-step
protocol; with -i socketcan -c vcan0 both nodes use vcan0. --realtime runs on the wall
clock and reports cycle jitter and overruns. Prints the bus, ECU and plant figures.
"""
from __future__ import annotations

import argparse
import time

from tools.hil import options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_scenario_arguments(parser)
    options.add_controller_arguments(parser)
    options.add_ecu_timing_argument(parser)
    options.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from tools import interrupt  # the buses, nodes and reports load when the verb runs, not for --help
    from tools.hil import output, runs, setup

    setup.check_run_arguments(args)
    name, scenario = setup.scenario_from_args(args)
    interface = setup.interface_of(args)
    two_processes = interface == "udp_multicast"
    over = f"{interface} ({'two processes' if two_processes else 'one process'})"
    start = time.perf_counter()
    with interrupt.stoppable() as stop:
        if two_processes:
            outcome = runs.two_processes(args, scenario, stop)
        elif args.realtime:
            outcome = runs.one_process_realtime(args, scenario, stop)
        else:
            outcome = runs.one_process_lockstep(args, scenario, stop)
    return output.print_report(runs.VERB, args.realtime, over, name, scenario, outcome, start)


