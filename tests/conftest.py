"""Suite-wide settings and fixtures: BLAS single-threaded (importing tools sets it, before
numpy is imported); no user python-can configuration; private CAN buses; the C builds and the
controller vectors, made once per test run and shared by the pytest-xdist workers."""
from __future__ import annotations

import tools  # noqa: F401 (tools/__init__.py: BLAS_THREADS; selects the compiled builds)

import itertools
import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import can
import pytest

from can_io.bus import open_bus
from toolchain_support import require_toolchain
from tools.vectors.format import VectorCase, find_cases, read_case
from tools.vectors.targets import TARGETS, cached_c_harness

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


def run_shared_dir(config: pytest.Config, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of this test run that every pytest-xdist worker sees (each worker's own
    basetemp is a popen-gwN folder inside it); without xdist, the run's basetemp. (Not the
    PYTEST_XDIST_WORKER variable: a pytest that a test starts inherits it.)"""
    basetemp = tmp_path_factory.getbasetemp()
    return basetemp.parent if hasattr(config, "workerinput") else basetemp


@pytest.fixture(scope="session")
def c_build(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``c_build(source, flags=("-O2",), compiler="gcc")``: the harness built once per test run
    (tools.vectors.targets.cached_c_harness, keyed by the hash of its inputs), whichever test
    or worker asks first; a compiler missing here fails or skips the test (toolchain_support)."""
    cache = run_shared_dir(request.config, tmp_path_factory) / "c-builds"

    def build(source: Path, flags: Sequence[str] = ("-O2",), compiler: str = "gcc") -> Path:
        require_toolchain(compiler, flags)
        return cached_c_harness(source, cache, flags, compiler)
    return build


@pytest.fixture(scope="session")
def controller_vectors() -> Path:
    """The controller's committed reference set (firmware_ref/vectors/controller, docs/vectors.md);
    read-only."""
    return TARGETS["controller"].committed_set


@pytest.fixture(scope="session")
def controller_cases(controller_vectors: Path) -> dict[str, VectorCase]:
    """The controller's cases read once per worker (reading and checking the 18 MB of hex rows
    takes seconds): case name -> case, in name order; read-only."""
    return {folder.name: read_case(folder) for folder in find_cases([controller_vectors])}
