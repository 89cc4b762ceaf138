"""The lock-step figures of ``ladder bench hil`` (tools/bench/hil.py): speed per setup, and
where the run's time goes (``--breakdown``)."""
from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Sequence

from can_io.bus import open_bus
from can_io.codec import load_codec
from can_io.mailbox import Snapshot
from can_io.nodes.controller import ControllerCycle, CycleOutputs, FixedCycle
from can_io.nodes.frames import BitTiming, Frame
from can_io.nodes.lockstep import BusTransport, EcuAtCycles, Node, ScriptedFrames, run_lockstep
from tools.core.nodes import HilResult, bit_timing, make_ecu_node, make_plant_node, run_hil
from tools.core.scenario import Scenario, controller_config, end_us
from tools.native.select import describe_builds

LOCKSTEP_SECONDS = 20.0
TARGET_SPEED = 50.0  # issue 4: lock-step over the virtual bus, fixed-point ECU
CONTROLLERS = {"fixed": "fixed-point cycle", "design": "design controller"}
TRANSPORTS = ("memory", "virtual")


def bench_lockstep(repeats: int = 5, duration_s: float = LOCKSTEP_SECONDS) -> dict[str, float]:
    """Print and return the median lock-step speed (simulated s per wall s) per setup
    (``fixed/memory``, ``fixed/virtual``, ``design/memory``, ``design/virtual``)."""
    scenarios = {controller: Scenario(controller=controller, duration_s=duration_s) for controller in CONTROLLERS}
    for scenario in scenarios.values():
        run_hil(scenario)  # warm the caches (tables, plant discretizations, stuffing)
    figures: dict[str, list[float]] = {}
    cycle_us: list[float] = []
    frames = 0
    for repeat in range(repeats):
        for controller, scenario in scenarios.items():
            for transport in TRANSPORTS:
                result, wall_s = _timed_run(scenario, transport, f"bench-hil-{os.getpid()}-{repeat}")
                figures.setdefault(f"{controller}/{transport}", []).append(result.bus.end_us * 1e-6 / wall_s)
                frames = result.bus.frames
        cycle_us.append(_fixed_cycle_us(scenarios["fixed"]))
    speeds = {label: statistics.median(values) for label, values in figures.items()}
    print(f"builds: {describe_builds()}")
    print(f"lock-step, paper run ({duration_s:g} s simulated, {frames / duration_s:.0f} frames a simulated s, "
          f"{bit_timing(scenarios['fixed']).bitrate // 1000} kbit/s bus model); median of {repeats}, setups in turn:")
    for label, values in figures.items():
        controller, transport = label.split("/")
        print(f"  {CONTROLLERS[controller]:<18} {transport:<8} {speeds[label]:5.1f}x real time "
              f"(min {min(values):.1f}x, max {max(values):.1f}x)")
    for controller, name in CONTROLLERS.items():
        memory, virtual = speeds[f"{controller}/memory"], speeds[f"{controller}/virtual"]
        per_frame_us = (1 / virtual - 1 / memory) * duration_s / frames * 1e6
        print(f"  {name}: virtual bus / memory = {virtual / memory:.2f}; the bus costs {per_frame_us:.1f} us a frame")
    share = statistics.median(cycle_us) * 100 / 1e6 * speeds["fixed/memory"]  # 100 cycles a simulated s
    print(f"  fixed-point cycle (with its adapter): {statistics.median(cycle_us):.1f} us a cycle, {share:.0%} of the "
          "in-memory run")
    verdict = "met" if speeds["fixed/virtual"] >= TARGET_SPEED else "NOT met"
    print(f"  target >= {TARGET_SPEED:g}x over the virtual bus with the fixed-point cycle: {verdict}")
    return speeds


def _timed_run(scenario: Scenario, transport: str, channel: str) -> tuple[HilResult, float]:
    if transport == "memory":
        start = time.perf_counter()
        result = run_hil(scenario)
        return result, time.perf_counter() - start
    with open_bus("virtual", channel) as plant_side, open_bus("virtual", channel) as ecu_side:
        start = time.perf_counter()
        result = run_hil(scenario, (plant_side, ecu_side))
        return result, time.perf_counter() - start


def _fixed_cycle_us(scenario: Scenario) -> float:
    """Wall time (us) a cycle of the fixed-point cycle (with its adapter), stepped again on
    the snapshots one closed-loop run latched."""
    history = run_hil(scenario, keep_history=True).ecu.history
    cycle = FixedCycle(load_codec(), controller_config(scenario))
    start = time.perf_counter()
    for record in history:
        cycle.step(record.snapshot)
    return (time.perf_counter() - start) / len(history) * 1e6


