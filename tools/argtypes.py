"""Option checks shared by every verb of the `ladder` command: argparse ``type=`` functions
and the parser that reports a usage mistake as one line.

A ``type=`` function turns the option's text into its value or raises
``argparse.ArgumentTypeError``; argparse then prints ``ladder VERB: error: argument
--OPTION: MESSAGE`` and exits with 2 before the verb starts any work. Each message says
what is wrong and what to give instead::

    ladder hil: error: argument --seed: -1 is out of range: give a whole number in 0..9223372036854775807
"""
from __future__ import annotations

import argparse
import math
import re
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from tools.core import MAX_DURATION_S, TABLES

#: Largest seed (a scenario file's ``seed`` has the same bound).
MAX_SEED = 2**63 - 1


#: a Sphinx role in a docstring: :func:`name`, :class:`~package.Name`
_ROLE = re.compile(r":[a-z]+:`(~?)([^`]+)`")


def help_text(docstring: str | None) -> str | None:
    """A module docstring as a command's ``--help`` description: Sphinx roles and
    double backquotes become plain backquotes (:func:`~a.run` -> `run`, ``ladder`` -> `ladder`)."""
    if docstring is None:
        return None

    def plain(role: re.Match[str]) -> str:
        tilde, name = role.groups()
        return f"`{name.rsplit('.', 1)[-1] if tilde else name}`"

    return _ROLE.sub(plain, docstring).replace("``", "`")


#: a line that starts a list item of a docstring: "- item", "* item", "1. item"
_ITEM = re.compile(r"(?:[-*]|\d+\.) ")


