"""Closed-loop runs over the CAN layer: a scenario, its nodes, and a lock-step run.

:class:`HilScenario` describes one run (ladder, payload, lever profile, seed,
duration, controller, frame timing, injected faults). :func:`make_plant_node` and
:func:`make_ecu_node` build the two nodes from it; :func:`run_hil` runs both in one
process, in memory (``buses=None``) or over a python-can bus, and
:func:`run_plant_lockstep` runs the plant against an ECU in another process
(``can_io.nodes.sync``). All of them give the same trajectory to the bit for the same
scenario.
"""
from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import can

from can_io.codec import Codec, load_codec
from can_io.errors import CanIoError
from can_io.nodes.controller import ControllerCycle, DesignCycle, FixedCycle, default_cycle
from can_io.nodes.ecu import EcuNode
from can_io.nodes.frames import BitTiming, Frame
from can_io.nodes.lockstep import (
    DEFAULT_ECU_OUTPUT_DELAY_US, BusStats, BusTransport, EcuAtCycles, Node, ScriptedFrames, run_lockstep,
)
from can_io.nodes.plant import (
    DEFAULT_TIMING, SENT_MESSAGES, FrameFault, PlantNode, PlantTrajectory, TxTiming,
)
from can_io.nodes.sync import RemoteEcu
from firmware_ref.design.choices import Mode, ObserverVariant
from firmware_ref.design.controller import ControllerConfig
from firmware_ref.design.schedule import Schedule
from firmware_ref.period import TS_US
from plant_emulator.config import ConfigError
from plant_emulator.lever import LeverProfile, named_profile
from plant_emulator.params import scaled_params
from plant_emulator.plant import Disturbance, Plant

ControllerKind = Literal["default", "fixed", "design"]
CONTROLLER_KINDS: tuple[ControllerKind, ...] = ("default", "fixed", "design")
MAX_DURATION_S = 24 * 3600.0


class ScenarioError(CanIoError, ValueError):
    """A scenario that cannot be run; the message names the setting and what is allowed."""


@dataclass(frozen=True)
class HilScenario:
    """One closed-loop run over the CAN layer.

    lever: a LeverProfile or a named profile; start_angle_deg / duration_s: None takes
    the profile's (or 60 deg). controller: ``default`` (the fixed-point cycle), ``fixed``
    or ``design``; mode/observer/fixed_k3
    configure it. timing: per message :class:`TxTiming` (defaults in
    ``can_io.nodes.plant.DEFAULT_TIMING``); jitter_us, when given, replaces every
    message's jitter. faults / injected: frame faults of the sensor nodes and extra
    frames (time us, frame) from a third node. ecu_output_delay_us: latch to hand-over
    of the ECU's frames. stiffness_factor and mass_factor: the plant's study factors
    (``plant_emulator.params.scaled_params``, as in ``tools.core.scenario``);
    params_path: plant parameter file (None: the default). design_schedule: the design
    controller's tables (None: the committed ones; ``tools`` generates them from a
    parameter file); the fixed-point cycle runs the tables compiled into it.
    """

    length_m: float = 53.2
    payload_kg: float = 300.0
    lever: LeverProfile | str = "paper_raise_65_71"
    start_angle_deg: float | None = None
    duration_s: float | None = None
    seed: int = 0
    controller: ControllerKind = "default"
    mode: Mode = "full"
    observer: ObserverVariant = "mimo"
    fixed_k3: float | None = None
    timing: Mapping[str, TxTiming] = field(default_factory=dict)
    jitter_us: int | None = None
    faults: tuple[FrameFault, ...] = ()
    injected: tuple[tuple[int, Frame], ...] = ()
    disturbances: tuple[Disturbance, ...] = ()
    ecu_output_delay_us: int = DEFAULT_ECU_OUTPUT_DELAY_US
    bit_timing: BitTiming = BitTiming()
    stiffness_factor: float = 1.0
    mass_factor: float = 1.0
    params_path: Path | None = None
    design_schedule: Schedule | None = None

    def profile(self) -> LeverProfile:
        if isinstance(self.lever, LeverProfile):
            return self.lever
        try:
            return named_profile(self.lever)
        except ValueError as error:
            raise ScenarioError(f"scenario: {error}") from None

    def end_us(self) -> int:
        """Simulated end of the run (us), a whole number of ECU cycles."""
        duration = self.duration_s if self.duration_s is not None else self.profile().duration_us * 1e-6
        if not (math.isfinite(duration) and 0 < duration <= MAX_DURATION_S):
            raise ScenarioError(f"scenario: duration {duration!r} s must be in (0, {MAX_DURATION_S:g}] s")
        return max(1, math.floor(duration * 1e6 / TS_US + 0.5)) * TS_US

    def controller_config(self) -> ControllerConfig:
        try:
            return ControllerConfig(self.mode, self.observer, self.fixed_k3)
        except ValueError as error:
            raise ScenarioError(f"scenario: {error}") from None


