"""A scenario's nodes on the bus, and its lock-step runs (docs/hil.md).

:func:`make_plant_node` and :func:`make_ecu_node` build the two nodes of a
:class:`~tools.core.scenario.Scenario`; :func:`run_hil` runs both in one process, in
memory (``buses=None``) or over a python-can bus, and :func:`run_plant_lockstep` runs the
plant against an ECU in another process (``can_io.nodes.sync``). All of them give the
same trajectory to the bit for the same scenario; the real-time loops
(``can_io.nodes.realtime``) take the same nodes.
"""
from __future__ import annotations

import random
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import can

from can_io.codec import Codec, load_codec
from can_io.mailbox import ERROR_FLAG
from can_io.nodes.controller import ControllerCycle, DesignCycle, FixedCycle
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import BitTiming, Frame
from can_io.nodes.lockstep import BusStats, BusTransport, EcuAtCycles, Node, ScriptedFrames, run_lockstep
from can_io.nodes.plant import DEFAULT_TIMING, SENT_MESSAGES, PlantNode, PlantTrajectory, TxTiming
from can_io.nodes.sync import RemoteEcu
from firmware_ref.design.choices import IDENTIFY
from firmware_ref.fixed.calibration import DEFAULT as DEFAULT_CALIBRATION
from firmware_ref.fixed.calibration import Calibration
from tools.core.scenario import (
    Scenario, controller_config, design_schedule, end_us, fixed_calibration, make_plant, resolve,
)
from tools.errors import UserError

if TYPE_CHECKING:
    from tools.core.c_cycle import CTwinCycle
    from tools.core.c_ecu import CEcuNode


@dataclass(frozen=True, eq=False)
class HilResult:
    """A run's truth (``trajectory``), the bus statistics, and the nodes (for their counters)."""

    trajectory: PlantTrajectory
    bus: BusStats
    plant: PlantNode
    ecu: EcuNode | CEcuNode | None


def make_controller(scenario: Scenario, codec: Codec) -> ControllerCycle:
    """The scenario's controller cycle with its tables (UserError when it cannot run them; the
    ``c-ecu`` controller is a whole node: :func:`make_ecu_node`); for the mode identify, the
    identification mode around it (tools.identify.experiment.identification_cycle)."""
    if scenario.mode == IDENTIFY:
        from tools.identify.experiment import identification_cycle  # numpy and the beam model: only here

        return identification_cycle(scenario, codec)
    config = controller_config(scenario)
    if scenario.controller == "design":
        return DesignCycle(codec, config, design_schedule(scenario))
    resolve(scenario)  # an unknown controller kind is named before the tables are built
    calibration = fixed_calibration(scenario)
    try:
        if scenario.controller == "c-ecu":
            raise ValueError("the c-ecu controller is the whole C ECU node, not a cycle behind the Python "
                             "node: make it with tools.core.nodes.make_ecu_node")
        if scenario.controller == "c":
            return FixedCycle(codec, config, calibration, c_twin(calibration))
        return FixedCycle(codec, config, calibration)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None


def c_twin(calibration: Calibration) -> type[CTwinCycle]:
    """The C twin's cycle (made by FixedCycle with its law and observer); UserError when the
    scenario's tables are not the committed ones the C twin is compiled with."""
    from tools.core.c_cycle import CTwinCycle  # gcc and ctypes: only for this controller

    if calibration != DEFAULT_CALIBRATION:
        raise UserError("scenario: the C twin runs the committed tables (firmware_ref/generated/ladder_tables.h), "
                        "and this scenario's tables come from another parameter file; use --tables committed, or "
                        "`ladder tables generate --params FILE` to make them the committed ones")
    return CTwinCycle


def make_ecu_node(scenario: Scenario, codec: Codec | None = None,
                  keep_history: bool = False) -> EcuNode | CEcuNode:
    """The ECU node with the scenario's controller: the Python node around its cycle, or for
    ``c-ecu`` the C ECU node (which keeps no history: UserError when one is asked for)."""
    codec = codec or load_codec()
    if scenario.controller == "c-ecu":
        return c_ecu_node(scenario, codec, keep_history)
    return EcuNode(codec, make_controller(scenario, codec), keep_history=keep_history)


def c_ecu_node(scenario: Scenario, codec: Codec, keep_history: bool = False) -> CEcuNode:
    """The whole C ECU node (tools/core/c_ecu.py) for the scenario's law and observer; UserError
    when it cannot run the scenario (other tables than the committed ones, a design option, a history)."""
    from tools.core.c_ecu import CEcuNode  # gcc and ctypes: only for this controller

    if scenario.mode == IDENTIFY:
        raise UserError("scenario: the C ECU node (firmware_ref/c/ecu) has no identification mode; run --mode "
                        "identify with --controller fixed, c or design (the Python ECU node)")
    c_twin(fixed_calibration(scenario))  # the same committed tables as the C twin's cycle
    if keep_history:
        raise UserError("scenario: the C ECU node keeps no per-cycle history; use --controller fixed or c "
                        "for what needs one")
    try:
        return CEcuNode(controller_config(scenario), codec=codec)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None


