"""Stopping a run: SIGINT and SIGTERM, handled alike in every verb (docs/hil.md).

``tools.cli`` runs every verb under :func:`handling`. A signal then

- inside a :func:`stoppable` block (the lock-step and real-time runs): sets the block's
  ``threading.Event``; the run stops at its next activation (real time) or simulated
  second (lock-step) and returns what it has, so the verb prints its report so far and
  keeps its trace; :func:`finish` then prints the line that says so and gives the exit
  code;
- anywhere else: raises :class:`Interrupted` (a ``KeyboardInterrupt``), which unwinds
  the verb: traces are closed and kept (``can_io.nodes.trace``), staged outputs are
  removed (``can_io.files``), and ``tools.cli`` prints one line and exits.

A second signal while the first is being handled raises :class:`Interrupted` at once.
Exit codes: 128 + the signal's number, 130 for SIGINT, 143 for SIGTERM, as shells expect.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

#: the signals that stop a run
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_received: int | None = None  # the first stop signal of this process
_stop: threading.Event | None = None  # the event of the stoppable block that runs


class Interrupted(KeyboardInterrupt):
    """A run ended by ``signum`` (SIGINT or SIGTERM)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = signum



def exit_code(signum: int) -> int:
    """The exit code of a run stopped by ``signum``: 128 + its number, 130 for SIGINT, 143 for SIGTERM."""
    return 128 + signum


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


def _handle(signum: int, frame: FrameType | None) -> None:
    global _received
    if _received is None:
        _received = signum
        if _stop is not None:
            _stop.set()  # the run stops at its next activation and reports
            return
    raise Interrupted(_received)


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """Handle SIGINT and SIGTERM alike while the block runs (a verb); the previous
    handlers are restored after it. Outside the main thread (which alone receives
    signals) nothing changes."""
    global _received
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received = None
    previous = {signum: signal.signal(signum, _handle) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def stoppable() -> Iterator[threading.Event]:
    """An event that a stop signal sets while the block runs (instead of raising); pass
    it as the ``stop`` of a lock-step or real-time run. Already set when a signal came
    before the block."""
    global _stop
    event = threading.Event()
    if _received is not None:
        event.set()
    previous, _stop = _stop, event
    try:
        yield event
    finally:
        _stop = previous


def finish(verb: str, kept: str) -> int:
    """The exit code of a verb that printed its report: 0, or after a stop signal the
    line "ladder VERB: interrupted by SIGTERM: KEPT" on stderr and 128 + the signal."""
    if _received is None:
        return 0
    print(f"ladder {verb}: interrupted by {signal_name(_received)}: {kept}", file=sys.stderr, flush=True)
    return exit_code(_received)
