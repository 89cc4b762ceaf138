"""The one closed-loop scenario and what it stands for: the plant, the lever, the controller and its tables, the bus.

Every run is described by a :class:`Scenario`: the loop without a bus
(``tools.core.loop``), the lock-step and real-time runs over CAN (``tools.core.nodes``),
``ladder run``, ``ladder hil|ecu|plant`` and the scenario files. The bus fields (frame
timing, faults, injected frames, the ECU's output delay, the bit timing) matter only on a
bus; ``latency_us`` only without one.

``--params FILE`` means one thing everywhere: the plant of FILE and, unless the scenario
says ``tables = "committed"`` or names another file, the controller's tables generated from
FILE. ``tables = FILE`` generates the tables from that parameter file whatever the plant's
(the true ladder against the tables of its identified file: docs/identify.md). Without a
parameter file both are the committed ones. Generated tables are cached in the process by
their parameter file's sha256 (a generation takes about 2 s). The study factors (stiffness, mass, damping,
noise) change the plant only (``plant_emulator.params.scaled_params``), and so do the
sensors' calibration errors and faults (``plant_emulator.sensor_faults``); the tables stay
nominal.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from can_io.defaults import DEFAULT_ECU_OUTPUT_DELAY_US
from can_io.files import sha256_of
from firmware_ref.design.choices import ECU_MODES, IDENTIFY, OBSERVER_VARIANTS, EcuMode, ObserverVariant
from firmware_ref.design.controller import ControllerConfig
from firmware_ref.design.schedule import Schedule, load_default
from firmware_ref.fixed.calibration import DEFAULT as DEFAULT_CALIBRATION
from firmware_ref.fixed.calibration import Calibration
from firmware_ref.period import TS_US
from plant_emulator.config import ConfigError, file_problem
from plant_emulator.lever import LeverProfile, named_profile
from plant_emulator.params import PlantParams, load_params, scaled_params
from plant_emulator.plant import Disturbance, Plant
from plant_emulator.sensor_faults import SensorFault, perturbation
from tools.core import CONTROLLER_KINDS, MAX_DURATION_S, TABLES, ControllerKind, Tables
from tools.errors import UserError

if TYPE_CHECKING:  # the bus fields' types: the loop without a bus imports no bus
    from can_io.nodes.frames import BitTiming, Frame
    from can_io.nodes.plant import FrameFault, TxTiming

#: the allowed range of each study factor and sensor gain of a scenario
FACTOR_RANGES: Mapping[str, tuple[float, float]] = {
    "stiffness_factor": (0.5, 2.0), "mass_factor": (0.5, 2.0), "damping_factor": (0.1, 5.0),
    "noise_factor": (0.0, 100.0), "strain_scale": (0.5, 2.0), "gyro_scale": (0.5, 2.0)}
#: the largest constant gyro bias a scenario may add (rad/s; the raw range is +-32.8 deg/s)
MAX_GYRO_BIAS_RAD_S = 0.1
#: the highest mean rate of error frames on a bus (1/s; one takes about 0.1 ms at 500 kbit/s: 10 % of the bus)
MAX_ERROR_FRAMES_PER_S = 1000.0


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run.

    The plant: length_m, payload_kg, params_path (plant parameter file; None: the
    default), stiffness_factor (multiplies EI and the base spring) and mass_factor (the
    ladder mass and the tip mass, cage + payload; the load cell still reads the nominal
    payload): frequencies scale by sqrt(stiffness/mass), the mode shapes (and so the
    sensors' sensitivities) stay; damping_factor (every modal damping ratio), noise_factor
    (the sensors' white noise); seed (sensor noise, frame jitter); disturbances.
    The sensors' errors: strain_scale and gyro_scale (gain, 1: none), gyro_bias_rad_s (a
    constant bias, rad/s, on top of the random one), sensor_faults (stuck, drift, bias step,
    noise burst: plant_emulator.sensor_faults).
    The operator: lever, a LeverProfile or the name of one
    (plant_emulator.lever.NAMED_PROFILES); start_angle_deg / duration_s: None takes the
    profile's suggestion (or 60 deg) and its duration.
    The controller: controller (``fixed``: the firmware cycle, ``design``: the float
    design controller), mode, observer, fixed_k3 (a design study option); tables:
    ``params`` (generated from params_path; the committed ones without it),
    ``committed``, or a parameter file's Path (generated from it, the plant's file apart).
    Without a bus: latency_us, t_k to the valve's new command (us).
    On a bus: timing (message -> TxTiming; defaults can_io.nodes.plant.DEFAULT_TIMING),
    jitter_us (replaces every sensor message's jitter), faults (frame faults of the
    sensor nodes), injected ((time us, frame) from a third node), error_frames_per_s (error
    frames from a third node, a Poisson process of that mean rate, 1/s, seeded by seed:
    tools.core.nodes.error_frames), ecu_output_delay_us
    (latch to hand-over of the ECU's frames), bit_timing (the lock-step bus model; None:
    500 kbit/s, exact stuffing).
    """

    length_m: float = 53.2
    payload_kg: float = 300.0
    lever: LeverProfile | str = "paper_raise_65_71"
    controller: ControllerKind = "fixed"
    mode: EcuMode = "full"
    observer: ObserverVariant = "mimo"
    seed: int = 0
    disturbances: tuple[Disturbance, ...] = ()
    stiffness_factor: float = 1.0
    mass_factor: float = 1.0
    damping_factor: float = 1.0
    noise_factor: float = 1.0
    strain_scale: float = 1.0
    gyro_scale: float = 1.0
    gyro_bias_rad_s: float = 0.0
    sensor_faults: tuple[SensorFault, ...] = ()
    duration_s: float | None = None
    start_angle_deg: float | None = None
    fixed_k3: float | None = None
    latency_us: int = 1000
    params_path: Path | None = None
    tables: Tables | Path = "params"
    timing: Mapping[str, TxTiming] = field(default_factory=dict, hash=False)  # hashable, as a cache key
    jitter_us: int | None = None
    faults: tuple[FrameFault, ...] = ()
    injected: tuple[tuple[int, Frame], ...] = ()
    error_frames_per_s: float = 0.0
    ecu_output_delay_us: int = DEFAULT_ECU_OUTPUT_DELAY_US
    bit_timing: BitTiming | None = None

    @property
    def tables_path(self) -> Path | None:
        """The parameter file the controller's tables are generated from: ``tables`` when it is
        a file, params_path when it is ``params``; None: the committed tables."""
        if isinstance(self.tables, Path):
            return self.tables
        return self.params_path if self.tables == "params" else None


