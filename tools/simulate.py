"""Closed loop without a bus: plant emulator + design controller, per docs/architecture.md.

Cycle k starts at ``t_k = k * 10 ms``: every sensor is sampled at t_k, the controller
computes u_k, the plant keeps the previous command for ``latency_us`` (default 1 ms)
and then holds u_k until the next command. ``simulate(scenario)`` returns numpy
arrays with one entry per cycle (truth and controller signals at t_k).

Run ``python -m tools.simulate`` to print the speed (simulated s per wall s).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_ref.design.controller import MODES, ControlOutput, ControllerConfig, DesignController, Measurements, Mode
from firmware_ref.design.observer import OBSERVER_VARIANTS, ObserverVariant
from firmware_ref.design.schedule import Schedule, load_default
from plant_emulator.config import ConfigError
from plant_emulator.lever import LeverProfile, named_profile
from plant_emulator.params import PlantParams, load_params
from plant_emulator.plant import Disturbance, Plant
from plant_emulator.sensors import sample
from tools.errors import UserError

TS_US = 10_000


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run.

    lever: a LeverProfile or the name of one (plant_emulator.lever.NAMED_PROFILES);
    start_angle_deg / duration_s: None takes the profile's suggestion (or 60 deg) and
    its duration. stiffness_factor multiplies the plant's EI and base spring;
    mass_factor its ladder mass and tip mass (cage + payload; the load cell still
    reads the nominal payload): frequencies scale by sqrt(stiffness/mass), the mode
    shapes (and so the sensors' sensitivities psi, sigma/stiffness) stay. The
    controller's tables stay nominal. params_path: plant parameter file (None: the
    default; the controller then uses tables generated from the same file).
    """

    length_m: float = 53.2
    payload_kg: float = 300.0
    lever: LeverProfile | str = "paper_raise_65_71"
    mode: Mode = "full"
    observer: ObserverVariant = "mimo"
    seed: int = 0
    disturbances: tuple[Disturbance, ...] = ()
    stiffness_factor: float = 1.0
    mass_factor: float = 1.0
    duration_s: float | None = None
    start_angle_deg: float | None = None
    fixed_k3: float | None = None
    latency_us: int = 1000
    params_path: Path | None = None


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
        """T0 = 1/f0 of the simulated plant at the run's length and cage mass (s)."""
        return 1.0 / float(self.freq_hz[0])


_CONTROLLER_SIGNALS = ("z_ref", "nu", "reference_at_rest", "u", "u_ff", "u_fb", "v0_hat", "v1_hat", "offset_hat",
                       "strain_deflection")


def simulate(scenario: Scenario) -> RunResult:
    """Run ``scenario``; raises UserError for an invalid scenario."""
    profile, start_angle_deg, cycles = _check(scenario)
    params = _plant_params(scenario.params_path, scenario.stiffness_factor, scenario.mass_factor,
                           scenario.payload_kg)
    schedule = _schedule(scenario.params_path)
    try:
        plant = Plant(params, scenario.length_m, scenario.payload_kg, start_angle_deg, seed=scenario.seed)
        for disturbance in scenario.disturbances:
            plant.apply_disturbance(disturbance)
        controller = DesignController(
            ControllerConfig(scenario.mode, scenario.observer, scenario.fixed_k3), schedule)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None
    freq_hz = plant.modes.freq_hz.copy()
    latency, rest = scenario.latency_us, TS_US - scenario.latency_us
    rows: list[tuple] = []  # one tuple per cycle, columns built at the end
    append = rows.append
    for k in range(cycles):
        t_us = k * TS_US
        lever = profile.at(t_us)
        readings = sample(plant)
        out = controller.step(Measurements(
            lever.position, lever.deadman, readings.angle_rad, readings.strain_microstrain,
            readings.gyro_rad_s, readings.length_m, readings.payload_kg,
        ))
        append((lever.position, lever.deadman, readings.angle_rad, readings.gyro_rad_s, plant.state, *out))
        plant.advance(latency)
        plant.set_command(out.u)
        plant.advance(rest)
    lever_position, deadman, angle, gyro, state, *outputs = (np.array(column) for column in zip(*rows))
    n_modes = plant.n_modes
    controller_columns = dict(zip(ControlOutput._fields, outputs))
    return RunResult(
        scenario=scenario, freq_hz=freq_hz, end_stop_hits=plant.end_stop_hits,
        t=np.arange(cycles) * (TS_US * 1e-6), lever=lever_position, deadman=deadman, angle=angle,
        phi=state[:, 0], dphi=state[:, 1], v=state[:, 2:2 + n_modes].sum(axis=1), v_modes=state[:, 2:2 + n_modes],
        gyro=gyro, **{name: controller_columns[name] for name in _CONTROLLER_SIGNALS},
    )