@dataclass(frozen=True, eq=False)
class HilResult:
    """A run's truth (``trajectory``), the bus statistics, and the nodes (for their counters)."""

    trajectory: PlantTrajectory
    bus: BusStats
    plant: PlantNode
    ecu: EcuNode | None


def make_controller(kind: ControllerKind, codec: Codec, config: ControllerConfig,
                    design_schedule: Schedule | None = None) -> ControllerCycle:
    """The controller cycle of ``kind`` (``default``: the fixed-point cycle);
    ``design_schedule``: the design controller's tables (None: the committed ones)."""
    if kind == "design":
        return DesignCycle(codec, config, design_schedule)
    if design_schedule is not None and kind in CONTROLLER_KINDS:
        raise ScenarioError(f"controller {kind!r}: the fixed-point cycle runs the tables compiled into it; "
                            "other tables need the design controller (controller 'design')")
    if kind == "default":
        return default_cycle(codec, config)
    if kind == "fixed":
        return FixedCycle(codec, config)
    raise ScenarioError(f"controller {kind!r} is unknown; use one of {', '.join(CONTROLLER_KINDS)}")


def make_ecu_node(scenario: HilScenario, codec: Codec | None = None, keep_history: bool = False) -> EcuNode:
    """The ECU node with the scenario's controller."""
    codec = codec or load_codec()
    return EcuNode(codec, make_controller(scenario.controller, codec, scenario.controller_config(),
                                          scenario.design_schedule),
                   keep_history=keep_history)


def make_plant_node(scenario: HilScenario, codec: Codec | None = None) -> PlantNode:
    """The plant node of the scenario: plant at rest at the start angle, the lever
    profile, the frame timing and faults."""
    codec = codec or load_codec()
    profile = scenario.profile()
    start = scenario.start_angle_deg
    if start is None:
        start = profile.start_angle_deg if profile.start_angle_deg is not None else 60.0
    timing = dict(scenario.timing)
    if scenario.jitter_us is not None:
        for name in SENT_MESSAGES:
            timing[name] = TxTiming(timing.get(name, DEFAULT_TIMING[name]).phase_us, scenario.jitter_us)
    try:
        params = scaled_params(scenario.params_path, scenario.stiffness_factor, scenario.mass_factor,
                               scenario.payload_kg)
        plant = Plant(params, scenario.length_m, scenario.payload_kg, float(start), seed=scenario.seed)
        for disturbance in scenario.disturbances:
            plant.apply_disturbance(disturbance)
        return PlantNode(plant, profile, codec, timing, scenario.seed, scenario.faults)
    except ConfigError:
        raise
    except ValueError as error:
        raise ScenarioError(f"scenario: {error}") from None


def _nodes(scenario: HilScenario, plant: PlantNode, ecu: Node) -> list[Node]:
    nodes: list[Node] = [plant, ecu]
    if scenario.injected:
        nodes.append(ScriptedFrames(scenario.injected))
    return nodes


def run_hil(scenario: HilScenario, buses: tuple[can.BusABC, can.BusABC] | None = None,
            on_delivery: Callable[[int, Frame], None] | None = None,
            progress: Callable[[int], None] | None = None, keep_history: bool = False,
            stop: threading.Event | None = None) -> HilResult:
    """Plant and ECU in lock-step in this process: in memory, or over ``buses``
    (the plant's side, the ECU's side; injected frames come from the plant's side);
    ``stop`` ends it early (``run_lockstep``)."""
    codec = load_codec()
    end_us = scenario.end_us()
    plant = make_plant_node(scenario, codec)
    ecu = make_ecu_node(scenario, codec, keep_history)
    nodes = _nodes(scenario, plant, EcuAtCycles(ecu, output_delay_us=scenario.ecu_output_delay_us))
    transport = None if buses is None else BusTransport(buses, [0, 1, 0][:len(nodes)])
    stats = run_lockstep(nodes, end_us, scenario.bit_timing, transport, on_delivery, progress, stop)
    return HilResult(plant.trajectory(), stats, plant, ecu)


def run_plant_lockstep(scenario: HilScenario, bus: can.BusABC, connect_timeout_s: float = 30.0,
                       on_delivery: Callable[[int, Frame], None] | None = None,
                       progress: Callable[[int], None] | None = None,
                       stop: threading.Event | None = None) -> HilResult:
    """The plant (time master) against an ECU served in another process on ``bus``;
    ``stop`` ends it early, and the ECU process with it (END)."""
    codec = load_codec()
    end_us = scenario.end_us()
    plant = make_plant_node(scenario, codec)
    remote = RemoteEcu(bus, codec, output_delay_us=scenario.ecu_output_delay_us)
    remote.connect(connect_timeout_s)
    try:
        stats = run_lockstep(_nodes(scenario, plant, remote), end_us, scenario.bit_timing, None, on_delivery, progress,
                             stop)
    finally:
        remote.close()
    return HilResult(plant.trajectory(), stats, plant, None)
