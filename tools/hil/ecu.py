"""The ECU node alone on a bus: it faces a plant elsewhere (`ladder plant`, or real
sensors and valve on a CAN interface).

Default: lock-step, following a `ladder plant` process through the lock-step protocol
until that run ends. --realtime: free-running 10 ms cycles on the wall clock for
--duration s (default 60), then the jitter report. --params FILE: the controller's
tables generated from FILE (as the plant's side of the run does). --firmware PATH: a
firmware build (ours: the C ECU, `make -C firmware_ref/c ecu`) as the ECU process on
socketcan, lock-step by default or --realtime (tools/hil/firmware.py).
"""
from __future__ import annotations

import argparse

from tools import argtypes
from tools.hil import options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_params_arguments(options.add_controller_arguments(parser))
    parser.add_argument("--duration", type=argtypes.positive_seconds, default=options.DEFAULT_REALTIME_S, metavar="S",
                        help=f"with --realtime: how long to run (default {options.DEFAULT_REALTIME_S:g} s)")
    options.add_run_arguments(parser)
    options.add_firmware_argument(parser)


def main(args: argparse.Namespace) -> int:
    if args.firmware is not None:
        return firmware_main(args)
    from can_io.nodes.realtime import run_ecu_realtime  # the bus and the node load when the verb runs
    from can_io.nodes.sync import serve_lockstep_ecu
    from tools import interrupt, progress
    from tools.core.nodes import make_ecu_node
    from tools.hil import output, setup

    setup.check_run_arguments(args)
    ecu = make_ecu_node(setup.controller_scenario(args))
    interface = setup.interface_of(args)
    with setup.opened_buses(args, 1) as (bus,), interrupt.stoppable() as stop:
        print(f"ladder ecu: ready on {interface} ({output.controller_label(ecu.controller)})", flush=True)
        if args.realtime:
            with output.bus_tap(args.trace, args) as writer, output.wall_clock(args.duration, stop) as covered, \
                    output.realtime_progress("ecu", args.duration, lambda: output.ecu_status(ecu),
                                             progress.is_quiet(args)):
                report = run_ecu_realtime(ecu, bus, args.duration, stop=stop, priority=args.rt_priority)
            lines, covered_s = output.jitter_lines(report), covered()
        else:
            with output.lockstep_trace(args.trace) as (writer, on_frame):
                served = serve_lockstep_ecu(bus, ecu, args.connect_timeout, on_frame=on_frame, stop=stop)
            lines = [f"  ECU lock-step: {served.cycles} cycles to t = {served.end_us / 1e6:g} s, "
                     f"{served.received} frames received, {served.sent} sent",
                     f"  ECU {served.bus_errors.describe()}"]
            covered_s = served.end_us / 1e6
    print(f"ladder ecu: {'real time' if args.realtime else 'lock-step'} over {interface}")
    print("\n".join(lines + output.ecu_lines(ecu) + output.trace_line(writer)))
    return interrupt.finish("ecu", output.kept(writer, covered_s))


def firmware_main(args: argparse.Namespace) -> int:
    """`ladder ecu --firmware PATH`: the firmware process on socketcan, lock-step or --realtime; its exit code."""
    from tools.hil import firmware, setup

    path = firmware.check_firmware_arguments(args)
    scenario = setup.controller_scenario(args)
    return firmware.run_firmware(firmware.firmware_argv(path, args, scenario.mode, scenario.observer))