def make_plant_node(scenario: Scenario, codec: Codec | None = None) -> PlantNode:
    """The plant node of the scenario: the plant at rest at the start angle, the lever
    profile, the frame timing and faults."""
    codec = codec or load_codec()
    profile, start_angle_deg, _ = resolve(scenario)
    timing = dict(scenario.timing)
    if scenario.jitter_us is not None:
        for name in SENT_MESSAGES:
            timing[name] = TxTiming(timing.get(name, DEFAULT_TIMING[name]).phase_us, scenario.jitter_us)
    plant = make_plant(scenario, start_angle_deg)
    try:
        return PlantNode(plant, profile, codec, timing, scenario.seed, scenario.faults)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None


def bit_timing(scenario: Scenario) -> BitTiming:
    """The lock-step bus model's bit timing: the scenario's, else 500 kbit/s with exact stuffing."""
    return scenario.bit_timing or BitTiming()


#: an error frame on the lock-step bus: a frame whose id carries the receive key's error flag
#: (can_io.mailbox.receive_key), no data; it arbitrates after every data frame and occupies the
#: bus as long as a frame without data (about 0.1 ms at 500 kbit/s)
ERROR_FRAME = Frame(ERROR_FLAG, b"")


def error_frames(scenario: Scenario) -> tuple[tuple[int, Frame], ...]:
    """The scenario's error frames (``error_frames_per_s``): a Poisson process of that mean rate
    (1/s) over the run, whole microseconds, from its own random stream seeded by the scenario's
    seed (the same seed, the same frames)."""
    rate = scenario.error_frames_per_s
    if rate <= 0.0:
        return ()
    stream = random.Random(f"ladder-error-frames:{scenario.seed}")
    end, t_s = end_us(scenario), 0.0
    frames: list[tuple[int, Frame]] = []
    while True:
        t_s += stream.expovariate(rate)
        t_us = int(t_s * 1e6)
        if t_us >= end:
            return tuple(frames)
        frames.append((t_us, ERROR_FRAME))


def _nodes(scenario: Scenario, plant: PlantNode, ecu: Node) -> list[Node]:
    nodes: list[Node] = [plant, ecu]
    injected = scenario.injected + error_frames(scenario)
    if injected:
        nodes.append(ScriptedFrames(injected))
    return nodes


def run_hil(scenario: Scenario, buses: tuple[can.BusABC, can.BusABC] | None = None,
            on_delivery: Callable[[int, Frame], None] | None = None,
            progress: Callable[[int], None] | None = None, keep_history: bool = False,
            stop: threading.Event | None = None) -> HilResult:
    """Plant and ECU in lock-step in this process: in memory, or over ``buses``
    (the plant's side, the ECU's side; injected frames come from the plant's side);
    ``stop`` ends it early (``run_lockstep``)."""
    codec = load_codec()
    plant = make_plant_node(scenario, codec)
    ecu = make_ecu_node(scenario, codec, keep_history)
    nodes = _nodes(scenario, plant, EcuAtCycles(ecu, output_delay_us=scenario.ecu_output_delay_us))
    transport = None if buses is None else BusTransport(buses, [0, 1, 0][:len(nodes)])
    stats = run_lockstep(nodes, end_us(scenario), bit_timing(scenario), transport, on_delivery, progress, stop)
    return HilResult(plant.trajectory(), stats, plant, ecu)


def run_plant_lockstep(scenario: Scenario, bus: can.BusABC, connect_timeout_s: float = 30.0,
                       on_delivery: Callable[[int, Frame], None] | None = None,
                       progress: Callable[[int], None] | None = None,
                       stop: threading.Event | None = None) -> HilResult:
    """The plant (time master) against an ECU served in another process on ``bus``;
    ``stop`` ends it early, and the ECU process with it (END)."""
    codec = load_codec()
    plant = make_plant_node(scenario, codec)
    remote = RemoteEcu(bus, codec, output_delay_us=scenario.ecu_output_delay_us)
    remote.connect(connect_timeout_s)
    try:
        stats = run_lockstep(_nodes(scenario, plant, remote), end_us(scenario), bit_timing(scenario), None,
                             on_delivery, progress, stop)
    finally:
        remote.close()
    return HilResult(plant.trajectory(), stats, plant, None)
