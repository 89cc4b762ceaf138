"""Bus factory: options, python-can config, default virtual; udp_multicast; clear errors."""
from __future__ import annotations

import argparse
import os
import time

import can
import pytest

from can_io.bus import VCAN_SETUP, add_bus_arguments, bus_config, open_bus, open_bus_from_args
from can_io.codec import load_codec
from can_io.errors import BusOpenError


def lever_message(position: int) -> can.Message:
    lever = load_codec()["HandLever"]
    return can.Message(arbitration_id=lever.frame_id, data=lever.encode([1, position], 0), is_extended_id=False)


def receive_matching(bus: can.BusABC, sent: can.Message, timeout_s: float = 2.0) -> can.Message | None:
    deadline = time.monotonic() + timeout_s
    while (remaining := deadline - time.monotonic()) > 0:
        message = bus.recv(remaining)
        if message is not None and message.arbitration_id == sent.arbitration_id and message.data == sent.data:
            return message
    return None


def test_default_is_virtual() -> None:
    assert bus_config()["interface"] == "virtual"


def test_options_come_before_python_can_config(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "udp_multicast")
    monkeypatch.setenv("CAN_BITRATE", "250000")
    assert bus_config()["interface"] == "udp_multicast"
    config = bus_config("virtual", "ladder", 500_000)
    assert (config["interface"], config["channel"], config["bitrate"]) == ("virtual", "ladder", 500_000)


def test_two_virtual_buses_exchange_a_frame() -> None:
    channel = f"ladder-test-{os.getpid()}"
    with open_bus(channel=channel) as sender, open_bus("virtual", channel) as receiver:
        sent = lever_message(123)
        sender.send(sent)
        assert receive_matching(receiver, sent) is not None


def test_two_udp_multicast_buses_exchange_a_frame() -> None:
    port = 40_000 + os.getpid() % 20_000  # apart from other test runs on this host
    with open_bus("udp_multicast", port=port) as sender, open_bus("udp_multicast", port=port) as receiver:
        sent = lever_message(-77)
        sender.send(sent)
        received = receive_matching(receiver, sent)
        assert received is not None and bytes(received.data) == bytes(sent.data)


def test_socketcan_without_vcan_is_a_clear_error() -> None:
    with pytest.raises(BusOpenError) as caught:
        open_bus("socketcan", "ladder_nocan")  # no such interface, here or on a host with vcan
    message = caught.value.user_message
    assert "interface 'socketcan', channel 'ladder_nocan'" in message and VCAN_SETUP in message
    assert caught.value.exit_code == 3


def test_unknown_interface_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(BusOpenError, match="unknown CAN interface 'vcan' \\(given\\); choose one of: .*socketcan"):
        open_bus("vcan")
    monkeypatch.setenv("CAN_INTERFACE", "bogus")
    with pytest.raises(BusOpenError, match="unknown CAN interface 'bogus' \\(from the python-can configuration"):
        open_bus()


def test_broken_python_can_config_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_CONFIG", "{not json")
    with pytest.raises(BusOpenError, match="python-can configuration unusable"):
        open_bus()


def test_bad_bus_option_is_a_clear_error() -> None:
    with pytest.raises(BusOpenError, match="Port config must be inside 0-65535 range"):
        open_bus("udp_multicast", port=70_000)


def test_command_line_options_mirror_python_can() -> None:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    args = parser.parse_args(["-i", "virtual", "-c", f"cli-{os.getpid()}", "-b", "500000",
                              "--bus-kwargs", "receive_own_messages=True"])
    assert (args.interface, args.bitrate) == ("virtual", 500_000)
    with open_bus_from_args(args) as bus:
        sent = lever_message(1)
        bus.send(sent)
        assert receive_matching(bus, sent, timeout_s=0.5) is not None  # receive_own_messages reached the bus
    with open_bus_from_args(parser.parse_args([])) as bus:
        assert isinstance(bus, can.interfaces.virtual.VirtualBus)
    with pytest.raises(SystemExit):
        parser.parse_args(["-i", "nosuchinterface"])
