"""The plant node alone on a bus: it drives an ECU elsewhere (`ladder ecu`, or a real
ECU on a CAN interface: the hardware-in-the-loop use).

Default: lock-step, as the time master of a `ladder ecu` process (lock-step protocol,
docs/hil.md). --realtime: sensor frames on the wall clock for the scenario's duration,
valve commands applied as they arrive, then the jitter report.
"""
from __future__ import annotations

import argparse

from tools.hil import options

def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_scenario_arguments(parser)
    options.add_ecu_timing_argument(parser)
    options.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from tools.hil import runs  # the bus and the node load when the verb runs, not for --help

    return runs.run_and_report("plant", args, runs.plant_side)
