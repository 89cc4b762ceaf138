"""Closed loop over CAN: the plant node and the ECU node on one bus (docs/hil.md).

Default: lock-step on a simulated clock (reproducible to the bit from --seed), both
nodes in this process on python-can's virtual bus. With -i udp_multicast the ECU runs
in a second process (`ladder ecu`) and follows the plant's clock through the lock-step
protocol; with -i socketcan -c vcan0 both nodes use vcan0. --realtime runs on the wall
clock and reports cycle jitter and overruns. Prints the bus, ECU and plant figures.
"""
from __future__ import annotations

import argparse

from tools.hil import options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_scenario_arguments(parser)
    options.add_controller_arguments(parser)
    options.add_ecu_timing_argument(parser)
    options.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    from tools.hil import runs  # the buses, nodes and reports load when the verb runs, not for --help

    return runs.run_and_report("hil", args, runs.hil, runs.hil_over)
