"""`ladder ecu --firmware PATH`: a firmware build as the ECU process on a SocketCAN bus, and
the build of ours, the C ECU program (firmware_ref/c/ecu: the portable ECU, ladder_ecu.c,
and its Linux platform, ladder_ecu_linux.c; docs/hil.md, docs/vcan.md).

The program takes the command line of ``firmware_ref/c/ecu/ladder_ecu_linux.c``
(``[--lockstep --connect-timeout S] --channel CH --duration S --rt-priority P --law L
--observer O``); as ``ladder ecu``, it follows a ``ladder plant`` process through the
lock-step protocol (can_io/nodes/sync.py; ecu/ladder_ecu_lockstep.c) by default, and runs
in real time with ``--realtime``; it prints its own report. Build it with
``make -C firmware_ref/c ecu`` (build/c/ladder_ecu, and build/c/ladder_ecu_sanitized under
ASan/UBSan) or :func:`cached_ecu_program` (the tests: once per distinct build, like
``tools.vectors.targets.cached_c_harness``).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
from pathlib import Path

from can_io.bus import bus_options_from_args
from firmware_ref.design.choices import IDENTIFY
from tools.errors import UserError
from tools.vectors.targets import C_OPS_DIR, cached_c_harness, makefile_flags

ECU_DIR = C_OPS_DIR / "ecu"
MAKEFILE = C_OPS_DIR / "Makefile"
#: the program's translation units, defined once: ``ECU_SOURCES`` in firmware_ref/c/Makefile (main() first)
SOURCES = tuple((C_OPS_DIR / name).resolve() for name in makefile_flags(MAKEFILE, "ECU_SOURCES"))
#: the flags of the two builds, as the Makefile's `ecu` target uses them
BUILD_FLAGS = {"release": ("-O2",), "sanitized": makefile_flags(MAKEFILE, "SANITIZE")}
#: how to build ours, for the messages and --help
BUILD_HINT = "build ours with `make -C firmware_ref/c ecu` (build/c/ladder_ecu)"
#: the only interface the C ECU's platform opens
INTERFACE = "socketcan"
DEFAULT_CHANNEL = "vcan0"


def cached_ecu_program(cache_dir: Path, build: str = "release") -> Path:
    """The C ECU program built with the strict flags plus those of ``build`` ("release":
    -O2; "sanitized": ASan/UBSan), once per distinct build in ``cache_dir``; ImplementationError
    (exit 3) when gcc is missing or fails."""
    return cached_c_harness(SOURCES[0], cache_dir, (*BUILD_FLAGS[build], f"-I{ECU_DIR}"), sources=SOURCES[1:])


def check_firmware_arguments(args: argparse.Namespace) -> Path:
    """Refuse what a firmware process cannot honour before it starts; the program's path."""
    path: Path = args.firmware
    bus = bus_options_from_args(args)
    if not path.is_file() or not os.access(path, os.X_OK):
        raise UserError(f"--firmware {path}: not an executable file; give the path of your ECU build, or "
                        f"{BUILD_HINT}")
    refusals = {
        "--params": (args.params, "the firmware runs the tables it was built with; regenerate them "
                                  "(`ladder tables generate --params FILE`) and rebuild it"),
        "--tables": (args.tables, "the firmware runs the tables it was built with"),
        "--controller": (args.controller, "the firmware runs its own cycle; leave --controller out"),
        "--trace": (args.trace, f"the firmware writes no trace; record the bus with "
                                f"`candump -L {channel_of(args)}`"),
        "--mode identify": (True if getattr(args, "mode", None) == IDENTIFY else None,
                            "the C ECU firmware has no identification mode; run it with the Python ECU node "
                            "(leave --firmware out)"),
    }
    for option, (value, reason) in refusals.items():
        if value is not None:
            raise UserError(f"{option} cannot be used with --firmware: {reason}")
    if bus.get("interface", INTERFACE) != INTERFACE:
        raise UserError(f"-i {bus['interface']}: --firmware runs on socketcan only (the firmware opens a raw "
                        "SocketCAN socket); give -i socketcan -c CH, or leave -i out")
    return path


def channel_of(args: argparse.Namespace) -> str:
    """The SocketCAN interface the options name (-c), else :data:`DEFAULT_CHANNEL`."""
    return str(bus_options_from_args(args).get("channel", DEFAULT_CHANNEL))


def firmware_argv(path: Path, args: argparse.Namespace, law: str, observer: str) -> list[str]:
    """The firmware's command line for the options of ``args`` (control law ``law``, observer
    ``observer``): lock-step unless ``args.realtime``."""
    run = [] if args.realtime else ["--lockstep", "--connect-timeout", repr(args.connect_timeout)]
    return [str(path), *run, "--channel", channel_of(args), "--duration", repr(args.duration),
            "--rt-priority", str(args.rt_priority), "--law", law, "--observer", observer]


def run_firmware(argv: list[str]) -> int:
    """Run the firmware process ``argv`` to its end, its output passed through, SIGINT and
    SIGTERM forwarded to it (it stops at its next cycle and reports); its exit code, 128 + N
    when a signal N ended it."""
    try:
        process = subprocess.Popen(argv, stdin=subprocess.DEVNULL)
    except OSError as error:
        raise UserError(f"--firmware {argv[0]}: cannot be started ({error.strerror}); is it built for this "
                        f"machine? {BUILD_HINT}", 3) from None
    previous = {signum: signal.signal(signum, lambda signum, _frame: process.send_signal(signum))
                for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = process.wait()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return 128 - code if code < 0 else code
