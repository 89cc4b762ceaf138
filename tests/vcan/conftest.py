"""Fixtures of the real-SocketCAN tier: vcan0 buses, can-utils peers, candump recordings,
the live HIL run the can-utils tests compare against.

Any test that uses ``vcan_channel`` (directly or through ``vcan0``, ``vcan_bus_factory``,
``can_utils`` or ``candump_log``) is marked ``vcan`` automatically, so ``make test`` (-m "not vcan")
leaves it out and ``make test-vcan`` runs it: adding a test file here is all it takes.
Without vcan0 such a test skips, with the reason; under ``make test-vcan`` or in CI
(``LADDER_VCAN_REQUIRED=1`` or ``CI=true``) it fails instead.
"""
from __future__ import annotations

import random
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import can
import pytest

from tools.hil.child import LineProcess, end_process
from tools.vcan.tier import CHANNEL, interface_problem, tier_required

if TYPE_CHECKING:
    from hil_support import LiveRun


def _unavailable(reason: str) -> None:
    """Fail when the tier must run, else skip; both say what to do."""
    if tier_required():
        pytest.fail(f"{reason} (the vcan tier is required here: run it with 'make test-vcan')", pytrace=False)
    pytest.skip(f"{reason}; run 'make test-vcan' (boots a VM with vcan if this kernel has none)")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "vcan_channel" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.vcan)


@pytest.fixture(scope="session")
def vcan_channel() -> str:
    """Name of the CAN interface under test (vcan0), checked to exist and be up."""
    problem = interface_problem(CHANNEL)
    if problem is not None:
        _unavailable(problem)
    return CHANNEL


@pytest.fixture
def vcan_bus_factory(vcan_channel: str) -> Iterator[Callable[..., can.BusABC]]:
    """Open python-can socketcan buses on vcan0 (keyword arguments go to ``can.Bus``); all shut down after."""
    buses: list[can.BusABC] = []

    def open_bus(**kwargs: object) -> can.BusABC:
        bus = can.Bus(interface="socketcan", channel=vcan_channel, **kwargs)
        buses.append(bus)
        return bus

    yield open_bus
    for bus in buses:
        bus.shutdown()


@pytest.fixture
def vcan0(vcan_bus_factory: Callable[..., can.BusABC]) -> can.BusABC:
    """A python-can socketcan bus on vcan0 (it does not receive its own frames)."""
    return vcan_bus_factory()


def _random_frames(count: int, seed: int, max_remote_dlc: int = 8) -> list[can.Message]:
    """``count`` classical CAN frames from ``seed``: 11- and 29-bit ids, 0..8 data bytes, some remote."""
    rng = random.Random(seed)
    frames = []
    for _ in range(count):
        extended = rng.random() < 0.5
        arbitration_id = rng.getrandbits(29 if extended else 11)
        if rng.random() < 0.1:
            frame = can.Message(arbitration_id=arbitration_id, is_extended_id=extended, is_remote_frame=True,
                                dlc=rng.randint(0, max_remote_dlc))  # fmt: skip
        else:
            frame = can.Message(arbitration_id=arbitration_id, is_extended_id=extended,
                                data=rng.randbytes(rng.randint(0, 8)))  # fmt: skip
        frames.append(frame)
    return frames


@pytest.fixture
def random_frames() -> Callable[..., list[can.Message]]:
    """``random_frames(count, seed, max_remote_dlc=8)``: reproducible classical CAN frames."""
    return _random_frames


def _assert_same_frames(received: Sequence[can.Message | None], sent: Sequence[can.Message]) -> None:
    """Frame by frame: same id, id length, flags, DLC and data (time, channel, direction ignored)."""
    assert len(received) == len(sent), f"received {len(received)} frames, sent {len(sent)}"
    for index, (got, expected) in enumerate(zip(received, sent)):
        assert got is not None and got.equals(
            expected, timestamp_delta=None, check_channel=False, check_direction=False
        ), f"frame {index}: received {got}, sent {expected}"


@pytest.fixture
def assert_same_frames() -> Callable[[Sequence[can.Message | None], Sequence[can.Message]], None]:
    """``assert_same_frames(received, sent)``: fail at the first frame that differs."""
    return _assert_same_frames


def _tool_process(command: list[str]) -> LineProcess:
    """A running can-utils program whose standard output is read line by line."""
    return LineProcess(command, stderr=subprocess.PIPE)


class CanUtils:
    """Runs can-utils programs (cansend, candump, canplayer, ...) as independent peers."""

    def __init__(self) -> None:
        self._running: list[LineProcess] = []

    @staticmethod
    def _resolve(tool: str) -> str:
        path = shutil.which(tool)
        if path is None:
            _unavailable(f"{tool} not found (Debian package can-utils; tools/vcan/install.sh host installs it)")
        return path

    def run(self, tool: str, *args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
        """Run ``tool args`` to completion; fail the test with its error output if it fails."""
        command = [self._resolve(tool), *args]
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, check=False)
        if done.returncode != 0:
            pytest.fail(f"{' '.join(command)} exited {done.returncode}: {done.stderr.strip()}", pytrace=False)
        return done

    def start(self, tool: str, *args: str) -> LineProcess:
        """Start ``tool args`` in the background; it is stopped at the end of the test."""
        process = _tool_process([self._resolve(tool), *args])
        self._running.append(process)
        return process

    def stop_all(self) -> None:
        for process in self._running:
            process.stop()