class _Recorded:
    """A node that records what it hands over and every call it gets (activate / receive)."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.handed: list[tuple[int, Frame]] = []
        self.calls: list[tuple] = []  # (t_us,): activate; (frame id, data, t_us): receive
        self.next_activation = node.next_activation

    def activate(self, t_us: int) -> Sequence[tuple[int, Frame]]:
        self.calls.append((t_us,))
        out = self.node.activate(t_us)
        self.handed += out
        return out

    def receive(self, frame_id: int, data: bytes, t_us: int) -> object:
        self.calls.append((frame_id, data, t_us))
        return self.node.receive(frame_id, data, t_us)


class _RecordedCycle:
    """A controller cycle that records its outputs."""

    def __init__(self, cycle: ControllerCycle) -> None:
        self.cycle = cycle
        self.outputs: list[CycleOutputs] = []

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        self.outputs.append(self.cycle.step(snapshot))
        return self.outputs[-1]


class _ReplayedCycle:
    """A controller cycle that returns recorded outputs in order."""

    def __init__(self, outputs: Sequence[CycleOutputs]) -> None:
        self._outputs = iter(outputs)

    def step(self, snapshot: Snapshot) -> CycleOutputs:
        return next(self._outputs)


def _drive(node: Node, calls: Sequence[tuple]) -> None:
    """Make the recorded calls of a node on a fresh one."""
    for call in calls:
        if len(call) == 1:
            node.activate(call[0])
            node.next_activation()
        else:
            node.receive(*call)


def bench_breakdown(repeats: int = 5, duration_s: float = LOCKSTEP_SECONDS) -> dict[str, float]:
    """Print and return where the lock-step run's time goes (CPU ms per simulated s, best of
    ``repeats``), the fixed-point cycle, the paper run: the whole run in memory; the cycle
    (the run minus the run with the cycle replaced by its outputs); the plant node and the
    ECU node (cycle replayed), each driven alone by the calls it got; the bus model (the
    scheduler on both nodes' recorded frames) with and without exact stuffing; the rest
    (what the parts leave, the calls between them); and python-can's virtual bus (the run
    over it minus the run in memory)."""
    scenario = Scenario(controller="fixed", duration_s=duration_s)
    codec, end = load_codec(), end_us(scenario)
    plant, ecu = _Recorded(make_plant_node(scenario, codec)), make_ecu_node(scenario, codec)
    ecu.controller = cycle = _RecordedCycle(ecu.controller)
    ecu_node = _Recorded(EcuAtCycles(ecu))
    run_lockstep([plant, ecu_node], end)

    def ecu_replayed() -> EcuAtCycles:
        node = make_ecu_node(scenario, codec)
        node.controller = _ReplayedCycle(cycle.outputs)
        return EcuAtCycles(node)

    def over_virtual() -> None:
        with open_bus("virtual", f"bench-breakdown-{os.getpid()}") as plant_side, \
                open_bus("virtual", f"bench-breakdown-{os.getpid()}") as ecu_side:
            transport = BusTransport((plant_side, ecu_side), [0, 1])
            run_lockstep([make_plant_node(scenario, codec), EcuAtCycles(make_ecu_node(scenario, codec))], end,
                         transport=transport)

    parts: dict[str, Callable[[], object]] = {
        "whole run in memory": lambda: run_lockstep(
            [make_plant_node(scenario, codec), EcuAtCycles(make_ecu_node(scenario, codec))], end),
        "cycle replayed": lambda: run_lockstep([make_plant_node(scenario, codec), ecu_replayed()], end),
        "plant node": lambda: _drive(make_plant_node(scenario, codec), plant.calls),
        "ECU node": lambda: _drive(ecu_replayed(), ecu_node.calls),
        "bus model": lambda: run_lockstep([ScriptedFrames(plant.handed), ScriptedFrames(ecu_node.handed)], end),
        "bus model, no stuffing": lambda: run_lockstep(
            [ScriptedFrames(plant.handed), ScriptedFrames(ecu_node.handed)], end, BitTiming(stuffing="none")),
        "whole run over virtual": over_virtual,
    }
    best = dict.fromkeys(parts, float("inf"))
    for _ in range(repeats):
        for name, run in parts.items():
            start = time.thread_time()
            run()
            best[name] = min(best[name], (time.thread_time() - start) * 1e9 / end)
    whole, unstuffed = best["whole run in memory"], best["bus model, no stuffing"]
    parts = {
        "fixed-point cycle (compiled or not) and adapter": whole - best["cycle replayed"],
        "plant node: plant, sensors, lever, codec, valve mailbox": best["plant node"],
        "ECU node: mailboxes, latch, frames (cycle replayed)": best["ECU node"],
        "bus model: scheduler": unstuffed,
        "bus model: exact stuffing (CRC-15, stuff bits)": best["bus model"] - unstuffed,
    }
    figures = {"whole run in memory": whole, **parts,
               "rest: what the parts alone do not show (calls between them, caches)": whole - sum(parts.values()),
               "python-can virtual bus (BusTransport, send, copy, receive)": best["whole run over virtual"] - whole}
    print(f"where the time goes, fixed-point cycle, paper run ({duration_s:g} s simulated), CPU ms per simulated s, "
          f"best of {repeats}:")
    for name, value in figures.items():
        print(f"  {name:<70} {value:6.2f}")
    return figures
