"""Generate or check every generated file: the design, fixed-point and C tables and the C
ECU's bus files (the cantools codec ladder_dbc.h/.c, ladder_bus.h) in firmware_ref/generated/
and the generated sections of docs/can.md, docs/fixed_point.md and docs/architecture.md.

  ladder tables generate                   write what changed
  ladder tables check                      exit 1 when a file differs from a regeneration
  ladder tables generate --params FILE     tables of another plant parameter file

Every number is derived from the plant parameter file. The design tables are floats whose
last digits move between machines: they count as up to date within a relative tolerance
of 1e-6, and generate keeps the committed file then. Everything else is compared exactly.
Exit codes: 0 written or up to date, 1 a file is stale (check), 2 bad input.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools import progress
from tools.argtypes import existing_file

ACTIONS = {
    "generate": ("write every generated file that differs from a regeneration",
                 "Regenerates every generated file from the plant parameter file and writes those that "
                 "changed (the design tables only beyond the tolerance)."),
    "check": ("exit 1 when a generated file differs from a regeneration",
              "Regenerates every generated file in memory and compares it with the committed one: "
              "exit 0 when all are up to date, 1 when one is stale."),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``generate`` and ``check`` actions and their options."""
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name, (help_text, description) in ACTIONS.items():
        action = actions.add_parser(name, help=help_text, description=description)
        action.add_argument("--params", type=existing_file, default=None, metavar="FILE",
                            help=f"plant parameter file (default: {DEFAULT_PARAMS_PATH.name})")
        action.add_argument("--out", type=Path, default=None, metavar="FILE",
                            help="a design tables file to write or check instead of every generated file "
                                 "(default: design_schedule.py and all that follow it)")
        progress.add_quiet_argument(action)


def main(args: argparse.Namespace) -> int:
    from tools.tables import pipeline

    return pipeline.run(args.action, args.params, args.out, progress.is_quiet(args))