def with_changes(scenario: Scenario, **changes: Any) -> Scenario:
    """A copy of ``scenario`` with fields replaced (e.g. the same run uncontrolled)."""
    return dataclasses.replace(scenario, **changes)


def resolve(scenario: Scenario) -> tuple[LeverProfile, float, int]:
    """Check the scenario; return (lever profile, start angle in deg, cycle count).
    UserError naming the setting and what is allowed."""
    def fail(message: str) -> None:
        raise UserError(f"scenario: {message}")

    if scenario.controller not in CONTROLLER_KINDS:
        fail(f"controller {scenario.controller!r} is unknown; use one of {', '.join(CONTROLLER_KINDS)}")
    if scenario.mode not in ECU_MODES:
        fail(f"mode {scenario.mode!r} is unknown; use one of {', '.join(ECU_MODES)}")
    if scenario.observer not in OBSERVER_VARIANTS:
        fail(f"observer {scenario.observer!r} is unknown; use one of {', '.join(OBSERVER_VARIANTS)}")
    if isinstance(scenario.tables, Path):
        problem = file_problem(scenario.tables)
        if problem is not None:
            fail(f"tables = {str(scenario.tables)!r}: {problem}; give a plant parameter file (TOML) or one of "
                 f"{', '.join(TABLES)}")
    elif scenario.tables not in TABLES:
        fail(f"tables {scenario.tables!r} is unknown; use one of {', '.join(TABLES)} or a parameter file")
    if not (isinstance(scenario.latency_us, int) and 0 <= scenario.latency_us < TS_US):
        fail(f"latency_us = {scenario.latency_us!r} must be an integer in [0, {TS_US}) microseconds")
    for name, (low, high) in FACTOR_RANGES.items():
        factor = getattr(scenario, name)
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and low <= factor <= high):
            fail(f"{name} = {factor!r} must be a number in [{low:g}, {high:g}]")
    if not (isinstance(scenario.gyro_bias_rad_s, (int, float)) and abs(scenario.gyro_bias_rad_s) <= MAX_GYRO_BIAS_RAD_S):
        fail(f"gyro_bias_rad_s = {scenario.gyro_bias_rad_s!r} must be a number in "
             f"[-{MAX_GYRO_BIAS_RAD_S:g}, {MAX_GYRO_BIAS_RAD_S:g}] rad/s")
    rate = scenario.error_frames_per_s
    if not (isinstance(rate, (int, float)) and 0.0 <= rate <= MAX_ERROR_FRAMES_PER_S):
        fail(f"error_frames_per_s = {rate!r} must be a number in [0, {MAX_ERROR_FRAMES_PER_S:g}] per s")
    try:
        profile = named_profile(scenario.lever) if isinstance(scenario.lever, str) else scenario.lever
    except ValueError as error:
        fail(str(error))
    duration_s = scenario.duration_s if scenario.duration_s is not None else profile.duration_us * 1e-6
    if not (math.isfinite(duration_s) and 0.0 < duration_s <= MAX_DURATION_S):
        fail(f"duration_s = {duration_s!r} must be in (0, {MAX_DURATION_S:g}] s")
    start = scenario.start_angle_deg
    if start is None:
        start = profile.start_angle_deg if profile.start_angle_deg is not None else 60.0
    return profile, float(start), max(1, math.floor(duration_s * 1e6 / TS_US + 0.5))


