"""The closed loop without a bus: plant emulator + a controller, per docs/architecture.md.

Cycle k starts at ``t_k = k * 10 ms``: every sensor is sampled at t_k, the controller
computes u_k, the plant keeps the previous command for ``latency_us`` (default 1 ms)
and then holds u_k until the next command. :func:`run_loop` is that loop over a
:class:`LoopController` (one cycle: lever and readings in, valve command out); the
design controller (:class:`DesignLoop`, :func:`simulate`) and the fixed-point cycle
(:class:`FixedLoop`, :func:`simulate_fixed`) implement it. Both return numpy arrays
with one entry per cycle (truth and controller signals at t_k, SI units).

``ladder bench loop`` (tools/bench/loop.py) prints its speed.
"""
from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from firmware_ref.design.controller import ControlOutput, DesignController, Measurements
from firmware_ref.fixed import cycle
from firmware_ref.fixed.cycle import Inputs, Outputs, State
from firmware_ref.fixed.qformats import fraction
from plant_emulator.lever import LeverState
from plant_emulator.sensors import SensorReadings, sample
from tools.core.scenario import (
    TS_US, Scenario, controller_config, design_schedule, fixed_calibration, make_plant, resolve,
)
from tools.errors import UserError

LAWS = {"off": cycle.LAW_OFF, "feedforward": cycle.LAW_FEEDFORWARD, "full": cycle.LAW_FULL}
OBSERVERS = {"mimo": cycle.OBSERVER_MIMO, "paper": cycle.OBSERVER_PAPER}

_RAD_PER_MDEG = math.pi / 180_000.0


@dataclass(frozen=True, eq=False)
class RunResult:
    """Per-cycle arrays (length n) of one run; SI units (rad, m, s).

    t (s), lever, deadman, angle (encoder, rad), phi, dphi (truth), v (tip
    deflection), v_modes (n x modes), z_ref (n x 4), nu, reference_at_rest, u,
    u_ff, u_fb, v0_hat, v1_hat, offset_hat, strain_deflection (the strain gauge in
    deflection units, as the controller converts it), gyro (rad/s). Scalars: the
    plant's modal frequencies at the start (freq_hz), end_stop_hits, scenario.
    """

    scenario: Scenario
    freq_hz: np.ndarray
    end_stop_hits: int
    t: np.ndarray
    lever: np.ndarray
    deadman: np.ndarray
    angle: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    v: np.ndarray
    v_modes: np.ndarray
    z_ref: np.ndarray
    nu: np.ndarray
    reference_at_rest: np.ndarray
    u: np.ndarray
    u_ff: np.ndarray
    u_fb: np.ndarray
    v0_hat: np.ndarray
    v1_hat: np.ndarray
    offset_hat: np.ndarray
    strain_deflection: np.ndarray
    gyro: np.ndarray

    @property
    def period0_s(self) -> float:
        """T0 = 1/f0 of the simulated plant at the run's length and cage mass."""
        return 1.0 / float(self.freq_hz[0])


@dataclass(frozen=True, eq=False)
class FixedRunResult(RunResult):
    """A RunResult plus per-cycle raw status of the fixed-point cycle: valve (Q15 word),
    mode, causes, fault_code, saturated (0/1) and the cumulative saturation and
    division-by-zero counts."""

    valve: np.ndarray
    mode: np.ndarray
    causes: np.ndarray
    fault_code: np.ndarray
    saturated: np.ndarray
    saturations: np.ndarray
    div_by_zero: np.ndarray


class LoopController(Protocol):
    """The controller contract of the loop: one cycle, and the result of the run."""

    def step(self, k: int, lever: LeverState, readings: SensorReadings) -> float:
        """Cycle k: the valve command (-1..1) from the lever and the sampled sensors."""

    def result(self, truth: dict[str, Any]) -> RunResult:
        """The run's result from the truth columns (RunResult's plant-side fields)."""