@pytest.fixture
def can_utils(vcan_channel: str) -> Iterator[CanUtils]:
    """can-utils programs as peers on vcan0; background ones are stopped after the test."""
    utils = CanUtils()
    yield utils
    utils.stop_all()


#: the frame a recorder's start-up sends until candump has written it (not a DBC id)
PROBE = can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"vcanprob")
PROBE_LINE_END = f" {PROBE.arbitration_id:03X}#{PROBE.data.hex().upper()}"


#: candump's socket receive buffer (``-r``; beyond the system's limit as root): a recorder
#: descheduled in a 1-CPU emulated VM queues a burst (cangen's 1 ms frames) instead of dropping it
CANDUMP_RECEIVE_BUFFER_BYTES = 8 << 20


class CandumpLog:
    """``candump -L <channel>`` recording into ``path`` (line-buffered), proven to listen.

    Starting sends :data:`PROBE` frames until one is in the file, so every frame sent on
    the channel afterwards is recorded. ``lines()`` is the recording without those
    leading probes; ``wait_for(count)`` waits until it holds ``count`` frames;
    ``stop()`` ends candump (also on leaving a ``with`` block).
    """

    def __init__(self, channel: str, path: Path, listen_timeout_s: float = 20.0) -> None:
        self.path = path
        self._output = open(path, "w")  # noqa: SIM115 - closed by stop()
        self.process = subprocess.Popen(
            [CanUtils._resolve("stdbuf"), "-oL", CanUtils._resolve("candump"), "-L",
             "-r", str(CANDUMP_RECEIVE_BUFFER_BYTES), channel],
            stdout=self._output, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        try:
            self._prove_listening(channel, listen_timeout_s)
        except BaseException:
            self.stop()
            raise

    def _prove_listening(self, channel: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        with can.Bus(interface="socketcan", channel=channel) as prober:
            while not any(line.endswith(PROBE_LINE_END) for line in self._all_lines()[:1]):
                if self.process.poll() is not None or time.monotonic() > deadline:
                    self._fail(f"candump -L {channel} wrote no probe frame within {timeout_s:g} s")
                prober.send(PROBE)
                time.sleep(0.05)

    def _all_lines(self) -> list[str]:
        return self.path.read_text().splitlines()

    def lines(self) -> list[str]:
        """The recorded ``candump -L`` lines after the start-up probes."""
        lines = self._all_lines()
        probes = next((index for index, line in enumerate(lines) if not line.endswith(PROBE_LINE_END)), len(lines))
        return lines[probes:]

    def wait_for(self, count: int, timeout_s: float = 30.0) -> list[str]:
        """The lines once at least ``count`` frames are recorded; fails the test after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while len(lines := self.lines()) < count:
            if self.process.poll() is not None or time.monotonic() > deadline:
                self._fail(f"candump recorded {len(lines)} of {count} frames within {timeout_s:g} s")
            time.sleep(0.05)
        return lines

    def save(self, path: Path) -> Path:
        """Write the recording without the probes to ``path`` (a candump log); return ``path``."""
        path.write_text("".join(f"{line}\n" for line in self.lines()))
        return path

    def _fail(self, reason: str) -> None:
        error = "" if self.process.poll() is None else f" (candump exited {self.process.returncode})"
        pytest.fail(reason + error, pytrace=False)

    def stop(self) -> None:
        """Terminate candump (if still running), reap it and close the file."""
        end_process(self.process)
        if self.process.stderr is not None:
            self.process.stderr.close()
        self._output.close()

    def __enter__(self) -> CandumpLog:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


@pytest.fixture(scope="module")
def candump_log(vcan_channel: str) -> Iterator[Callable[[Path], CandumpLog]]:
    """``start(path)``: a :class:`CandumpLog` of vcan0 into ``path``; any still running is
    stopped at the end of the test module (module-scoped, so module fixtures can record)."""
    started: list[CandumpLog] = []

    def start(path: Path) -> CandumpLog:
        recorder = CandumpLog(vcan_channel, path)
        started.append(recorder)
        return recorder

    yield start
    for recorder in started:
        recorder.stop()


@pytest.fixture(scope="session")
def live_run(vcan_channel: str, tmp_path_factory: pytest.TempPathFactory) -> LiveRun:
    """The live HIL run (hil_support.record_live_run) while candump -L records vcan0; once
    a session, for the test files that compare against it."""
    from hil_support import record_live_run  # not at the top: test_tier.py runs this file alone

    folder = tmp_path_factory.mktemp("live")
    with CandumpLog(vcan_channel, folder / "candump_raw.log") as candump:
        return record_live_run(vcan_channel, candump, folder)
