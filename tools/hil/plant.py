"""The plant node alone on a bus: it drives an ECU elsewhere (`ladder ecu`, or a real
ECU on a CAN interface: the hardware-in-the-loop use).

Default: lock-step, as the time master of a `ladder ecu` process (lock-step protocol,
docs/hil.md). --realtime: sensor frames on the wall clock for the scenario's duration,
valve commands applied as they arrive, then the jitter report.
"""
from __future__ import annotations

import argparse
import time

from tools.hil import options

VERB = "plant"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_scenario_arguments(parser)
    options.add_ecu_timing_argument(parser)
    options.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from tools import interrupt  # the bus and the node load when the verb runs, not for --help
    from tools.hil import output, runs, setup

    setup.check_run_arguments(args)
    name, scenario = setup.scenario_from_args(args)
    interface = setup.interface_of(args)
    start = time.perf_counter()
    with interrupt.stoppable() as stop:
        outcome = runs.plant_side(VERB, args, scenario, stop)
    return output.print_report(VERB, args.realtime, interface, name, scenario, outcome, start)
