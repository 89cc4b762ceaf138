"""Closed loop over CAN: the plant node and the ECU node on one bus (docs/hil.md).

Default: lock-step on a simulated clock (reproducible to the bit from --seed), both
nodes in this process on python-can's virtual bus. With -i udp_multicast the ECU runs
in a second process (`ladder ecu`) and follows the plant's clock through the lock-step
protocol; with -i socketcan -c vcan0 both nodes use vcan0. --realtime runs on the wall
clock and reports cycle jitter and overruns. Prints the bus, ECU and plant figures.
"""
from __future__ import annotations

import argparse
import queue
import subprocess
import sys
import threading
import time

from can_io.nodes.hil import HilScenario, make_ecu_node, make_plant_node, run_hil, run_plant_lockstep
from can_io.nodes.realtime import run_hil_realtime, run_plant_realtime
from tools.errors import UserError
from tools.hil import common

VERB = "hil"
CHILD_READY_TIMEOUT_S = 60.0
CHILD_EXIT_TIMEOUT_S = 30.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common.add_scenario_arguments(parser)
    common.add_controller_arguments(parser)
    common.add_ecu_timing_argument(parser)
    common.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    common.check_run_arguments(args)
    name, scenario = common.scenario_from_args(args)
    end_us = scenario.end_us()
    interface = common.interface_of(args)
    two_processes = interface == "udp_multicast"
    over = f"{interface} ({'two processes' if two_processes else 'one process'})"
    start = time.perf_counter()
    if two_processes:
        lines = _two_processes(args, scenario)
    elif args.realtime:
        lines = _one_process_realtime(args, scenario)
    else:
        lines = _one_process_lockstep(args, scenario)
    print(common.run_line(VERB, args.realtime, over, end_us, time.perf_counter() - start))
    print(common.scenario_line(name, scenario))
    print("\n".join(lines))
    return 0


def _one_process_lockstep(args: argparse.Namespace, scenario: HilScenario) -> list[str]:
    with common.opened_buses(args, 2) as buses, common.lockstep_trace(args.trace) as (writer, on_delivery):
        result = run_hil(scenario, (buses[0], buses[1]), on_delivery, common.Progress(VERB, scenario.end_us()))
    return common.result_lines(result) + common.trace_line(writer)


def _one_process_realtime(args: argparse.Namespace, scenario: HilScenario) -> list[str]:
    plant, ecu = make_plant_node(scenario), make_ecu_node(scenario)
    with common.opened_buses(args, 2) as buses, common.bus_tap(args.trace, args) as writer:
        result = run_hil_realtime(plant, ecu, (buses[0], buses[1]), scenario.end_us() / 1e6, args.rt_priority)
    return (common.jitter_lines(result.ecu, result.plant) + common.ecu_lines(ecu)
            + common.plant_lines(plant.trajectory(), plant.valve_closures) + common.trace_line(writer))


class _Child:
    """The `ladder ecu` process of a two-process run; its output lines are collected."""

    def __init__(self, argv: list[str]) -> None:
        self.process = subprocess.Popen(argv, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                line = self.lines.get(timeout=remaining)
            except queue.Empty:
                break
            if line is None:
                raise UserError(f"the ECU process ended before it was ready (exit {self.process.wait()})", 3)
            if line.startswith("ladder ecu: ready"):
                return
        raise UserError(f"the ECU process was not ready within {timeout_s:g} s", 3)

    def finish(self) -> list[str]:
        """Wait for the process; its output lines (UserError if it failed)."""
        try:
            code = self.process.wait(timeout=CHILD_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise UserError(f"the ECU process did not end within {CHILD_EXIT_TIMEOUT_S:g} s after the run", 3) from None
        self._reader.join(timeout=5)
        lines = []
        while (line := self.lines.get()) is not None:
            if not line.startswith("ladder ecu: ready"):
                lines.append(line)
        if code != 0:
            raise UserError(f"the ECU process failed (exit {code}); its error is printed above", 3)
        return lines

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _two_processes(args: argparse.Namespace, scenario: HilScenario) -> list[str]:
    make_plant_node(scenario)  # refuses a bad scenario before the ECU process starts
    duration_s = scenario.end_us() / 1e6
    argv = [sys.executable, "-m", "tools.cli", "ecu", *common.bus_argv(args), "--controller", scenario.controller,
            "--mode", scenario.mode, "--observer", scenario.observer, "--connect-timeout", str(args.connect_timeout)]
    if args.realtime:
        argv += ["--realtime", "--duration", repr(duration_s), "--rt-priority", str(args.rt_priority)]
    child = _Child(argv)
    try:
        child.wait_ready(CHILD_READY_TIMEOUT_S)
        if args.realtime:
            plant = make_plant_node(scenario)
            with common.opened_buses(args, 1) as (bus,), common.bus_tap(args.trace, args) as writer:
                report = run_plant_realtime(plant, bus, duration_s, priority=args.rt_priority)
            lines = common.jitter_lines(report) + common.plant_lines(plant.trajectory(), plant.valve_closures)
        else:
            with common.opened_buses(args, 1) as (bus,), common.lockstep_trace(args.trace) as (writer, on_delivery):
                result = run_plant_lockstep(scenario, bus, args.connect_timeout, on_delivery,
                                            common.Progress(VERB, scenario.end_us()))
            lines = common.result_lines(result)
        return lines + child.finish() + common.trace_line(writer)
    finally:
        child.stop()
