"""What a node takes from a python-can bus: receive keys, and bus faults counted, not fatal.

Every python-can ``Message`` a node reads becomes its receive key
(:func:`message_key`, ``can_io.mailbox.receive_key``): the identifier with the flag bits
of its kind (29-bit, remote, error frame, CAN FD), so the mailboxes take only classic
data frames with a DBC identifier as data and count the rest by kind.

:class:`BusErrors` wraps ``bus.recv`` and ``bus.send`` of the real-time loops and the
lock-step ECU: an error of the bus (``can.CanError``, e.g. ``CanOperationError`` for a
malformed udp_multicast datagram, or an ``OSError`` of socketcan) is counted by kind
and the node carries on (after a pause of :data:`ERROR_PAUSE_S`, so a failing bus does
not hold a core); a bus that stays broken starves the inputs, and the ECU's state
machine goes to FAULT on the stale inputs as for a silent sensor. Error frames
(SocketCAN reports bus-off and error-passive this way) are counted by condition. Only
an interface that is gone ends the node: every receive for :data:`GONE_AFTER_S` failed
with one of :data:`GONE_ERRNOS` -> :class:`~can_io.errors.BusFaultError` (exit 3).
"""
from __future__ import annotations

import errno
import time
from typing import Final

import can

from can_io.errors import BusFaultError
from can_io.mailbox import receive_key

#: pause after a failed receive or send (s): a bus that fails at once must not spin a core
ERROR_PAUSE_S: Final = 0.001
#: errno values that say the interface is gone: no such device, no device, network down, socket closed
GONE_ERRNOS: Final = frozenset({errno.ENODEV, errno.ENXIO, errno.ENETDOWN, errno.EBADF})
#: how long (s) every receive must fail with one of GONE_ERRNOS before the node gives up
GONE_AFTER_S: Final = 2.0
#: SocketCAN error classes (linux/can/error.h: the error frame's id; CAN_ERR_CRTL details in byte 1)
_ERR_CRTL, _ERR_BUSOFF, _ERR_RESTARTED = 0x004, 0x040, 0x100
_CRTL_PASSIVE, _CRTL_WARNING = 0x30, 0x0C


def message_key(message: can.Message) -> int:
    """The receive key of a python-can message (``can_io.mailbox.receive_key``)."""
    return receive_key(message.arbitration_id, message.is_extended_id, message.is_remote_frame,
                       message.is_error_frame, message.is_fd)


def error_frame_condition(message: can.Message) -> str:
    """What a (SocketCAN-style) error frame reports: bus-off, error-passive, error-warning,
    restarted, or "other"."""
    error_class = message.arbitration_id
    controller = message.data[1] if len(message.data) > 1 else 0
    if error_class & _ERR_BUSOFF:
        return "bus-off"
    if error_class & _ERR_CRTL and controller & _CRTL_PASSIVE:
        return "error-passive"
    if error_class & _ERR_CRTL and controller & _CRTL_WARNING:
        return "error-warning"
    if error_class & _ERR_RESTARTED:
        return "restarted"
    return "other"


def _errno_of(error: BaseException) -> int | None:
    """The OS error number of ``error`` or of the error it was raised from (python-can wraps them)."""
    while error is not None:
        number = getattr(error, "errno", None) or getattr(error, "error_code", None)
        if isinstance(number, int):
            return number
        error = error.__cause__ or error.__context__  # type: ignore[assignment]
    return None


class BusErrors:
    """Receive and send errors and error frames of one node's bus, counted by kind.

    ``counts``: kind -> count, kinds like ``receive CanOperationError``, ``send OSError
    ENOBUFS``, ``error frame bus-off``; ``last``: the text of the last error. ``name``
    names the bus in the unrecoverable error (default: python-can's ``channel_info`` of
    the bus, e.g. ``socketcan channel 'vcan0'``).
    """

    def __init__(self, name: str | None = None, gone_after_s: float = GONE_AFTER_S) -> None:
        self.name = name
        self.gone_after_s = gone_after_s
        self.counts: dict[str, int] = {}
        self.last = ""
        self._gone_since: float | None = None

    def recv(self, bus: can.BusABC, timeout_s: float) -> can.Message | None:
        """``bus.recv(timeout_s)``; None after a timeout or a counted error (see the module docstring)."""
        try:
            message = bus.recv(timeout_s)
        except (can.CanError, OSError) as error:
            self._failed("receive", error, bus)
            time.sleep(min(max(timeout_s, 0.0), ERROR_PAUSE_S))
            return None
        self._gone_since = None
        if message is not None and message.is_error_frame:
            self._count(f"error frame {error_frame_condition(message)}", f"error frame {message}")
        return message

    def send(self, bus: can.BusABC, message: can.Message) -> bool:
        """``bus.send(message)``; False after a counted error (the frame is lost, as on a bus-off controller)."""
        try:
            bus.send(message)
        except (can.CanError, OSError) as error:
            self._failed("send", error, bus)
            return False
        return True

    def describe(self) -> str:
        """One report line: the counts by kind and the last error, or that there were none."""
        if not self.counts:
            return "bus errors: none"
        kinds = ", ".join(f"{kind} {count}" for kind, count in self.counts.items())
        return f"bus errors: {kinds} (last: {self.last})"

    def _count(self, kind: str, text: str) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.last = text

    def _failed(self, action: str, error: BaseException, bus: can.BusABC) -> None:
        number = _errno_of(error)
        name = errno.errorcode.get(number, str(number)) if number is not None else ""
        cause = error.__cause__
        because = "" if cause is None else f" ({type(cause).__name__}{f': {cause}' if str(cause) else ''})"
        self._count(f"{action} {type(error).__name__}{f' {name}' if name else ''}", f"{action}: {error}{because}")
        if action != "receive":
            return
        if number not in GONE_ERRNOS:
            self._gone_since = None
            return
        now = time.monotonic()
        if self._gone_since is None:
            self._gone_since = now
        elif now - self._gone_since >= self.gone_after_s:
            where = self.name or f"the bus ({getattr(bus, 'channel_info', 'CAN')})"
            raise BusFaultError(
                f"{where} is gone: every receive for {now - self._gone_since:.1f} s failed with {name} "
                f"({error}); check the interface (cable, driver, `ip link`) and start again")
