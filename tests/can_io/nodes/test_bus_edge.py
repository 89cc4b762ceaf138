"""The bus edge (docs/can.md, "Frame acceptance" and "Bus faults"): frames of every kind that
is not data, at random and in bursts, against a running ECU node in lock-step and over
udp_multicast; bus errors that must not end the ECU; a bus broken for longer than the input
timeouts, which must end in FAULT with the valve ramping to 0.

In lock-step the frames the modelled bus cannot carry (error, remote, CAN FD) reach the ECU
at its CAN controller (:class:`ControllerInjector`, by receive key); 29-bit frames also go
over the modelled bus. A rejected frame must change nothing: the run equals the run without
it, bit for bit, and the frame is counted under its kind.
"""
from __future__ import annotations

import errno
import functools
import socket
import threading
import time
from collections.abc import Sequence

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from can_io.bus import open_bus
from can_io.errors import BusFaultError
from can_io.nodes.controller import VALVE_RAW_RANGE
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import Frame
from can_io.nodes.realtime import run_ecu_realtime, run_hil_realtime
from can_io.nodes.sync import ServedRun, serve_lockstep_ecu
from can_io.reception import BusErrors
from firmware_ref.fixed import state_machine as sm
from tools.core.nodes import make_ecu_node, make_plant_node, run_hil, run_plant_lockstep
from tools.core.scenario import Scenario, end_us
from bus_edge_support import (
    CODEC, INJECT_FROM_US, INJECT_TO_US, INPUTS, REJECTED, SCENARIO, ControllerInjector, frames_of_every_kind, run_against,
)


def run(script: Sequence[tuple[int, str, str, bool]] = (),
        bus_frames: Sequence[tuple[int, Frame]] = ()) -> tuple[EcuNode, object, ControllerInjector]:
    ecu = make_ecu_node(SCENARIO, CODEC, keep_history=True)
    return (ecu, *run_against(ecu, script, bus_frames))


@functools.lru_cache(maxsize=1)
def reference() -> tuple[EcuNode, object, ControllerInjector]:
    return run()


def latches(ecu: EcuNode) -> list[tuple[object, ...]]:
    return [(record.k, dict(record.snapshot.values), dict(record.snapshot.counters), dict(record.snapshot.fresh),
             record.outputs.valve_command) for record in ecu.history]


def assert_valve_in_range(ecu: EcuNode) -> None:
    low, high = VALVE_RAW_RANGE
    assert all(low <= record.outputs.valve_command <= high for record in ecu.history)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames_of_every_kind)
def test_random_frames_of_every_rejected_kind_change_nothing_and_are_counted_by_kind(script) -> None:
    ecu, plant, injector = run(script)
    base_ecu, base_plant, _ = reference()
    counts, base = ecu.frame_counts(), base_ecu.frame_counts()
    assert {kind: counts[kind] - base[kind] for kind in REJECTED} == {kind: injector.injected[kind] for kind in REJECTED}
    assert counts["accepted"] == base["accepted"] and counts["stale"] == base["stale"]
    assert latches(ecu) == latches(base_ecu)  # no latched value, counter or freshness changed
    assert np.array_equal(plant.trajectory().phi, base_plant.trajectory().phi)  # the plant, bit for bit
    assert_valve_in_range(ecu)


def test_bursts_of_every_kind_at_one_instant_are_counted_and_change_nothing() -> None:
    burst = [(INJECT_FROM_US + 300_000, kind, name, also) for kind in REJECTED for name in INPUTS
             for also in (False, True) for _ in range(40)]
    ecu, _, injector = run(burst)
    counts, base = ecu.frame_counts(), reference()[0].frame_counts()
    assert all(counts[kind] - base[kind] == injector.injected[kind] == 400 for kind in REJECTED)
    assert latches(ecu) == latches(reference()[0])
    assert "FAULT" not in {record.outputs.state for record in ecu.history}


def test_29_bit_frames_with_a_dbc_number_on_the_modelled_bus_are_not_that_message() -> None:
    """0x00000110 carrying a valid HandLever payload (position -0.777, fresh counters) wins every
    arbitration (its 11 base bits are 0) and reaches the ECU as a 29-bit frame: counted, never latched."""
    lever = CODEC["HandLever"]
    forged = -777
    values = [forged if name == "Lever_Position" else 1 for name in lever.signal_names]
    frames = [(t_us, Frame(lever.frame_id, lever.encode(values, index % 16), extended=True))
              for index, t_us in enumerate(range(INJECT_FROM_US, INJECT_TO_US, 5_000))]
    ecu, plant, _ = run(bus_frames=frames)
    assert ecu.frame_counts()["extended"] == len(frames) == 200
    assert plant.valve.extended == len(frames)  # the plant's valve node counts them too
    assert all(record.snapshot.values.get("Lever_Position") != forged for record in ecu.history)
    assert "FAULT" not in {record.outputs.state for record in ecu.history}
    assert_valve_in_range(ecu)