def run_loop(scenario: Scenario, controller: LoopController) -> RunResult:
    """Run ``scenario`` with ``controller``; raises UserError for an invalid scenario."""
    profile, start_angle_deg, cycles = resolve(scenario)
    plant = make_plant(scenario, start_angle_deg)
    freq_hz = plant.modes.freq_hz.copy()
    latency, rest = scenario.latency_us, TS_US - scenario.latency_us
    rows: list[tuple] = []  # one tuple per cycle, columns built at the end
    # prebound: this loop runs 100 times a simulated second
    append, lever_at, step, advance, set_command = rows.append, profile.at, controller.step, plant.advance, \
        plant.set_command
    for k in range(cycles):
        lever = lever_at(k * TS_US)
        readings = sample(plant)
        u = step(k, lever, readings)
        append((lever.position, lever.deadman, readings.angle_rad, readings.gyro_rad_s, plant.state_list))
        advance(latency)
        set_command(u)
        advance(rest)
    lever_position, deadman, angle, gyro, state = (np.array(column) for column in zip(*rows))
    n_modes = plant.n_modes
    return controller.result(dict(
        scenario=scenario, freq_hz=freq_hz, end_stop_hits=plant.end_stop_hits,
        t=np.arange(cycles) * (TS_US * 1e-6), lever=lever_position, deadman=deadman, angle=angle,
        phi=state[:, 0], dphi=state[:, 1], v=state[:, 2:2 + n_modes].sum(axis=1), v_modes=state[:, 2:2 + n_modes],
        gyro=gyro))


class DesignLoop:
    """The float design controller (firmware_ref.design) with the scenario's tables;
    ``state_machine``: gated by the firmware's mode logic (firmware_ref/design/modes.py)."""

    def __init__(self, scenario: Scenario, state_machine: bool = False) -> None:
        try:
            self._controller = DesignController(controller_config(scenario, state_machine), design_schedule(scenario))
        except ValueError as error:
            raise UserError(f"scenario: {error}") from None
        self._outputs: list[ControlOutput] = []

    def step(self, k: int, lever: LeverState, readings: SensorReadings) -> float:
        out = self._controller.step(Measurements(
            lever.position, lever.deadman, readings.angle_rad, readings.strain_microstrain,
            readings.gyro_rad_s, readings.length_m, readings.payload_kg,
        ))
        self._outputs.append(out)
        return out.u

    def result(self, truth: dict[str, Any]) -> RunResult:
        columns: dict[str, Any] = {name: np.array(column)
                                   for name, column in zip(ControlOutput._fields, zip(*self._outputs))}
        return RunResult(**truth, **{name: columns[name] for name in _DESIGN_SIGNALS})


#: a NamedTuple from a tuple in field order (without its Python __new__), and the sensor words of
#: ``SensorReadings.raw`` in Inputs' order
_new_tuple = tuple.__new__
_sensor_words = operator.itemgetter("angle", "strain", "gyro", "length", "load")

_DESIGN_SIGNALS = ("z_ref", "nu", "reference_at_rest", "u", "u_ff", "u_fb", "v0_hat", "v1_hat", "offset_hat",
                   "strain_deflection")