def plant_params(scenario: Scenario) -> PlantParams:
    """The plant's parameters: the scenario's file with its study factors."""
    return _params(scenario.params_path, scenario.stiffness_factor, scenario.mass_factor, scenario.payload_kg,
                   scenario.damping_factor, scenario.noise_factor)


def model_params(scenario: Scenario) -> PlantParams:
    """The parameters the controller's tables come from (without the study factors): the
    file they are generated from, else the default file."""
    path = scenario.tables_path
    return _params(None) if path is None else _generated(path).params


def _params(path: Path | None, stiffness_factor: float = 1.0, mass_factor: float = 1.0,
            payload_kg: float = 0.0, damping_factor: float = 1.0, noise_factor: float = 1.0) -> PlantParams:
    try:
        return scaled_params(path, stiffness_factor, mass_factor, payload_kg, damping_factor, noise_factor)
    except ConfigError as error:
        raise UserError(str(error)) from None


def make_plant(scenario: Scenario, start_angle_deg: float) -> Plant:
    """The plant at rest at ``start_angle_deg`` with the scenario's disturbances scheduled and
    its sensors' errors and faults."""
    params = plant_params(scenario)
    try:
        plant = Plant(params, scenario.length_m, scenario.payload_kg, start_angle_deg, seed=scenario.seed)
        for disturbance in scenario.disturbances:
            plant.apply_disturbance(disturbance)
        plant.sensor_state.perturb = perturbation(
            params, {"strain": scenario.strain_scale, "gyro": scenario.gyro_scale},
            {"gyro": math.degrees(scenario.gyro_bias_rad_s)}, scenario.sensor_faults, scenario.seed)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None
    return plant


def design_schedule(scenario: Scenario) -> Schedule:
    """The design controller's tables: generated in memory from the tables' parameter file, or the committed ones."""
    path = scenario.tables_path
    return load_default() if path is None else _generated(path).schedule


def fixed_calibration(scenario: Scenario) -> Calibration:
    """The fixed-point cycle's calibration: quantized in memory from the design tables of the
    tables' parameter file (as `ladder tables generate --params` would write them), or the committed one."""
    path = scenario.tables_path
    return DEFAULT_CALIBRATION if path is None else _generated(path).calibration(path)


class _Generated:
    """The tables of one parameter file's content: its parameters, its design tables and their
    Schedule, the fixed-point calibration quantized from them on first use."""

    def __init__(self, path: Path) -> None:
        from tools.tables import design  # the tables pipeline's in-memory generation

        try:
            self.params = load_params(path)  # not scaled_params: its cache is by path, this one by content
        except ConfigError as error:
            raise UserError(str(error)) from None
        self.design = design.build(self.params, path.name)
        self.schedule = Schedule(self.design)
        self._calibration: Calibration | None = None

    def calibration(self, path: Path) -> Calibration:
        """The fixed-point calibration (``path``: the file's name in an error); UserError when
        the tables leave the Q formats' ranges."""
        if self._calibration is None:
            from tools.tables import fixed

            try:
                self._calibration = Calibration.from_tables(fixed.build(self.design, path.name))
            except ValueError as error:  # a plant whose tables leave the Q formats' ranges
                raise UserError(f"tables from {path}: {error}") from None
        return self._calibration


#: the generated tables of each parameter file's content, by its sha256 (one process)
_GENERATED: dict[str, _Generated] = {}


def _generated(path: Path) -> _Generated:
    """The tables of the parameter file at ``path``, generated once per content (sha256)."""
    try:
        digest = sha256_of(path)
    except OSError as error:
        raise UserError(f"tables: cannot read the parameter file {path} ({error.strerror or error}); check the path") from None
    if digest not in _GENERATED:
        _GENERATED[digest] = _Generated(path)
    return _GENERATED[digest]


def end_us(scenario: Scenario) -> int:
    """The simulated end of the run (us): a whole number of 10 ms cycles."""
    return resolve(scenario)[2] * TS_US


def controller_config(scenario: Scenario, state_machine: bool = False) -> ControllerConfig:
    """The design controller's configuration (mode, observer, fixed_k3; ``state_machine``: gated by
    the firmware's mode logic); UserError when it is not one (the mode identify is the ECU node's)."""
    if scenario.mode == IDENTIFY:
        raise UserError("scenario: the mode identify is the ECU node's identification mode (`ladder hil|ecu "
                        "--mode identify`), not a control law this run can use; give off, feedforward or full")
    try:
        return ControllerConfig(scenario.mode, scenario.observer, scenario.fixed_k3, state_machine)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None