# -- over udp_multicast ----------------------------------------------------------------------------
def send_garbage_datagrams(port: int, count: int) -> None:
    """Raw bytes (no msgpack message) to python-can's default IPv6 udp_multicast group and ``port``."""
    from can.interfaces.udp_multicast.bus import UdpMulticastBus

    with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as raw:
        raw.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, 1)
        raw.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_LOOP, 1)
        for index in range(count):
            raw.sendto(bytes([0xC1, index % 256, 0xFF]) * (1 + index % 5), (UdpMulticastBus.DEFAULT_GROUP_IPv6, port))


def test_over_udp_multicast_every_kind_is_counted_and_garbage_datagrams_do_not_end_the_ecu(bus_pair, udp_port) -> None:
    """`ladder ecu --realtime -i udp_multicast` (run_ecu_realtime) gets a good HandLever, then frames of
    every kind that is not data (each a valid HandLever payload with another position) and malformed
    datagrams: it runs every cycle, counts each frame by kind and each datagram as a receive error,
    and its latch keeps the good lever."""
    sender, ecu_bus = bus_pair("udp_multicast", port=udp_port, fd=True)
    ecu = make_ecu_node(SCENARIO, CODEC, keep_history=True)
    lever = CODEC["HandLever"]
    good = lever.encode([1 if name == "Lever_Deadman" else 321 for name in lever.signal_names], 3)
    forged = lever.encode([1 if name == "Lever_Deadman" else -654 for name in lever.signal_names], 4)
    kinds = {"error": dict(is_error_frame=True), "remote": dict(is_remote_frame=True, data=b"", dlc=4),
             "extended": dict(is_extended_id=True), "fd": dict(is_fd=True)}

    def traffic() -> None:
        time.sleep(0.3)
        sender.send(can.Message(arbitration_id=lever.frame_id, data=good, is_extended_id=False))
        time.sleep(0.05)
        for _ in range(5):
            for fields in kinds.values():
                sender.send(can.Message(**{"arbitration_id": lever.frame_id, "data": forged,
                                           "is_extended_id": False, **fields}))
        send_garbage_datagrams(udp_port, 25)

    thread = threading.Thread(target=traffic)
    thread.start()
    report = run_ecu_realtime(ecu, ecu_bus, duration_s=0.8)
    thread.join()
    counts = ecu.frame_counts()
    assert report.activations == ecu.cycle == 80  # it never stopped
    assert {kind: counts[kind] for kind in kinds} == dict.fromkeys(kinds, 5)
    assert counts["accepted"] == 1
    # as a SocketCAN error class, the id 0x110 has CAN_ERR_RESTARTED (0x100) set
    assert report.bus_errors.counts == {"receive CanOperationError": 25, "error frame restarted": 5}
    assert "could not unpack received message" in report.bus_errors.last
    latched = ecu.history[-1].snapshot
    assert latched.values["Lever_Position"] == 321 and latched.counters["HandLever"] == 3
    assert_valve_in_range(ecu)


def test_the_lockstep_ecu_counts_garbage_datagrams_and_the_run_stays_the_memory_run(udp_port) -> None:
    """`ladder ecu` (serve_lockstep_ecu) waiting for its plant gets malformed datagrams: it counts them
    and carries on; the lock-step run that follows is the in-memory run to the bit."""
    scenario = Scenario(duration_s=0.5)
    served: list[ServedRun] = []
    ecu = make_ecu_node(scenario, CODEC)
    with open_bus("udp_multicast", port=udp_port) as ecu_bus:
        thread = threading.Thread(target=lambda: served.append(serve_lockstep_ecu(ecu_bus, ecu, 30.0)))
        thread.start()
        try:
            send_garbage_datagrams(udp_port, 10)
            time.sleep(0.3)
            with open_bus("udp_multicast", port=udp_port) as plant_bus:
                result = run_plant_lockstep(scenario, plant_bus, 30.0)
        finally:
            thread.join(timeout=60)
    assert served[0].cycles == 50 and served[0].bus_errors.counts == {"receive CanOperationError": 10}
    assert result.trajectory.identical(run_hil(scenario).trajectory)


# -- bus faults ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("error_class", "controller", "condition"), [
    (0x040, 0x00, "bus-off"), (0x004, 0x10, "error-passive"), (0x004, 0x20, "error-passive"),
    (0x004, 0x04, "error-warning"), (0x100, 0x00, "restarted"), (0x008, 0x00, "other"),
])
def test_error_frames_are_counted_by_the_condition_they_report(error_class, controller, condition) -> None:
    """SocketCAN's error frames (linux/can/error.h): class in the id, controller state in byte 1."""
    errors = BusErrors()

    class OneErrorFrame:
        def recv(self, timeout: float) -> can.Message:
            return can.Message(arbitration_id=error_class, is_error_frame=True, data=bytes((0, controller, 0, 0)))

    message = errors.recv(OneErrorFrame(), 0.0)  # type: ignore[arg-type]
    assert message is not None and message.is_error_frame  # still handed on: the ECU counts it as "error"
    assert errors.counts == {f"error frame {condition}": 1}