class DocstringHelpFormatter(argparse.HelpFormatter):
    """Wraps a description as a docstring reads: paragraphs (blank lines) and list items
    ("- ", "* ", "1. ", their continuation lines under the text) stay apart, and indented
    blocks (examples, a ``::`` block) are kept line for line; argparse's default joins it all."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        blocks: list[str] = []
        for paragraph in re.split(r"\n\s*\n", textwrap.dedent(text).strip("\n")):
            lines = paragraph.splitlines()
            if all(line.startswith(" ") for line in lines):  # an indented block: as written
                blocks.append("\n".join(indent + line for line in lines))
                continue
            items: list[list[str]] = []
            for line in lines:
                if not items or _ITEM.match(line):
                    items.append([line.strip()])
                else:
                    items[-1].append(line.strip())
            blocks.append("\n".join(self._fill_item(" ".join(item), width, indent) for item in items))
        return "\n\n".join(blocks)

    @staticmethod
    def _fill_item(item: str, width: int, indent: str) -> str:
        marker = _ITEM.match(item)
        hanging = " " * (marker.end() if marker else 0)
        return textwrap.fill(item, width, initial_indent=indent, subsequent_indent=indent + hanging,
                             break_on_hyphens=False, break_long_words=False)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit 2), not the
    usage block followed by the message; ``--help`` shows the usage and the description
    wrapped as a docstring reads (:class:`DocstringHelpFormatter`). Sub-command parsers
    are of the same class."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", DocstringHelpFormatter)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def _bounds(low: float | None, high: float | None, unit: str, exclusive_low: bool = False) -> str:
    """The allowed range in words: 'in 0..9999 us', '> 0 and <= 86400 s', '>= 1 bit/s'."""
    unit = f" {unit}" if unit else ""
    if low is not None and high is not None:
        return f"> {_fmt(low)} and <= {_fmt(high)}{unit}" if exclusive_low else f"in {_fmt(low)}..{_fmt(high)}{unit}"
    if low is not None:
        return f"{'>' if exclusive_low else '>='} {_fmt(low)}{unit}"
    return f"<= {_fmt(high)}{unit}" if high is not None else ""


def _fmt(number: float) -> str:
    return str(number) if isinstance(number, int) else f"{number:g}"


def whole_number(low: int | None = None, high: int | None = None, unit: str = "") -> Callable[[str], int]:
    """A ``type=`` function for a whole number in ``low..high`` (None: unbounded) of ``unit``."""
    wanted = f"a whole number {_bounds(low, high, unit)}".rstrip()

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number: give {wanted}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{value} is out of range: give {wanted}")
        return value

    return parse


def finite_number(low: float | None = None, high: float | None = None, unit: str = "",
                  exclusive_low: bool = False) -> Callable[[str], float]:
    """A ``type=`` function for a finite number in ``[low, high]`` (``(low, high]`` with
    ``exclusive_low``; None: unbounded) of ``unit``; NaN and infinities are refused."""
    wanted = f"a finite number {_bounds(low, high, unit, exclusive_low)}".rstrip()

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number: give {wanted}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number: give {wanted}")
        below = low is not None and (value <= low if exclusive_low else value < low)
        if below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text} is out of range: give {wanted}")
        return value

    return parse


#: A seed: a whole number in 0..MAX_SEED.
seed = whole_number(0, MAX_SEED)
#: Seconds of a duration, timeout or refresh: > 0 and at most a day (a scenario's longest run).
positive_seconds = finite_number(0.0, MAX_DURATION_S, "s", exclusive_low=True)
#: A bit rate in bit/s (> 0; the lock-step bus model checks its own range).
bitrate = whole_number(1, None, "bit/s")


def existing_file(text: str) -> Path:
    """A ``type=`` function for a file to read: it must exist and be a file."""
    from plant_emulator.config import file_problem  # here: `ladder --help` imports no layer

    path = Path(text)
    problem = file_problem(path)
    if problem is not None:
        raise argparse.ArgumentTypeError(f"{text}: {problem}")
    return path


def tables_choice(text: str) -> str | Path:
    """A ``type=`` function for ``--tables``: ``params`` or ``committed`` as they are, else an
    existing parameter file (the controller's tables generated from it, the plant's file apart)."""
    if text in TABLES:
        return text
    try:
        return existing_file(text)
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(f"{error}; give {' or '.join(TABLES)}, or a plant parameter file (TOML)") from None


#: the help of every ``--tables`` option
TABLES_HELP = ("the controller's tables: generated from --params (params, the default), the committed ones "
               "(committed), or generated from FILE, a parameter file (e.g. the identified one) apart from the plant's")


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """python-can's bus options (``can_io.bus.add_bus_arguments``), with the bit rates
    checked as positive whole numbers."""
    from can_io.bus import add_bus_arguments as add_python_can_bus_arguments  # python-can: only for bus verbs

    add_python_can_bus_arguments(parser)
    for action in parser._actions:  # python-can declares them with type=int
        if action.dest in ("bitrate", "data_bitrate"):
            action.type = bitrate


#: what each named lever profile (``plant_emulator.lever.NAMED_PROFILES``) does, for ``--help``
PROFILE_SUMMARIES = {
    "paper_raise_65_71": "the paper's experiment: full up for 2.31 s from rest at 65 deg (to about 71 deg), 20 s",
    "paper_lower_71_65": "its mirror: full down for 2.31 s from rest at 71 deg (to about 65 deg), 20 s",
    "raise_full": "full lever up for 10 s, 25 s (start 30 deg)",
    "lower_full": "full lever down for 10 s, 25 s (start 60 deg)",
    "idle": "lever at rest, deadman released, 10 s (the ECU stands by)",
    "hold": "lever at rest, deadman pressed, 10 s (the ECU damps)",
    "overtone_rich": "full-lever reversals at 1.53 Hz that excite the 2nd mode (start 40 deg)",
    "identify": "lever at rest, deadman pressed for 49 s: the ECU's identification experiment with --mode identify, "
                "51 s (start 60 deg)",
}
DEFAULT_PROFILE = "paper_raise_65_71"


def add_profile_argument(group: argparse._ActionsContainer) -> None:
    """``--profile NAME``: one of the named lever profiles, each listed with what it does in ``--help``."""
    from plant_emulator.lever import NAMED_PROFILES  # here: `ladder --help` imports no layer

    listed = "; ".join(f"{name}: {PROFILE_SUMMARIES[name]}" for name in NAMED_PROFILES)
    group.add_argument("--profile", metavar="NAME", choices=tuple(NAMED_PROFILES),
                       help=f"lever profile (default {DEFAULT_PROFILE}): {listed}")
