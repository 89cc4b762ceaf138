"""The `ladder` command: one entry point, one module a verb (cantools style).

Each verb module in ``VERBS`` defines ``add_arguments(parser)`` and
``main(args) -> int``. A user's mistake is raised as :class:`tools.errors.UserError` (or a layer's own
error type with a ``user_message``) and printed as one clear line, never a traceback.

Exit codes: 0 success, 1 a check failed (acceptance, verification), 2 bad
input or usage, 3 an environment problem (a bus that cannot be opened), 130 SIGINT,
143 SIGTERM (both stop a run alike: ``tools.interrupt``).
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

# Small matrices everywhere: BLAS threads only cost time (set before numpy loads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from tools import interrupt
from tools.argtypes import OneLineParser
from tools.errors import user_facing

#: verb -> (module, one-line help)
VERBS: dict[str, tuple[str, str]] = {
    "run": ("tools.run", "run the paper's experiment (or a scenario) uncontrolled and controlled"),
    "tables": ("tools.tables.cli", "generate or check every generated file: coefficient tables, C header, doc tables"),
    "bench": ("tools.bench", "print speed figures (simulated s per wall s, cycles per s)"),
    "hil": ("tools.hil", "closed loop over CAN: plant and ECU nodes, lock-step or real time"),
    "ecu": ("tools.hil.ecu", "the ECU node alone on a CAN bus, facing an external plant"),
    "plant": ("tools.hil.plant", "the plant node alone on a CAN bus, driving an external ECU (HIL)"),
    "vectors": ("tools.vectors.cli", "generate bit-exact test vectors, verify an implementation against them"),
    "trace": ("tools.trace.cli", "CAN traces: report (timing, E2E, bus load, control metrics), compare, replay, monitor"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="ladder",
        description="Turntable-ladder damping ECU: plant emulator, firmware reference, CAN tools.",
    )
    sub = parser.add_subparsers(dest="verb", metavar="COMMAND", required=True)
    for verb, (module_name, help_text) in VERBS.items():
        module = importlib.import_module(module_name)
        verb_parser = sub.add_parser(verb, help=help_text, description=module.__doc__)
        module.add_arguments(verb_parser)
        verb_parser.set_defaults(_verb_main=module.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with interrupt.handling():
            return int(args._verb_main(args) or 0)
    except Exception as error:  # noqa: BLE001 - only user-facing errors are caught
        reported = user_facing(error)
        if reported is None:
            raise
        message, exit_code = reported
        print(f"ladder {args.verb}: error: {message}", file=sys.stderr)
        return exit_code
    except KeyboardInterrupt as stopped:
        signum = stopped.signum if isinstance(stopped, interrupt.Interrupted) else signal.SIGINT
        print(f"ladder {args.verb}: interrupted by {interrupt.signal_name(signum)}", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":
    sys.exit(main())
