"""Closed loop over CAN: the plant node and the ECU node on one bus (docs/hil.md).

Default: lock-step on a simulated clock (reproducible to the bit from --seed), both
nodes in this process on python-can's virtual bus. With -i udp_multicast the ECU runs
in a second process (`ladder ecu`) and follows the plant's clock through the lock-step
protocol; with -i socketcan -c vcan0 both nodes use vcan0. --realtime runs on the wall
clock and reports cycle jitter and overruns. Prints the bus, ECU and plant figures.
"""
from __future__ import annotations

import argparse
import ctypes
import queue
import signal
import subprocess
import sys
import threading
import time

from can_io.nodes.hil import HilScenario, make_ecu_node, make_plant_node, run_hil, run_plant_lockstep
from can_io.nodes.realtime import run_hil_realtime, run_plant_realtime
from can_io.nodes.trace import TraceWriter
from tools import interrupt
from tools.errors import UserError
from tools.hil import common

VERB = "hil"
CHILD_READY_TIMEOUT_S = 60.0
CHILD_EXIT_TIMEOUT_S = 30.0
#: prctl option: the signal a process gets when its parent ends (linux/prctl.h)
PR_SET_PDEATHSIG = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common.add_scenario_arguments(parser)
    common.add_controller_arguments(parser)
    common.add_ecu_timing_argument(parser)
    common.add_run_arguments(parser)


def main(args: argparse.Namespace) -> int:
    common.check_run_arguments(args)
    name, scenario = common.scenario_from_args(args)
    interface = common.interface_of(args)
    two_processes = interface == "udp_multicast"
    over = f"{interface} ({'two processes' if two_processes else 'one process'})"
    start = time.perf_counter()
    with interrupt.stoppable() as stop:
        if two_processes:
            lines, writer, covered_s = _two_processes(args, scenario, stop)
        elif args.realtime:
            lines, writer, covered_s = _one_process_realtime(args, scenario, stop)
        else:
            lines, writer, covered_s = _one_process_lockstep(args, scenario, stop)
    print(common.run_line(VERB, args.realtime, over, round(covered_s * 1e6), time.perf_counter() - start))
    print(common.scenario_line(name, scenario))
    print("\n".join(lines + common.trace_line(writer)))
    return interrupt.finish(VERB, common.kept(writer, covered_s))


#: what a run path returns: report lines, its trace, the time its report covers (s)
Outcome = tuple[list[str], TraceWriter | None, float]


def _one_process_lockstep(args: argparse.Namespace, scenario: HilScenario, stop: threading.Event) -> Outcome:
    with common.opened_buses(args, 2) as buses, common.lockstep_trace(args.trace) as (writer, on_delivery):
        result = run_hil(scenario, (buses[0], buses[1]), on_delivery, common.Progress(VERB, scenario.end_us()),
                         stop=stop)
    return common.result_lines(result), writer, result.bus.end_us / 1e6


def _one_process_realtime(args: argparse.Namespace, scenario: HilScenario, stop: threading.Event) -> Outcome:
    plant, ecu = make_plant_node(scenario), make_ecu_node(scenario)
    with common.opened_buses(args, 2) as buses, common.bus_tap(args.trace, args) as writer, \
            common.wall_clock(scenario.end_us() / 1e6, stop) as covered:
        result = run_hil_realtime(plant, ecu, (buses[0], buses[1]), scenario.end_us() / 1e6, args.rt_priority, stop)
    lines = (common.jitter_lines(result.ecu, result.plant) + common.ecu_lines(ecu)
             + common.plant_lines(plant.trajectory(), plant.valve_closures))
    return lines, writer, covered()


class _Child:
    """The `ladder ecu` process of a two-process run; its output lines are collected.

    It runs in its own session (a Ctrl-C in the terminal reaches the parent only, which
    stops it) and receives SIGTERM when the parent dies, even by SIGKILL (Linux:
    ``PR_SET_PDEATHSIG``), so it never outlives the run."""

    def __init__(self, argv: list[str]) -> None:
        self.process = subprocess.Popen(argv, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                                        start_new_session=True, preexec_fn=_terminate_with_parent)
        self.interrupted = False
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
        if code != 0 and not (self.interrupted and code == interrupt.exit_code(signal.SIGTERM)):
            raise UserError(f"the ECU process failed (exit {code}); its error is printed above", 3)
        return lines

    def interrupt(self) -> None:
        """Stop the process as a stop signal stops a verb: it reports what it ran."""
        if self.process.poll() is None:
            self.interrupted = True
            self.process.send_signal(signal.SIGTERM)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _terminate_with_parent() -> None:
    """In the child, before it runs: SIGTERM when the parent ends (Linux; elsewhere the
    parent's own stop handling ends it)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _two_processes(args: argparse.Namespace, scenario: HilScenario, stop: threading.Event) -> Outcome:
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
            with common.opened_buses(args, 1) as (bus,), common.bus_tap(args.trace, args) as writer, \
                    common.wall_clock(duration_s, stop) as covered:
                report = run_plant_realtime(plant, bus, duration_s, stop=stop, priority=args.rt_priority)
            if stop.is_set():
                child.interrupt()
            lines = common.jitter_lines(report) + common.plant_lines(plant.trajectory(), plant.valve_closures)
            covered_s = covered()
        else:  # a stopped lock-step run ends the ECU process by its END
            with common.opened_buses(args, 1) as (bus,), common.lockstep_trace(args.trace) as (writer, on_delivery):
                result = run_plant_lockstep(scenario, bus, args.connect_timeout, on_delivery,
                                            common.Progress(VERB, scenario.end_us()), stop)
            lines, covered_s = common.result_lines(result), result.bus.end_us / 1e6
        return lines + child.finish(), writer, covered_s
    finally:
        child.stop()
