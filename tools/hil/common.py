"""Options, bus handling, traces, progress and reports shared by `ladder hil|ecu|plant`."""
from __future__ import annotations

import argparse
import contextlib
import math
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can

from can_io.bus import bus_config, bus_options_from_args, open_bus
from can_io.codec import load_codec
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import STUFFING_CHOICES, BitTiming, Frame
from can_io.nodes.hil import CONTROLLER_KINDS, HilResult, HilScenario
from can_io.nodes.lockstep import DEFAULT_ECU_OUTPUT_DELAY_US, describe_stats
from can_io.nodes.plant import DEFAULT_TIMING, SENT_MESSAGES, TxTiming, check_timing
from can_io.nodes.realtime import DEFAULT_PRIORITY, JitterReport
from can_io.nodes.sync import DEFAULT_CONNECT_TIMEOUT_S
from can_io.nodes.trace import WRITERS, TraceWriter, check_trace_path
from firmware_ref.design.choices import MODES, OBSERVER_VARIANTS
from firmware_ref.period import TS_US
from plant_emulator.lever import NAMED_PROFILES
from tools import argtypes
from tools.core import TABLES
from tools.errors import UserError

if TYPE_CHECKING:
    from tools.core.scenario import Scenario

PROGRESS_EVERY_S = 5.0
DEFAULT_REALTIME_S = 60.0

# -- options ----------------------------------------------------------------------------
def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("scenario (the plant side)")
    group.add_argument("--scenario", type=argtypes.existing_file, metavar="FILE",
                       help="scenario file (TOML, as for `ladder run`); the options below override it")
    group.add_argument("--length", type=float, metavar="M", help="ladder length L in m (default 53.2)")
    group.add_argument("--payload", type=float, metavar="KG", help="cage payload in kg (default 300)")
    group.add_argument("--profile", metavar="NAME", choices=tuple(NAMED_PROFILES),
                       help=f"lever profile, one of {', '.join(NAMED_PROFILES)} (default paper_raise_65_71)")
    group.add_argument("--start-angle", type=float, metavar="DEG", help="start angle (default: the profile's)")
    group.add_argument("--duration", type=argtypes.positive_seconds, metavar="S",
                       help="simulated (or, with --realtime, wall-clock) duration in s (default: the profile's)")
    group.add_argument("--seed", type=argtypes.seed, metavar="N", help="seed of sensor noise and frame jitter (default 0)")
    group.add_argument("--params", type=argtypes.existing_file, metavar="FILE", help="plant parameter file (TOML)")
    group.add_argument("--tables", choices=TABLES,
                       help="the controller's tables: generated from --params (default; needs --controller design "
                            "in one process) or the committed ones")
    group.add_argument("--jitter-us", type=argtypes.whole_number(0, None, "us"), metavar="US",
                       help="transmission jitter of every sensor frame, uniform 0..US (default 0)")
    group.add_argument("--phase", action="append", default=[], metavar="MESSAGE=US",
                       help="sampling phase of a sensor message in its cycle (0 <= US < the message's cycle "
                            "time), e.g. TipGyro=1500 (repeatable; defaults in docs/hil.md)")
    group.add_argument("--stuffing", choices=STUFFING_CHOICES, default="exact",
                       help="stuff bits in the lock-step bus model's frame lengths (default exact)")


def add_ecu_timing_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ecu-delay-us", type=argtypes.whole_number(0, TS_US - 1, "us"),
                        default=DEFAULT_ECU_OUTPUT_DELAY_US, metavar="US",
                        help="time from the ECU's latch until its frames are handed to the bus, within its "
                             f"cycle (0..{TS_US - 1}; default {DEFAULT_ECU_OUTPUT_DELAY_US}, derived)")


