"""Progress bars of the long verbs (tqdm), on stderr; stdout keeps the report lines.

Every long verb takes ``--quiet`` (:func:`add_quiet_argument`) and shows its progress
through :func:`bar`, a count it updates::

    with progress.bar(total=end_s, desc="ladder hil", unit="s", quiet=progress.is_quiet(args)) as shown:
        shown.update(1.0)

A bar is drawn only when stderr is a terminal and ``--quiet`` is not given: a pipe, a
file or a test that captures stderr gets nothing from it. While a bar is drawn, lines
printed to stdout appear above it (the bar is cleared, the line written, the bar
redrawn), so a terminal that shows both streams stays readable. ``tqdm`` is imported
when a bar is made, not by ``--help`` (``ladder bench cli``).
"""
from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tqdm import tqdm

QUIET_HELP = "no progress bar on stderr (there is none either when stderr is not a terminal)"


def add_quiet_argument(parser: argparse._ActionsContainer, default: Any = False) -> None:
    """Add the shared ``--quiet`` option to ``parser``. A parser nested under another that
    has it passes ``default=argparse.SUPPRESS``, so ``ladder bench --quiet NAME`` and
    ``ladder bench NAME --quiet`` both count."""
    parser.add_argument("--quiet", action="store_true", default=default, help=QUIET_HELP)


def is_quiet(args: argparse.Namespace) -> bool:
    """Whether ``args`` asked for no progress (``--quiet``)."""
    return bool(getattr(args, "quiet", False))


class _AboveBar:
    """A text stream whose writes are shown above a progress bar on another stream."""

    def __init__(self, stream: IO[str], shown: tqdm) -> None:
        self._stream = stream
        self._shown = shown

    def write(self, text: str) -> int:
        with self._shown.get_lock():
            self._shown.clear(nolock=True)
            written = self._stream.write(text)
            self._stream.flush()
            self._shown.refresh(nolock=True)
        return written

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def bar(*, total: float | None, desc: str, unit: str, quiet: bool = False, file: IO[str] | None = None,
        **options: Any) -> Iterator[tqdm]:
    """A tqdm bar of ``total`` ``unit`` (None: unknown total) labelled ``desc`` on ``file``
    (default: stderr), erased when the block ends (the report follows it); disabled (its
    updates do nothing) with ``quiet`` or when ``file`` is not a terminal. ``options`` go
    to tqdm (``bar_format``, ``postfix``, ``leave=True`` to keep it, ...). While it is
    drawn, stdout is shown above it."""
    from tqdm import tqdm

    stream = sys.stderr if file is None else file
    with tqdm(total=total, desc=desc, unit=unit, file=stream, disable=True if quiet else None,
              dynamic_ncols=True, **{"leave": False, **options}) as shown:
        if shown.disable:
            yield shown
            return
        with contextlib.redirect_stdout(_AboveBar(sys.stdout, shown)):
            yield shown
