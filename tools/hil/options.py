"""The options of `ladder hil|ecu|plant`, light to import: ``--help`` loads neither
python-can's buses nor numpy, the plant or the controller (``ladder bench cli``)."""
from __future__ import annotations

import argparse
from pathlib import Path

from can_io.defaults import (
    DEFAULT_CONNECT_TIMEOUT_S, DEFAULT_ECU_OUTPUT_DELAY_US, DEFAULT_PRIORITY, STUFFING_CHOICES, TRACE_FORMATS,
)
from firmware_ref.design.choices import ECU_MODES, OBSERVER_VARIANTS
from firmware_ref.period import TS_US
from tools import argtypes, progress
from tools.core import CONTROLLER_KINDS

DEFAULT_REALTIME_S = 60.0


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("scenario (the plant side)")
    group.add_argument("--scenario", type=argtypes.existing_file, metavar="FILE",
                       help="scenario file (TOML, as for `ladder run`); the options below override it")
    group.add_argument("--length", type=float, metavar="M", help="ladder length L in m (default 53.2)")
    group.add_argument("--payload", type=float, metavar="KG", help="cage payload in kg (default 300)")
    argtypes.add_profile_argument(group)
    group.add_argument("--start-angle", type=float, metavar="DEG", help="start angle (default: the profile's)")
    group.add_argument("--duration", type=argtypes.positive_seconds, metavar="S",
                       help="simulated (or, with --realtime, wall-clock) duration in s (default: the profile's)")
    group.add_argument("--seed", type=argtypes.seed, metavar="N", help="seed of sensor noise and frame jitter (default 0)")
    add_params_arguments(group)
    group.add_argument("--jitter-us", type=argtypes.whole_number(0, None, "us"), metavar="US",
                       help="transmission jitter of every sensor frame, uniform 0..US (default 0)")
    group.add_argument("--phase", action="append", default=[], metavar="MESSAGE=US",
                       help="sampling phase of a sensor message in its cycle (0 <= US < the message's cycle "
                            "time), e.g. TipGyro=1500 (repeatable; defaults in docs/hil.md)")
    group.add_argument("--stuffing", choices=STUFFING_CHOICES, default="exact",
                       help="stuff bits in the lock-step bus model's frame lengths (default exact)")


def add_params_arguments(group: argparse._ActionsContainer) -> None:
    """--params and --tables: the plant parameter file and where the controller's tables come from."""
    group.add_argument("--params", type=argtypes.existing_file, metavar="FILE",
                       help="plant parameter file (TOML): the plant's and, unless --tables committed, the "
                            "controller's tables generated from it")
    group.add_argument("--tables", type=argtypes.tables_choice, metavar="params|committed|FILE",
                       help=argtypes.TABLES_HELP)


def add_ecu_timing_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ecu-delay-us", type=argtypes.whole_number(0, TS_US - 1, "us"),
                        default=DEFAULT_ECU_OUTPUT_DELAY_US, metavar="US",
                        help="time from the ECU's latch until its frames are handed to the bus, within its "
                             f"cycle (0..{TS_US - 1}; default {DEFAULT_ECU_OUTPUT_DELAY_US}, derived)")


def add_controller_arguments(parser: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    group = parser.add_argument_group("controller (the ECU side)")
    group.add_argument("--controller", choices=CONTROLLER_KINDS,
                       help="the fixed-point firmware cycle (fixed: in Python; c: its C twin, built with gcc "
                            "as a shared library), the whole C ECU node (c-ecu: firmware_ref/c/ecu, frame acceptance, "
                            "E2E and mailboxes in C as well) or the float design controller (default: the "
                            "scenario's, else fixed)")
    group.add_argument("--mode", choices=ECU_MODES,
                       help="control law, or identify: the identification experiment at each deadman press, "
                            "for `ladder identify` (docs/hil.md; default: the scenario's, else full)")
    group.add_argument("--observer", choices=OBSERVER_VARIANTS,
                       help="disturbance observer variant (default: the scenario's, else mimo)")
    return group


def add_firmware_argument(parser: argparse.ArgumentParser) -> None:
    """--firmware PATH: a firmware build as the ECU process (tools/hil/firmware.py)."""
    parser.add_argument("--firmware", type=Path, metavar="PATH",
                        help="run the ECU firmware build PATH instead of the Python node, on socketcan -c CH "
                             "(default vcan0): lock-step with a `ladder plant` (--connect-timeout passed on), or "
                             "with --realtime in real time for --duration s at --rt-priority; --mode and "
                             "--observer passed on; it prints its own report (record the bus with candump -L CH). "
                             "Ours: `make -C firmware_ref/c ecu` builds build/c/ladder_ecu")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("run")
    group.add_argument("--realtime", action="store_true",
                       help="run on the wall clock (default: lock-step on a simulated clock, reproducible to the bit)")
    group.add_argument("--rt-priority", type=argtypes.whole_number(0, 99), default=DEFAULT_PRIORITY, metavar="N",
                       help="with --realtime: SCHED_FIFO priority of the loops where the OS permits it (1..99, "
                            f"as cyclictest -p; 0: the default scheduler; default {DEFAULT_PRIORITY})")
    formats = ", ".join(f"{suffix} {name}" for suffix, name in TRACE_FORMATS.items())
    group.add_argument("--trace", type=Path, metavar="FILE", help=f"write the bus trace ({formats})")
    group.add_argument("--connect-timeout", type=argtypes.positive_seconds, default=DEFAULT_CONNECT_TIMEOUT_S,
                       metavar="S",
                       help="lock-step across processes: how long to wait for the partner "
                            f"(default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    progress.add_quiet_argument(group)
    argtypes.add_bus_arguments(parser)
