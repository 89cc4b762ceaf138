"""What `ladder hil|ecu|plant` write and print: traces, progress and the report lines."""
from __future__ import annotations

import argparse
import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import can

from can_io.bus import bus_options_from_args, open_bus
from can_io.codec import load_codec
from can_io.nodes.ecu import EcuNode, IdentificationCycle
from can_io.nodes.frames import Frame
from can_io.nodes.lockstep import describe_stats
from can_io.nodes.plant import PlantNode
from can_io.nodes.realtime import JitterReport
from can_io.nodes.trace import TraceWriter
from tools import interrupt, progress
from tools.core.nodes import HilResult
from firmware_ref.design.choices import IDENTIFY
from tools.core.scenario import Scenario, end_us, resolve
from tools.hil import move

@contextlib.contextmanager
def lockstep_trace(path: Path | None) -> Iterator[tuple[TraceWriter | None, Callable[[int, Frame], None] | None]]:
    """(writer, on_delivery) recording frames at their simulated reception times (us), written
    from the lock-step epoch (``TraceWriter.record``, ``can_io.nodes.trace.LOCKSTEP_EPOCH_S``)."""
    if path is None:
        yield None, None
        return
    with TraceWriter(path) as writer:
        yield writer, lambda t_us, frame: writer.record(t_us * 1e-6, frame)


@contextlib.contextmanager
def bus_tap(path: Path | None, args: argparse.Namespace) -> Iterator[TraceWriter | None]:
    """A trace of everything on the bus as a listener sees it (real-time runs)."""
    if path is None:
        yield None
        return
    with TraceWriter(path) as writer, open_bus(**bus_options_from_args(args)) as tap:
        notifier = can.Notifier(tap, [writer], timeout=0.05)
        try:
            yield writer
            time.sleep(0.2)  # frames still in flight reach the tap
        finally:
            notifier.stop()


@contextlib.contextmanager
def wall_clock(duration_s: float, stop: threading.Event) -> Iterator[Callable[[], float]]:
    """The wall time a real-time run covered (s), callable after the block: ``duration_s``,
    or the time until it ended when ``stop`` ended it early."""
    start = time.monotonic()
    ended: list[float] = []
    try:
        yield lambda: ended[0]
    finally:
        ended.append(min(duration_s, time.monotonic() - start) if stop.is_set() else duration_s)


#: the bar of a lock-step run: simulated seconds, the time left, how much faster than real time
LOCKSTEP_BAR = "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}<{remaining}{postfix}]"
#: the bar of a real-time run: wall seconds, the time left, cycles and faults so far
REALTIME_BAR = "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}{postfix}]"
#: seconds between two redraws of a real-time run's bar (a thread of its own, off the loops' path)
REALTIME_REFRESH_S = 0.5
#: the E2E verdicts of ``EcuNode.frame_counts`` a real-time bar counts as faults
E2E_FAULTS = ("dlc", "crc", "counter_repeat", "counter_skip", "frames_lost")


@contextlib.contextmanager
def lockstep_progress(verb: str, end_us: int, quiet: bool,
                      file: IO[str] | None = None) -> Iterator[Callable[[int], None] | None]:
    """The ``progress(t_us)`` callback of a lock-step run to ``end_us`` (us): a bar of
    simulated seconds on stderr (``tools.progress``), or None when no bar is drawn."""
    with progress.bar(total=end_us / 1e6, desc=f"ladder {verb}", unit="s", quiet=quiet, file=file,
                      bar_format=LOCKSTEP_BAR, postfix="") as shown:
        if shown.disable:
            yield None
            return

        def advance(t_us: int) -> None:
            elapsed_s = shown.format_dict["elapsed"]
            if elapsed_s > 0:
                shown.set_postfix_str(f"{t_us / 1e6 / elapsed_s:.0f}x real time", refresh=False)
            shown.update(t_us / 1e6 - shown.n)  # redraws at most every 0.1 s (tqdm's mininterval)

        yield advance


@contextlib.contextmanager
def realtime_progress(verb: str, duration_s: float, status: Callable[[], str], quiet: bool,
                      file: IO[str] | None = None) -> Iterator[None]:
    """A bar of the wall seconds of a real-time run of ``duration_s`` (s) on stderr, with
    ``status()`` (cycles, faults so far) after the time left; a thread redraws it every
    :data:`REALTIME_REFRESH_S` until the block ends."""
    with progress.bar(total=duration_s, desc=f"ladder {verb}", unit="s", quiet=quiet, file=file,
                      bar_format=REALTIME_BAR, postfix="") as shown:
        if shown.disable:
            yield
            return
        done = threading.Event()
        start = time.monotonic()

        def redraw() -> None:
            while not done.wait(REALTIME_REFRESH_S):
                shown.n = min(duration_s, time.monotonic() - start)
                shown.set_postfix_str(status())

        drawer = threading.Thread(target=redraw, name=f"ladder {verb} progress", daemon=True)
        drawer.start()
        try:
            yield
        finally:
            done.set()
            drawer.join()


