"""The `ladder` command: one entry point, one module a verb (cantools style).

Each verb module in ``VERBS`` defines ``add_arguments(parser)`` and
``main(args) -> int``. Only the verb that runs is imported (``tools.commands``):
``ladder --help`` lists ``VERBS``' one-line helps without importing any verb module,
and ``ladder VERB ...`` imports that verb's module alone (``ladder bench cli`` measures
the start-up). A user's mistake is raised as :class:`tools.errors.UserError` (or a
layer's own error type with a ``user_message``) and printed as one clear line, never a
traceback.

Exit codes: 0 success, 1 a check failed (acceptance, verification), 2 bad
input or usage, 3 an environment problem (a bus that cannot be opened), 130 SIGINT,
143 SIGTERM (both stop a run alike: ``tools.interrupt``).
"""
from __future__ import annotations

import argparse
import signal
import sys

from tools import interrupt  # the package sets the BLAS threads first (tools/__init__.py)
from tools.argtypes import OneLineParser
from tools.commands import add_commands
from tools.errors import user_facing

#: verb -> (module, one-line help)
VERBS: dict[str, tuple[str, str]] = {
    "run": ("tools.run.cli", "run the paper's experiment (or a scenario) uncontrolled and controlled"),
    "tables": ("tools.tables.cli", "generate or check every generated file: coefficient tables, C header, doc tables"),
    "bench": ("tools.bench", "print speed figures (simulated s per wall s, cycles per s)"),
    "hil": ("tools.hil.closed_loop", "closed loop over CAN: plant and ECU nodes, lock-step or real time"),
    "ecu": ("tools.hil.ecu", "the ECU node alone on a CAN bus, facing an external plant"),
    "plant": ("tools.hil.plant", "the plant node alone on a CAN bus, driving an external ECU (HIL)"),
    "vectors": ("tools.vectors.cli", "generate bit-exact test vectors, verify an implementation against them"),
    "campaign": ("tools.campaign.cli", "run a campaign file: a grid / Monte Carlo of runs on dask, one Parquet row a run, a report"),
    "trace": ("tools.trace.cli", "CAN traces: report (timing, E2E, bus load, control metrics), decode, compare, replay, monitor"),
    "identify": ("tools.identify.cli", "the ladder's parameters from recorded traces: modes, drive, gyro bias with "
                 "intervals; a parameter file marked identified"),
}


def build_parser() -> argparse.ArgumentParser:
    """The parser of every verb's name and help; a verb's module is imported, and adds its
    options, only when the command line names it (``tools.commands``)."""
    parser = OneLineParser(
        prog="ladder",
        description="Turntable-ladder damping ECU: plant emulator, firmware reference, CAN tools.",
    )
    add_commands(parser, VERBS, dest="verb", metavar="COMMAND", entry="main", target="_verb_main")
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
        return interrupt.exit_code(signum)


if __name__ == "__main__":
    sys.exit(main())