def add_controller_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("controller (the ECU side)")
    group.add_argument("--controller", choices=CONTROLLER_KINDS, default="default",
                       help="fixed-point firmware cycle, float design controller, or default: fixed when "
                            "firmware_ref/fixed/cycle.py exists, else design")
    group.add_argument("--mode", choices=MODES, default="full", help="controller mode (default full)")
    group.add_argument("--observer", choices=OBSERVER_VARIANTS,
                       help="disturbance observer variant (default: the scenario's, else mimo)")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("run")
    group.add_argument("--realtime", action="store_true",
                       help="run on the wall clock (default: lock-step on a simulated clock, reproducible to the bit)")
    group.add_argument("--rt-priority", type=argtypes.whole_number(0, 99), default=DEFAULT_PRIORITY, metavar="N",
                       help="with --realtime: SCHED_FIFO priority of the loops where the OS permits it (1..99, "
                            f"as cyclictest -p; 0: the default scheduler; default {DEFAULT_PRIORITY})")
    group.add_argument("--trace", type=Path, metavar="FILE",
                       help=f"write the bus trace ({', '.join(WRITERS)}: candump, Vector ASC, Vector BLF)")
    group.add_argument("--connect-timeout", type=argtypes.positive_seconds, default=DEFAULT_CONNECT_TIMEOUT_S,
                       metavar="S",
                       help="lock-step across processes: how long to wait for the partner "
                            f"(default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    argtypes.add_bus_arguments(parser)


def check_run_arguments(args: argparse.Namespace) -> None:
    """Refuse a bad trace path before anything starts."""
    if args.trace is not None:
        check_trace_path(args.trace)


def scenario_from_args(args: argparse.Namespace) -> tuple[str, HilScenario]:
    """(name, scenario) from --scenario FILE and the options that override it."""
    from tools.core.scenario import Scenario
    from tools.core.scenario_file import load_scenario, with_options

    name, base = load_scenario(args.scenario) if args.scenario is not None else ("default", Scenario())
    base = with_options(base, {
        "--length": ("length_m", args.length), "--payload": ("payload_kg", args.payload),
        "--profile": ("lever", args.profile), "--start-angle": ("start_angle_deg", args.start_angle),
        "--duration": ("duration_s", args.duration), "--seed": ("seed", args.seed),
        "--observer": ("observer", getattr(args, "observer", None))}, args.params, args.tables)
    in_this_process = getattr(args, "controller", None) == "design" and interface_of(args) != "udp_multicast"
    fields = scenario_fields(base, in_this_process)
    if args.jitter_us is not None:
        fields["jitter_us"] = args.jitter_us
    for key in ("controller", "mode"):
        if hasattr(args, key):
            fields[key] = getattr(args, key)
    if hasattr(args, "ecu_delay_us"):
        fields["ecu_output_delay_us"] = args.ecu_delay_us
    fields["timing"] = _phases(args.phase)
    if args.jitter_us is not None:
        _check_timing(f"--jitter-us {args.jitter_us}", {
            name: TxTiming(fields["timing"].get(name, DEFAULT_TIMING[name]).phase_us, args.jitter_us)
            for name in SENT_MESSAGES})
    bitrate = getattr(args, "bitrate", None) or load_codec().baudrate or 500_000
    try:
        fields["bit_timing"] = BitTiming(bitrate, args.stuffing)
    except ValueError as error:
        raise UserError(f"bus model: {error}") from None
    return name, HilScenario(**fields)


def scenario_fields(base: Scenario, design_in_this_process: bool = False) -> dict[str, Any]:
    """The HilScenario fields of a ``ladder run`` scenario (the plant side, the observer
    and the design controller's tables). Tables generated from a parameter file need the
    design controller in this process (``design_in_this_process``): the fixed-point
    cycle runs the tables compiled into it, an ECU process the committed ones."""
    from tools.core.scenario import design_schedule, refuse_tables_from_params

    if base.tables_from_params and not design_in_this_process:
        refuse_tables_from_params(base, "--params")
    return dict(length_m=base.length_m, payload_kg=base.payload_kg, lever=base.lever, observer=base.observer,
                seed=base.seed, disturbances=base.disturbances, stiffness_factor=base.stiffness_factor,
                mass_factor=base.mass_factor, duration_s=base.duration_s, start_angle_deg=base.start_angle_deg,
                params_path=base.params_path,
                design_schedule=design_schedule(base) if base.tables_from_params else None)


def _phases(options: list[str]) -> dict[str, TxTiming]:
    """--phase MESSAGE=US options as plant-node timing, each phase inside its message's cycle."""
    timing = {}
    for option in options:
        name, _, value = option.partition("=")
        if name not in DEFAULT_TIMING or not value.strip().isdigit():
            raise UserError(f"--phase {option!r}: give MESSAGE=US with MESSAGE one of {', '.join(DEFAULT_TIMING)} "
                            "and US a whole number of microseconds")
        timing[name] = TxTiming(int(value))
        _check_timing(f"--phase {option}", {name: timing[name]})
    return timing


def _check_timing(option: str, timing: dict[str, TxTiming]) -> None:
    """Refuse a schedule the plant node would refuse (``check_timing``), naming the option."""
    codec = load_codec()
    for name, schedule in timing.items():
        try:
            check_timing(codec[name], schedule)
        except ValueError as error:
            raise UserError(f"{option}: {error}") from None


def controller_scenario(args: argparse.Namespace) -> HilScenario:
    """The ECU side of the options alone (for `ladder ecu`)."""
    return HilScenario(controller=args.controller, mode=args.mode, observer=args.observer or "mimo")


# -- buses --------------------------------------------------------------------------------
def interface_of(args: argparse.Namespace) -> str:
    """The interface the options (or python-can's configuration) choose."""
    return str(bus_config(**bus_options_from_args(args))["interface"])


@contextlib.contextmanager
def opened_buses(args: argparse.Namespace, count: int) -> Iterator[list[can.BusABC]]:
    """``count`` handles on the bus the options name, all shut down afterwards."""
    with contextlib.ExitStack() as stack:
        yield [stack.enter_context(open_bus(**bus_options_from_args(args))) for _ in range(count)]


def bus_argv(args: argparse.Namespace) -> list[str]:
    """The command-line bus options that reopen the same bus in another process."""
    if getattr(args, "timing", None) is not None:
        raise UserError("--timing cannot be passed on to the ECU process; give -b/--bitrate instead")
    argv: list[str] = []
    for key, flag in (("interface", "-i"), ("channel", "-c"), ("bitrate", "-b"), ("data_bitrate", "--data-bitrate")):
        value = getattr(args, key, None)
        if value is not None:
            argv += [flag, str(value)]
    if getattr(args, "fd", False):
        argv.append("--fd")
    if getattr(args, "bus_kwargs", None):
        argv += ["--bus-kwargs", *(f"{key}={value}" for key, value in args.bus_kwargs.items())]
    return argv


# -- traces and progress -----------------------------------------------------------------------
@contextlib.contextmanager
def lockstep_trace(path: Path | None) -> Iterator[tuple[TraceWriter | None, Callable[[int, Frame], None] | None]]:
    """(writer, on_delivery) recording frames at their simulated reception times."""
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


class Progress:
    """Prints simulated progress to stderr at most every ``every_s`` of wall time."""

    def __init__(self, verb: str, end_us: int, every_s: float = PROGRESS_EVERY_S) -> None:
        self.verb = verb
        self.end_us = end_us
        self.every_s = every_s
        self.start = self.last = time.monotonic()

    def __call__(self, t_us: int) -> None:
        now = time.monotonic()
        if now - self.last >= self.every_s:
            self.last = now
            print(f"ladder {self.verb}: {t_us / 1e6:.0f} / {self.end_us / 1e6:g} s simulated "
                  f"({t_us / 1e6 / (now - self.start):.0f}x real time)", file=sys.stderr, flush=True)


# -- reports ------------------------------------------------------------------------------------
def scenario_line(name: str, scenario: HilScenario) -> str:
    profile = scenario.profile()
    return (f"  scenario {name}: L = {scenario.length_m:g} m, payload {scenario.payload_kg:g} kg, "
            f"lever {profile.name}, seed {scenario.seed}, {scenario.end_us() / 1e6:g} s")


def ecu_lines(ecu: EcuNode) -> list[str]:
    counts = ecu.frame_counts()
    controller = type(ecu.controller).__name__
    state = getattr(ecu.controller, "state", None)
    return [
        f"  ECU ({controller}): {ecu.cycle} cycles{f', final state {state}' if state else ''}",
        "  ECU received: " + ", ".join(f"{kind} {count}" for kind, count in counts.items()),
    ]


def result_lines(result: HilResult) -> list[str]:
    lines = ["  " + line for line in describe_stats(result.bus, {m.frame_id: m.name for m in load_codec()})]
    if result.ecu is not None:
        lines += ecu_lines(result.ecu)
    return lines + plant_lines(result.plant.trajectory(), result.plant.valve_closures)


def plant_lines(trajectory: Any, valve_closures: int) -> list[str]:
    if not len(trajectory):
        return ["  plant: nothing recorded"]
    peak = float(max(abs(trajectory.v.min()), abs(trajectory.v.max())))
    return [f"  plant: peak tip deflection {peak * 1000:.1f} mm, final angle {math.degrees(trajectory.phi[-1]):.3f} deg, "
            f"valve closed for want of a command {valve_closures} times"]


def jitter_lines(*reports: JitterReport) -> list[str]:
    return ["  " + line for report in reports for line in report.lines()]


def trace_line(writer: TraceWriter | None) -> list[str]:
    return [] if writer is None else [f"  trace: {writer.path} ({writer.frames} frames)"]


def kept(writer: TraceWriter | None, covered_s: float) -> str:
    """What an interrupted run kept (``tools.interrupt.finish``): its trace and the time
    its report covers (s, simulated or wall clock)."""
    trace = "no trace" if writer is None else f"kept trace {writer.path} ({writer.frames} frames)"
    return f"{trace}, report of the first {covered_s:.2f} s"


def run_line(verb: str, realtime: bool, over: str, end_us: int, wall_s: float) -> str:
    """The first report line: how the run went and how fast."""
    if realtime:
        return f"ladder {verb}: real time over {over}: {end_us / 1e6:g} s ({wall_s:.2f} s wall with start and stop)"
    return (f"ladder {verb}: lock-step over {over}: {end_us / 1e6:g} s simulated in {wall_s:.2f} s wall "
            f"({end_us / 1e6 / wall_s:.1f}x real time)")