def ecu_status(ecu: EcuNode) -> str:
    """The ECU's cycles and input faults so far (E2E errors, stale latches), for a real-time bar."""
    counts = ecu.frame_counts()
    return f"ECU cycle {ecu.cycle}, E2E errors {sum(counts[kind] for kind in E2E_FAULTS)}, stale {counts['stale']}"


def plant_status(plant: PlantNode) -> str:
    """How often the plant's valve closed for want of a command so far, for a real-time bar."""
    return f"valve closures {plant.valve_closures}"


def scenario_line(name: str, scenario: Scenario) -> str:
    profile = resolve(scenario)[0]
    return (f"  scenario {name}: L = {scenario.length_m:g} m, payload {scenario.payload_kg:g} kg, "
            f"lever {profile.name}, seed {scenario.seed}, {end_us(scenario) / 1e6:g} s")


def controller_label(controller: object) -> str:
    """What runs the ECU's cycle, for a report line: its ``label``, else its class name."""
    return str(getattr(controller, "label", type(controller).__name__))


def ecu_lines(ecu: EcuNode) -> list[str]:
    counts = ecu.frame_counts()
    controller = controller_label(ecu.controller)
    state = getattr(ecu.controller, "state", None)
    return [
        f"  ECU ({controller}): {ecu.cycle} cycles{f', final state {state}' if state else ''}",
        "  ECU received: " + ", ".join(f"{kind} {count}" for kind, count in counts.items()),
        *identification_lines(ecu.controller),
    ]


def identification_lines(controller: object) -> list[str]:
    """What the identification mode did (none for another controller): experiments started
    and run to their end, the latest one's drive gain, flow limit and overtone."""
    if not isinstance(controller, IdentificationCycle):
        return []
    mode, config = controller.mode, controller.config
    line = f"  ECU identification: {mode.runs} experiment(s) started, {mode.completed} run to their end"
    if config is not None:
        overtone = "no overtone burst" if config.overtone_hz is None else f"overtone burst at {config.overtone_hz:.3f} Hz"
        line += (f"; the latest: k_A {config.ka_rad_s:.5f} rad/s, flow limit {config.max_rate_rad_s:.5f} rad/s, "
                 f"valve within +-{config.amplitude_limit():.3f}, {overtone}, {config.duration_s():g} s")
    return [line]


def result_lines(result: HilResult, scenario: Scenario) -> list[str]:
    lines = ["  " + line for line in describe_stats(result.bus, {m.frame_id: m.name for m in load_codec()})]
    if result.ecu is not None:
        lines += ecu_lines(result.ecu)
    return lines + plant_lines(result.plant.trajectory(), result.plant.valve_closures, scenario)


def plant_lines(trajectory: Any, valve_closures: int, scenario: Scenario) -> list[str]:
    """The plant's lines of a report: its truth at the end, then the move figures of
    ``scenario`` (``tools.hil.move.move_line``)."""
    if not len(trajectory):
        return ["  plant: nothing recorded"]
    peak = float(max(abs(trajectory.v.min()), abs(trajectory.v.max())))
    lines = [f"  plant: peak tip deflection {peak * 1000:.1f} mm, final angle {math.degrees(trajectory.phi[-1]):.3f} deg, "
             f"valve closed for want of a command {valve_closures} times"]
    if scenario.mode != IDENTIFY:  # the identification experiment is no move to compare with one uncontrolled
        lines.append(move.move_line(trajectory, scenario))
    return lines


def jitter_lines(*reports: JitterReport) -> list[str]:
    return ["  " + line for report in reports for line in report.lines()]


def trace_line(writer: TraceWriter | None) -> list[str]:
    return [] if writer is None else [f"  trace: {writer.path} ({writer.frames} frames)"]


def kept(writer: TraceWriter | None, covered_s: float) -> str:
    """What an interrupted run kept (``tools.interrupt.finish``): its trace and the time
    its report covers (s, simulated or wall clock)."""
    trace = "no trace" if writer is None else f"kept trace {writer.path} ({writer.frames} frames)"
    return f"{trace}, report of the first {covered_s:.2f} s"


def print_report(verb: str, realtime: bool, over: str, name: str, scenario: Scenario,
                 outcome: tuple[list[str], TraceWriter | None, float], started: float) -> int:
    """Print the report of a run that began at ``started`` (time.perf_counter) and ended with
    ``outcome`` (report lines, trace, time covered in s); the verb's exit code."""
    lines, writer, covered_s = outcome
    print(run_line(verb, realtime, over, round(covered_s * 1e6), time.perf_counter() - started))
    print(scenario_line(name, scenario))
    print("\n".join(lines + trace_line(writer)))
    return interrupt.finish(verb, kept(writer, covered_s))


def run_line(verb: str, realtime: bool, over: str, end_us: int, wall_s: float) -> str:
    """The first report line: how the run went and how fast."""
    if realtime:
        return f"ladder {verb}: real time over {over}: {end_us / 1e6:g} s ({wall_s:.2f} s wall with start and stop)"
    return (f"ladder {verb}: lock-step over {over}: {end_us / 1e6:g} s simulated in {wall_s:.2f} s wall "
            f"({end_us / 1e6 / wall_s:.1f}x real time)")
