"""Errors of the CAN layer that a command reports as one line, without a traceback.

Each message says what is wrong, where (file, message, signal, interface) and what
to do. ``user_message`` and ``exit_code`` follow the convention of ``tools.cli``
(2: bad input, 3: environment problem).
"""
from __future__ import annotations


class CanIoError(Exception):
    """Base of the CAN layer's user-facing errors."""

    exit_code = 2

    @property
    def user_message(self) -> str:
        """The one-line message to print."""
        return str(self)


class DbcError(CanIoError, ValueError):
    """A DBC file that is missing, unreadable, or unfit for the raw codec."""


class EncodeError(CanIoError, ValueError):
    """Raw values that do not fit a message (unknown or missing signal, out of range)."""


class BusOpenError(CanIoError, OSError):
    """A CAN bus that cannot be opened (interface missing, driver error, no such channel)."""

    exit_code = 3


class LockstepError(CanIoError):
    """A lock-step run that cannot go on (a frame lost on the bus, no partner answering);
    raised by ``can_io.nodes.lockstep`` and ``sync`` (a class attribute of a class compiled
    by mypyc would not override ``exit_code``)."""

    exit_code = 3


class BusFaultError(CanIoError, OSError):
    """A CAN bus that failed beyond recovery while a node ran on it (the interface went away;
    ``can_io.reception``); the node ends with this one line."""

    exit_code = 3
