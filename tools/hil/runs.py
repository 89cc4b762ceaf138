"""How `ladder hil` and `ladder plant` run: from the options to the report
(:func:`run_and_report`); `ladder hil` both nodes in this process in lock-step or on the
wall clock, or the ECU in a second process (`ladder ecu`); the plant side alone."""
from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Callable

from can_io.codec import load_codec
from can_io.nodes.realtime import run_hil_realtime, run_plant_realtime
from can_io.nodes.trace import TraceWriter
from tools import interrupt, progress
from tools.core.nodes import make_controller, make_ecu_node, make_plant_node, run_hil, run_plant_lockstep
from tools.core.scenario import Scenario, end_us
from tools.hil import output, setup
from tools.hil.child import LadderProcess

CHILD_READY_TIMEOUT_S = 60.0

#: what a run path returns: report lines, its trace, the time its report covers (s)
Outcome = tuple[list[str], TraceWriter | None, float]
#: a run path: (options, scenario, stop event) -> outcome
RunPath = Callable[[argparse.Namespace, Scenario, threading.Event], Outcome]


def run_and_report(verb: str, args: argparse.Namespace, run: RunPath,
                   over: Callable[[str], str] = str) -> int:
    """`ladder VERB`: the scenario of ``args`` run by ``run`` until it ends or a stop
    signal stops it, then the report (``over``: how the interface is named in it); the
    exit code."""
    setup.check_run_arguments(args)
    name, scenario = setup.scenario_from_args(args)
    interface = setup.interface_of(args)
    start = time.perf_counter()
    with interrupt.stoppable() as stop:
        outcome = run(args, scenario, stop)
    return output.print_report(verb, args.realtime, over(interface), name, scenario, outcome, start)


def hil(args: argparse.Namespace, scenario: Scenario, stop: threading.Event) -> Outcome:
    """`ladder hil`: the ECU in a second process on udp_multicast, else both nodes in this process."""
    if setup.interface_of(args) == "udp_multicast":
        return two_processes(args, scenario, stop)
    if args.realtime:
        return one_process_realtime(args, scenario, stop)
    return one_process_lockstep(args, scenario, stop)


def hil_over(interface: str) -> str:
    """How `ladder hil` names its bus in the report: the interface and how many processes."""
    return f"{interface} ({'two processes' if interface == 'udp_multicast' else 'one process'})"


def one_process_lockstep(args: argparse.Namespace, scenario: Scenario, stop: threading.Event) -> Outcome:
    with setup.opened_buses(args, 2) as buses, output.lockstep_trace(args.trace) as (writer, on_delivery), \
            output.lockstep_progress("hil", end_us(scenario), progress.is_quiet(args)) as advance:
        result = run_hil(scenario, (buses[0], buses[1]), on_delivery, advance, stop=stop)
    return output.result_lines(result, scenario), writer, result.bus.end_us / 1e6


def one_process_realtime(args: argparse.Namespace, scenario: Scenario, stop: threading.Event) -> Outcome:
    plant, ecu = make_plant_node(scenario), make_ecu_node(scenario)
    duration_s = end_us(scenario) / 1e6
    with setup.opened_buses(args, 2) as buses, output.bus_tap(args.trace, args) as writer, \
            output.wall_clock(duration_s, stop) as covered, output.realtime_progress(
                "hil", duration_s, lambda: f"{output.ecu_status(ecu)}, {output.plant_status(plant)}",
                progress.is_quiet(args)):
        result = run_hil_realtime(plant, ecu, (buses[0], buses[1]), duration_s, args.rt_priority, stop)
    lines = (output.jitter_lines(result.ecu, result.plant) + output.ecu_lines(ecu)
             + output.plant_lines(plant.trajectory(), plant.valve_closures, scenario))
    return lines, writer, covered()


def two_processes(args: argparse.Namespace, scenario: Scenario, stop: threading.Event) -> Outcome:
    make_plant_node(scenario)  # refuses a bad scenario, and
    make_controller(scenario, load_codec())  # a controller that cannot run, before the ECU process starts
    argv = setup.ecu_argv(args, scenario)
    if args.realtime:
        argv += ["--realtime", "--duration", repr(end_us(scenario) / 1e6), "--rt-priority", str(args.rt_priority)]
    child = LadderProcess(argv)
    try:
        child.wait_ready("ladder ecu: ready", CHILD_READY_TIMEOUT_S)
        lines, writer, covered_s = plant_side(args, scenario, stop, "hil")
        if args.realtime and stop.is_set():
            child.interrupt()  # a stopped lock-step run ends the ECU process by its END
        return lines + child.finish(), writer, covered_s
    finally:
        child.stop()


def plant_side(args: argparse.Namespace, scenario: Scenario, stop: threading.Event, verb: str = "plant") -> Outcome:
    """The plant node alone on the bus of ``args``, facing an ECU elsewhere: on the wall
    clock, or in lock-step as the ECU's time master (`ladder plant`, and the plant's
    process of a two-process `ladder hil`)."""
    end = end_us(scenario)
    with setup.opened_buses(args, 1) as (bus,):
        if args.realtime:
            plant = make_plant_node(scenario)
            with output.bus_tap(args.trace, args) as writer, output.wall_clock(end / 1e6, stop) as covered, \
                    output.realtime_progress(verb, end / 1e6, lambda: output.plant_status(plant),
                                             progress.is_quiet(args)):
                report = run_plant_realtime(plant, bus, end / 1e6, stop=stop, priority=args.rt_priority)
            lines = output.jitter_lines(report) + output.plant_lines(plant.trajectory(), plant.valve_closures, scenario)
            return lines, writer, covered()
        with output.lockstep_trace(args.trace) as (writer, on_delivery), \
                output.lockstep_progress(verb, end, progress.is_quiet(args)) as advance:
            result = run_plant_lockstep(scenario, bus, args.connect_timeout, on_delivery, advance, stop)
        return output.result_lines(result, scenario), writer, result.bus.end_us / 1e6