def _check(scenario: Scenario) -> tuple[LeverProfile, float, int]:
    """Validate the scenario; return (lever profile, start angle in deg, cycle count)."""
    def fail(message: str) -> None:
        raise UserError(f"scenario: {message}")

    if scenario.mode not in MODES:
        fail(f"mode {scenario.mode!r} is unknown; use one of {', '.join(MODES)}")
    if scenario.observer not in OBSERVER_VARIANTS:
        fail(f"observer {scenario.observer!r} is unknown; use one of {', '.join(OBSERVER_VARIANTS)}")
    if not (isinstance(scenario.latency_us, int) and 0 <= scenario.latency_us < TS_US):
        fail(f"latency_us = {scenario.latency_us!r} must be an integer in [0, {TS_US}) microseconds")
    for name in ("stiffness_factor", "mass_factor"):
        factor = getattr(scenario, name)
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and 0.5 <= factor <= 2.0):
            fail(f"{name} = {factor!r} must be a number in [0.5, 2]")
    try:
        profile = named_profile(scenario.lever) if isinstance(scenario.lever, str) else scenario.lever
    except ValueError as error:
        fail(str(error))
    duration_s = scenario.duration_s if scenario.duration_s is not None else profile.duration_us * 1e-6
    if not (math.isfinite(duration_s) and 0.0 < duration_s <= 3600.0):
        fail(f"duration_s = {duration_s!r} must be in (0, 3600] s")
    start = scenario.start_angle_deg
    if start is None:
        start = profile.start_angle_deg if profile.start_angle_deg is not None else 60.0
    return profile, float(start), max(1, math.floor(duration_s * 1e6 / TS_US + 0.5))


@functools.lru_cache(maxsize=16)
def _plant_params(path: Path | None, stiffness_factor: float, mass_factor: float = 1.0,
                  payload_kg: float = 0.0) -> PlantParams:
    """The plant's parameters with the scenario's factors (the extra tip mass a
    mass_factor gives the payload is added to the cage)."""
    try:
        nominal = load_params(path)
        beam = nominal.beam
        overrides = {"beam.stiffness_scale": beam.stiffness_scale * stiffness_factor}
        if mass_factor != 1.0:
            overrides["beam.ladder_mass_kg"] = beam.ladder_mass_kg * mass_factor
            overrides["beam.cage_mass_kg"] = beam.cage_mass_kg * mass_factor + payload_kg * (mass_factor - 1.0)
        return load_params(path, overrides)
    except ConfigError as error:
        raise UserError(str(error)) from None


@functools.lru_cache(maxsize=4)
def _schedule(path: Path | None) -> Schedule:
    """The committed tables, or tables generated in memory from another parameter file."""
    if path is None:
        return load_default()
    from tools.tables import design

    return Schedule(design.build(_plant_params(path, 1.0), Path(path).name))


def with_changes(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with fields replaced (e.g. the same run uncontrolled)."""
    return dataclasses.replace(scenario, **changes)


def bench_realtime(repeats: int = 5, scenario: Scenario | None = None) -> float:
    """Print and return the median speed of the closed loop (simulated s per wall s).

    Also prints simulated s per CPU s of this process, which does not count the time
    other processes take the core away (the machine is shared).
    """
    scenario = scenario or Scenario()
    simulated_s = simulate(scenario).t.size * TS_US * 1e-6  # also warms the caches
    wall, cpu = [], []
    for _ in range(repeats):
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        simulate(scenario)
        wall.append(simulated_s / (time.perf_counter() - wall_start))
        cpu.append(simulated_s / max(time.process_time() - cpu_start, 1e-9))
    speed = statistics.median(wall)
    print(f"closed loop (plant + design controller, {scenario.mode}/{scenario.observer}, "
          f"L = {scenario.length_m:g} m, {simulated_s:g} s simulated): {speed:.0f}x real time "
          f"(median of {repeats}; min {min(wall):.0f}x, max {max(wall):.0f}x); "
          f"{statistics.median(cpu):.0f}x per CPU second")
    return speed


if __name__ == "__main__":
    bench_realtime()
