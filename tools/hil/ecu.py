"""The ECU node alone on a bus: it faces a plant elsewhere (`ladder plant`, or real
sensors and valve on a CAN interface).

Default: lock-step, following a `ladder plant` process through the lock-step protocol
until that run ends. --realtime: free-running 10 ms cycles on the wall clock for
--duration s (default 60), then the jitter report.
"""
from __future__ import annotations

import argparse

from can_io.nodes.hil import make_ecu_node
from can_io.nodes.realtime import run_ecu_realtime
from can_io.nodes.sync import serve_lockstep_ecu
from tools import argtypes, interrupt
from tools.hil import common


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common.add_controller_arguments(parser)
    parser.add_argument("--duration", type=argtypes.positive_seconds, default=common.DEFAULT_REALTIME_S, metavar="S",
                        help=f"with --realtime: how long to run (default {common.DEFAULT_REALTIME_S:g} s)")
    common.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    common.check_run_arguments(args)
    ecu = make_ecu_node(common.controller_scenario(args))
    interface = common.interface_of(args)
    with common.opened_buses(args, 1) as (bus,), interrupt.stoppable() as stop:
        print(f"ladder ecu: ready on {interface} ({type(ecu.controller).__name__})", flush=True)
        if args.realtime:
            with common.bus_tap(args.trace, args) as writer, common.wall_clock(args.duration, stop) as covered:
                report = run_ecu_realtime(ecu, bus, args.duration, stop=stop, priority=args.rt_priority)
            lines, covered_s = common.jitter_lines(report), covered()
        else:
            with common.lockstep_trace(args.trace) as (writer, on_frame):
                served = serve_lockstep_ecu(bus, ecu, args.connect_timeout, on_frame=on_frame, stop=stop)
            lines = [f"  ECU lock-step: {served.cycles} cycles to t = {served.end_us / 1e6:g} s, "
                     f"{served.received} frames received, {served.sent} sent",
                     f"  ECU {served.bus_errors.describe()}"]
            covered_s = served.end_us / 1e6
    print(f"ladder ecu: {'real time' if args.realtime else 'lock-step'} over {interface}")
    print("\n".join(lines + common.ecu_lines(ecu) + common.trace_line(writer)))
    return interrupt.finish("ecu", common.kept(writer, covered_s))