class FixedLoop:
    """The fixed-point cycle (firmware_ref.fixed) on the raw bus integers; freshness flags
    all set. ``tamper(k, inputs)`` may replace cycle k's inputs (fault injection);
    ``observe(state, outputs)`` is called after every cycle. ``implementation``: another
    implementation of the cycle made with the law and observer codes that keeps its own state
    (the C twin, ``tools.core.nodes.c_twin``), run instead of ``firmware_ref.fixed.cycle.step``."""

    def __init__(self, scenario: Scenario, tamper: Callable[[int, Inputs], Inputs] | None = None,
                 observe: Callable[[State, Outputs], None] | None = None,
                 implementation: Callable[[int, int], Callable[[Inputs], Outputs]] | None = None) -> None:
        if scenario.fixed_k3 is not None:
            raise UserError("scenario: fixed_k3 is a design-controller study option; the fixed-point cycle uses the "
                            "scheduled gain (leave fixed_k3 unset)")
        controller_config(scenario)  # a control law (UserError for the ECU node's mode identify)
        self._state = cycle.initial_state(LAWS[scenario.mode], OBSERVERS[scenario.observer],
                                          fixed_calibration(scenario))
        self._tamper, self._observe = tamper, observe
        if implementation is not None and observe is not None:
            raise ValueError("observe needs the Python cycle's state; another implementation keeps its own")
        self._implementation = None if implementation is None else implementation(LAWS[scenario.mode],
                                                                                  OBSERVERS[scenario.observer])
        self._valve_lsb = 2.0 ** -fraction("valve")
        self._outputs: list[Outputs] = []
        self._append = self._outputs.append

    def step(self, k: int, lever: LeverState, readings: SensorReadings) -> float:
        # the raw words of the lever and the sensors (saturated to RAW_RANGES, the inputs' words): no
        # make_inputs check to fail; every frame fresh
        inputs = _new_tuple(Inputs, (lever.raw_position, 1 if lever.deadman else 0, *_sensor_words(readings.raw),
                               1, 1, 1, 1, 1))
        if self._tamper is not None:
            inputs = self._tamper(k, inputs)
        if self._implementation is None:
            self._state, out = cycle.step(self._state, inputs)
        else:
            out = self._implementation(inputs)
        if self._observe is not None:
            self._observe(self._state, out)
        self._append(out)
        return out.valve * self._valve_lsb

    def result(self, truth: dict[str, Any]) -> FixedRunResult:
        columns = {name: np.array(values) for name, values in zip(Outputs._fields, zip(*self._outputs))}

        def physical(name: str, per_unit: float = 1.0) -> np.ndarray:
            return columns[name] * (per_unit * 2.0 ** -fraction(name))

        return FixedRunResult(
            **truth,
            z_ref=np.column_stack([physical(name, _RAD_PER_MDEG) for name in ("z1_ref", "z2_ref", "z3_ref", "z4_ref")]),
            nu=physical("nu_ref", _RAD_PER_MDEG), reference_at_rest=columns["reference_at_rest"] == 1,
            u=physical("valve"), u_ff=physical("u_ff"), u_fb=physical("u_fb"),
            v0_hat=physical("v0_hat"), v1_hat=physical("v1_hat"), offset_hat=physical("offset_hat"),
            strain_deflection=physical("strain_deflection"),
            valve=columns["valve"], mode=columns["mode"], causes=columns["causes"], fault_code=columns["fault_code"],
            saturated=columns["saturated"], saturations=columns["saturations"], div_by_zero=columns["div_by_zero"],
        )


def simulate(scenario: Scenario, state_machine: bool = False) -> RunResult:
    """Run ``scenario`` with the design controller (``state_machine``: gated by the
    firmware's mode logic, as the fixed-point cycle is); UserError for an invalid scenario."""
    resolve(scenario)  # the scenario's own mistakes first, then the controller's
    return run_loop(scenario, DesignLoop(scenario, state_machine))


def simulate_fixed(scenario: Scenario, tamper: Callable[[int, Inputs], Inputs] | None = None,
                   observe: Callable[[State, Outputs], None] | None = None,
                   implementation: Callable[[int, int], Callable[[Inputs], Outputs]] | None = None) -> FixedRunResult:
    """Run ``scenario`` with the fixed-point cycle in place of the design controller
    (``tamper``, ``observe``, ``implementation``: :class:`FixedLoop`); UserError for an invalid scenario."""
    resolve(scenario)
    result = run_loop(scenario, FixedLoop(scenario, tamper, observe, implementation))
    assert isinstance(result, FixedRunResult)
    return result


def simulate_c(scenario: Scenario) -> FixedRunResult:
    """Run ``scenario`` with the C twin's cycle (tools/core/c_cycle.py, built on first use) in place
    of the Python fixed-point cycle: bit-identical results; the committed tables only (UserError
    otherwise)."""
    from tools.core.nodes import c_twin  # gcc and ctypes: only for this controller

    return simulate_fixed(scenario, implementation=c_twin(fixed_calibration(scenario)))


#: the loop without a bus of each controller (tools.core.LOOP_CONTROLLERS): ``ladder run --controller``,
#: a campaign's ``controller`` axis
SIMULATORS: Mapping[str, Callable[[Scenario], RunResult]] = {"design": simulate, "fixed": simulate_fixed,
                                                             "c": simulate_c}
