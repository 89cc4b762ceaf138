"""From the command line to a run of `ladder hil|ecu|plant`: the scenario the options
describe, and the buses they name (python-can's options and configuration)."""
from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from typing import Any

import can

from can_io.bus import bus_config, bus_options_from_args, open_bus
from can_io.codec import load_codec
from can_io.nodes.frames import BitTiming
from can_io.nodes.plant import DEFAULT_TIMING, SENT_MESSAGES, TxTiming, check_timing
from can_io.nodes.trace import check_trace_path
from tools.core.scenario import Scenario, with_changes
from tools.core.scenario_file import load_scenario, with_options
from tools.errors import UserError


def check_run_arguments(args: argparse.Namespace) -> None:
    """Refuse a bad trace path before anything starts."""
    if args.trace is not None:
        check_trace_path(args.trace)


def scenario_from_args(args: argparse.Namespace) -> tuple[str, Scenario]:
    """(name, scenario) from --scenario FILE and the options that override it."""
    name, base = load_scenario(args.scenario) if args.scenario is not None else ("default", Scenario())
    scenario = with_options(base, {
        "--length": ("length_m", args.length), "--payload": ("payload_kg", args.payload),
        "--profile": ("lever", args.profile), "--start-angle": ("start_angle_deg", args.start_angle),
        "--duration": ("duration_s", args.duration), "--seed": ("seed", args.seed),
        "--jitter-us": ("jitter_us", args.jitter_us),
        **_controller_options(args)}, args.params, args.tables)
    changes: dict[str, Any] = {"timing": _phases(args.phase)}
    if hasattr(args, "ecu_delay_us"):
        changes["ecu_output_delay_us"] = args.ecu_delay_us
    if args.jitter_us is not None:
        _check_timing(f"--jitter-us {args.jitter_us}", {
            name: TxTiming(changes["timing"].get(name, DEFAULT_TIMING[name]).phase_us, args.jitter_us)
            for name in SENT_MESSAGES})
    bitrate = getattr(args, "bitrate", None) or load_codec().baudrate or 500_000
    try:
        changes["bit_timing"] = BitTiming(bitrate, args.stuffing)
    except ValueError as error:
        raise UserError(f"bus model: {error}") from None
    return name, with_changes(scenario, **changes)


def controller_scenario(args: argparse.Namespace) -> Scenario:
    """The ECU side of the options alone (for `ladder ecu`): the controller and its tables."""
    return with_options(Scenario(), _controller_options(args), args.params, args.tables)


def _controller_options(args: argparse.Namespace) -> dict[str, tuple[str, Any]]:
    """The controller options a verb has (`ladder plant` has none), as ``with_options`` takes them."""
    return {option: (key, getattr(args, key, None))
            for option, key in (("--controller", "controller"), ("--mode", "mode"), ("--observer", "observer"))}


def ecu_argv(args: argparse.Namespace, scenario: Scenario) -> list[str]:
    """The `ladder ecu` command line that runs ``scenario``'s controller, with its tables,
    on the bus of ``args`` (the ECU process of a two-process run)."""
    argv = ["ecu", *bus_argv(args), "--controller", scenario.controller, "--mode", scenario.mode,
            "--observer", scenario.observer, "--tables", str(scenario.tables), "--connect-timeout", str(args.connect_timeout)]
    if scenario.params_path is not None:
        argv += ["--params", str(scenario.params_path)]
    return argv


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
