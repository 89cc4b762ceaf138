"""Open a python-can bus from options, python-can's configuration, or the default.

Resolution order (python-can's own): the given options, then ``can.rc``, the
environment (``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE``, ``CAN_CONFIG``), then
the config files (``~/can.conf``, ``/etc/can.conf``, ``~/.can``, ``~/.canrc``). When
none of them names an interface, ``virtual`` is used (in-process bus).

Interfaces that work on machines without kernel CAN: ``virtual`` (one process),
``udp_multicast`` (between processes on this host; frames can be lost silently
under load, and a sender receives its own frames). ``socketcan`` needs a kernel
with AF_CAN and a ``vcan0`` (see :data:`VCAN_SETUP`); every other python-can
interface works by name.

:class:`FrameMessage` is the ``can.Message`` the nodes' frames are sent as (here, not in
the mypyc-compiled ``can_io.nodes.frames``: a compiled class cannot subclass ``can.Message``).
"""
from __future__ import annotations

import argparse
import configparser
import errno
from typing import Any

import can
import can.cli

from can_io.errors import BusOpenError

DEFAULT_INTERFACE = "virtual"
VCAN_SETUP = "sudo modprobe vcan; sudo ip link add dev vcan0 type vcan; sudo ip link set up vcan0"

#: python-can's option names (``can.cli.add_bus_arguments``) that map to bus keywords
_BUS_OPTIONS = ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing")

_new_message = object.__new__


class FrameMessage(can.Message):
    """A ``can.Message`` whose copy is cheap: python-can's virtual bus deep-copies every
    message for every receiver, and the generic deep copy costs more than the rest of a
    send. The copy is a plain ``can.Message`` with its own ``bytearray`` of the data."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, object] | None) -> can.Message:
        if memo is not None and id(memo) not in memo:
            # copy.deepcopy keeps the original alive in memo[id(memo)], a list it creates on a
            # KeyError: a fresh memo every send made that one exception a tenth of the bus's cost
            memo[id(memo)] = []
        copy = _new_message(can.Message)
        copy.timestamp, copy.arbitration_id, copy.channel = self.timestamp, self.arbitration_id, self.channel
        copy.is_extended_id, copy.is_remote_frame = self.is_extended_id, self.is_remote_frame
        copy.is_error_frame, copy.is_fd, copy.is_rx = self.is_error_frame, self.is_fd, self.is_rx
        copy.bitrate_switch, copy.error_state_indicator = self.bitrate_switch, self.error_state_indicator
        copy.dlc, copy.data = self.dlc, bytearray(self.data)
        return copy


def bus_config(
    interface: str | None = None, channel: str | int | None = None, bitrate: int | None = None, **kwargs: Any
) -> dict[str, Any]:
    """The keyword arguments ``open_bus`` passes to ``can.Bus`` (options merged with config)."""
    given = {"interface": interface, "channel": channel, "bitrate": bitrate, **kwargs}
    given = {key: value for key, value in given.items() if value is not None}
    try:
        configured = _configured_interface()
        if "interface" not in given and configured is None:
            given["interface"] = DEFAULT_INTERFACE
        return dict(can.util.load_config(config=given))
    except can.CanInterfaceNotImplementedError:
        if "interface" in given:
            name, source = given["interface"], "given"
        else:
            name, source = configured, "from the python-can configuration (can.rc, CAN_INTERFACE, ~/.canrc)"
        raise BusOpenError(
            f"unknown CAN interface {name!r} ({source}); choose one of: {', '.join(sorted(can.VALID_INTERFACES))}"
        ) from None
    except (ValueError, TypeError, configparser.Error) as error:
        raise BusOpenError(
            f"bus options or python-can configuration unusable ({error}); check the options given, "
            "the CAN_* environment variables and ~/.canrc"
        ) from error


def open_bus(
    interface: str | None = None, channel: str | int | None = None, bitrate: int | None = None, **kwargs: Any
) -> can.BusABC:
    """Open a CAN bus; ``kwargs`` go to the python-can interface. Close it (``with``) when done.

    ``bitrate`` in bit/s (the ladder bus runs at 500 kbit/s; irrelevant for virtual,
    udp_multicast and vcan). Raises :class:`BusOpenError` naming interface, channel
    and what to do when the bus cannot be opened.
    """
    config = bus_config(interface, channel, bitrate, **kwargs)
    try:
        return can.Bus(ignore_config=True, **config)
    except Exception as error:  # backends raise anything from OSError to NameError
        raise BusOpenError(_open_failure(config, error)) from error


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """Add python-can's standard bus options (``-i/--interface``, ``-c/--channel``,
    ``-b/--bitrate``, ``--fd``, ``--data-bitrate``, ``--timing``, ``--bus-kwargs``) to
    ``parser``, exactly as ``python -m can.logger`` has them. Unset options fall back
    to the python-can configuration, then to ``virtual``.
    """
    can.cli.add_bus_arguments(parser, group_title=f"CAN bus (default: python-can config, else {DEFAULT_INTERFACE})")


def bus_options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The ``open_bus`` keyword arguments that :func:`add_bus_arguments` parsed (unset ones left out)."""
    options = {key: getattr(args, key) for key in _BUS_OPTIONS if getattr(args, key, None) is not None}
    options.update(getattr(args, "bus_kwargs", None) or {})
    return options


def open_bus_from_args(args: argparse.Namespace) -> can.BusABC:
    """``open_bus`` with the options that :func:`add_bus_arguments` parsed."""
    return open_bus(**bus_options_from_args(args))


def _configured_interface() -> str | None:
    """The interface that python-can's rc, environment or config files name, if any."""
    for source in (can.rc, can.util.load_environment_config(), can.util.load_file_config()):
        name = source.get("interface") or source.get("bustype")
        if name:
            return str(name)
    return None


def _open_failure(config: dict[str, Any], error: Exception) -> str:
    interface, channel = config.get("interface"), config.get("channel")
    what = f"cannot open CAN bus: interface {interface!r}, channel {channel!r}: {type(error).__name__}: {error}"
    code = getattr(error, "errno", None)
    if interface == "socketcan" and code == errno.EAFNOSUPPORT:
        return (
            f"{what}. This kernel has no SocketCAN (AF_CAN); on a Linux host with the vcan module "
            f"run: {VCAN_SETUP}; otherwise use the QEMU test route (docs/vcan.md), or -i virtual "
            "(one process) / -i udp_multicast (between processes)"
        )
    if interface == "socketcan" and code in (errno.ENODEV, errno.ENXIO):
        return f"{what}. No such CAN network interface; create a virtual one: {VCAN_SETUP}"
    return (
        f"{what}. Check that the {interface} driver/hardware is installed and the channel exists, "
        "or use -i virtual / -i udp_multicast"
    )