class BrokenBus:
    """A bus handle whose recv and send fail with ``error`` within the ``windows`` (from, to:
    monotonic s) and pass through to ``bus`` otherwise."""

    def __init__(self, bus: can.BusABC, error: Exception, *windows: tuple[float, float]) -> None:
        self.bus, self.error, self.windows = bus, error, windows
        self.failures = 0
        self.channel_info = bus.channel_info

    def _broken(self) -> bool:
        now = time.monotonic()
        return any(start <= now < end for start, end in self.windows)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self._broken():
            self.failures += 1
            raise self.error
        return self.bus.recv(timeout)

    def send(self, message: can.Message, timeout: float | None = None) -> None:
        if self._broken():
            raise self.error
        self.bus.send(message, timeout)


def test_a_bus_broken_longer_than_the_timeouts_ends_in_fault_with_the_valve_ramped_to_zero(bus_pair) -> None:
    """From 1.2 s of a real-time run every receive and send of the ECU's bus fails (socketcan's
    CanOperationError with ENETDOWN) for 0.6 s: the ECU keeps its 10 ms cycles, counts the errors,
    its inputs go stale, the state machine reaches FAULT and the valve command ramps to 0."""
    scenario = Scenario(lever="raise_full", duration_s=2.5)
    plant, ecu = make_plant_node(scenario, CODEC), make_ecu_node(scenario, CODEC, keep_history=True)
    plant_bus, ecu_bus = bus_pair("virtual")
    start = time.monotonic() + 0.05  # run_hil_realtime starts its clock 50 ms after the call
    broken = BrokenBus(ecu_bus, can.CanOperationError("Failed to receive: Network is down", errno.ENETDOWN),
                       (start + 1.2, start + 1.8))
    result = run_hil_realtime(plant, ecu, (plant_bus, broken), end_us(scenario) / 1e6)  # type: ignore[arg-type]
    assert result.ecu.activations == ecu.cycle == 250
    assert broken.failures > 0 and result.ecu.bus_errors.counts["receive CanOperationError ENETDOWN"] == broken.failures
    assert result.ecu.bus_errors.counts["send CanOperationError ENETDOWN"] > 0
    states = [record.outputs.state for record in ecu.history]
    assert "ACTIVE" in states[:120]  # it was moving before the break
    fault = states.index("FAULT")
    assert 120 <= fault <= 180 + sm.STALE_LIMIT_CYCLES
    commands = [record.outputs.valve_command for record in ecu.history[fault:]]
    assert abs(commands[0]) > sm.STOP_RAMP  # the valve was open
    for before, after in zip(commands, commands[1:]):  # STOP_RAMP a cycle to 0, then 0
        assert abs(after) == max(0, abs(before) - sm.STOP_RAMP) and after * before >= 0
    assert commands[-1] == 0 and states[-1] == "FAULT"


def test_an_interface_that_is_gone_ends_the_ecu_with_exit_3(bus_pair) -> None:
    bus, _ = bus_pair("virtual")
    gone = BrokenBus(bus, OSError(errno.ENODEV, "No such device"), (0.0, float("inf")))
    ecu = make_ecu_node(SCENARIO, CODEC)
    errors = BusErrors("socketcan channel vcan0", gone_after_s=0.2)
    with pytest.raises(BusFaultError) as raised:
        run_ecu_realtime(ecu, gone, duration_s=5.0, errors=errors)  # type: ignore[arg-type]
    assert raised.value.exit_code == 3
    message = raised.value.user_message
    assert "socketcan channel vcan0 is gone" in message and "ENODEV" in message and "\n" not in message
    assert 15 <= ecu.cycle <= 60  # it cycled (and counted) until the interface had been gone for 0.2 s
    assert errors.counts["receive OSError ENODEV"] > 0


def test_by_default_the_gone_message_names_the_bus_as_python_can_does(bus_pair) -> None:
    bus, _ = bus_pair("virtual")
    gone = BrokenBus(bus, OSError(errno.ENETDOWN, "Network is down"), (0.0, float("inf")))
    errors = BusErrors(gone_after_s=0.02)
    with pytest.raises(BusFaultError) as raised:
        for _ in range(1000):
            errors.recv(gone, 0.001)  # type: ignore[arg-type]
    assert f"the bus ({bus.channel_info}) is gone" in raised.value.user_message


def test_errors_that_come_and_go_never_end_the_ecu(bus_pair) -> None:
    """ENODEV for 0.15 s, a working bus for 0.05 s, ENODEV for 0.15 s again: 0.3 s of errors, but never
    gone for 0.2 s at a stretch, so the ECU runs to its end."""
    bus, _ = bus_pair("virtual")
    ecu = make_ecu_node(SCENARIO, CODEC)  # before the clock starts: building it can outlast the windows on a busy machine
    errors = BusErrors(gone_after_s=0.2)
    now = time.monotonic()
    flaky = BrokenBus(bus, OSError(errno.ENODEV, "No such device"), (now, now + 0.15), (now + 0.2, now + 0.35))
    report = run_ecu_realtime(ecu, flaky, duration_s=0.5, errors=errors)  # type: ignore[arg-type]
    assert report.activations == 50 and errors.counts["receive OSError ENODEV"] == flaky.failures > 0
