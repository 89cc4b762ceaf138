"""The plant node alone on a bus: it drives an ECU elsewhere (`ladder ecu`, or a real
ECU on a CAN interface: the hardware-in-the-loop use).

Default: lock-step, as the time master of a `ladder ecu` process (lock-step protocol,
docs/hil.md). --realtime: sensor frames on the wall clock for the scenario's duration,
valve commands applied as they arrive, then the jitter report.
"""
from __future__ import annotations

import argparse
import time

from can_io.nodes.hil import make_plant_node, run_plant_lockstep
from can_io.nodes.realtime import run_plant_realtime
from tools import interrupt
from tools.hil import common

VERB = "plant"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common.add_scenario_arguments(parser)
    common.add_ecu_timing_argument(parser)
    common.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    common.check_run_arguments(args)
    name, scenario = common.scenario_from_args(args)
    end_us = scenario.end_us()
    interface = common.interface_of(args)
    start = time.perf_counter()
    with common.opened_buses(args, 1) as (bus,), interrupt.stoppable() as stop:
        if args.realtime:
            plant = make_plant_node(scenario)
            with common.bus_tap(args.trace, args) as writer, common.wall_clock(end_us / 1e6, stop) as covered:
                report = run_plant_realtime(plant, bus, end_us / 1e6, stop=stop, priority=args.rt_priority)
            lines = common.jitter_lines(report) + common.plant_lines(plant.trajectory(), plant.valve_closures)
            covered_s = covered()
        else:
            with common.lockstep_trace(args.trace) as (writer, on_delivery):
                result = run_plant_lockstep(scenario, bus, args.connect_timeout, on_delivery,
                                            common.Progress(VERB, end_us), stop)
            lines, covered_s = common.result_lines(result), result.bus.end_us / 1e6
    print(common.run_line(VERB, args.realtime, interface, round(covered_s * 1e6), time.perf_counter() - start))
    print(common.scenario_line(name, scenario))
    print("\n".join(lines + common.trace_line(writer)))
    return interrupt.finish(VERB, common.kept(writer, covered_s))
