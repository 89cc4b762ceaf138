"""Suite-wide settings and fixtures: BLAS single-threaded (importing tools sets it, before
numpy is imported); no user python-can configuration; private CAN buses."""
from __future__ import annotations

import tools  # noqa: F401 (tools/__init__.py: BLAS_THREADS; selects the compiled builds)

import itertools
import os
from collections.abc import Callable, Iterator

import can
import pytest

from can_io.bus import open_bus

_ports = itertools.count(0)


@pytest.fixture(autouse=True)
def no_user_can_config(monkeypatch: pytest.MonkeyPatch) -> None:
    """Hide the user's python-can configuration (environment, rc, config files)."""
    for variable in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setattr(can, "rc", {})
    monkeypatch.setattr(can.util, "CONFIG_FILES", [])


@pytest.fixture
def udp_port() -> int:
    """A udp_multicast port of this test alone: 20000-29999 (tests/can_io uses 40000-59999),
    spread by process id so that concurrent runs on this host do not meet."""
    return 20_000 + (os.getpid() * 16 + next(_ports)) % 10_000


@pytest.fixture
def bus_pair(request: pytest.FixtureRequest) -> Iterator[Callable[..., tuple[can.BusABC, can.BusABC]]]:
    """``bus_pair(interface, **kwargs)``: two handles on one private channel, shut down after."""
    opened: list[can.BusABC] = []

    def make(interface: str = "virtual", **kwargs: object) -> tuple[can.BusABC, can.BusABC]:
        if interface == "virtual":
            kwargs.setdefault("channel", f"hil-{os.getpid()}-{request.node.name}")
        pair = open_bus(interface, **kwargs), open_bus(interface, **kwargs)
        opened.extend(pair)
        return pair

    yield make
    for bus in opened:
        bus.shutdown()
