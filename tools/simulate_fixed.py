"""Closed loop without a bus: plant emulator + the fixed-point cycle (firmware_ref.fixed).

Same timing, scenarios and result arrays as tools/simulate.py (docs/architecture.md):
cycle k samples every sensor at t_k as raw bus integers, the cycle computes the valve
word, the plant receives it ``latency_us`` later and holds it. The result is a
:class:`FixedRunResult`, a ``RunResult`` (SI units, so tools/metrics.py applies) with
the cycle's status per cycle added. Freshness flags are all set unless ``tamper``
changes the inputs.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_ref.fixed import cycle
from firmware_ref.fixed.cycle import Inputs, Outputs, State
from firmware_ref.fixed.qformats import fraction
from plant_emulator.plant import Plant
from plant_emulator.sensors import sample
from tools.errors import UserError
from tools.simulate import TS_US, RunResult, Scenario, _check, _plant_params

LAWS = {"off": cycle.LAW_OFF, "feedforward": cycle.LAW_FEEDFORWARD, "full": cycle.LAW_FULL}
OBSERVERS = {"mimo": cycle.OBSERVER_MIMO, "paper": cycle.OBSERVER_PAPER}

_RAD_PER_MDEG = math.pi / 180_000.0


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


def simulate_fixed(scenario: Scenario, tamper: Callable[[int, Inputs], Inputs] | None = None,
                   observe: Callable[[State, Outputs], None] | None = None) -> FixedRunResult:
    """Run ``scenario`` with the fixed-point cycle in place of the design controller.

    ``tamper(k, inputs)`` may replace cycle k's inputs (fault injection); ``observe(state,
    outputs)`` is called after every cycle. Raises UserError for an invalid scenario.
    """
    profile, start_angle_deg, cycles = _check(scenario)
    if scenario.fixed_k3 is not None:
        raise UserError("scenario: fixed_k3 is a design-controller study option; the fixed-point cycle uses the "
                        "scheduled gain (leave fixed_k3 unset)")
    if scenario.params_path is not None:
        raise UserError("scenario: the fixed-point tables are generated from the committed design tables; "
                        "regenerate them (`ladder tables generate --params FILE`) instead of "
                        "setting params_path")
    params = _plant_params(None, scenario.stiffness_factor, scenario.mass_factor, scenario.payload_kg)
    try:
        plant = Plant(params, scenario.length_m, scenario.payload_kg, start_angle_deg, seed=scenario.seed)
        for disturbance in scenario.disturbances:
            plant.apply_disturbance(disturbance)
    except ValueError as error:
        raise UserError(f"scenario: {error}") from None
    state = cycle.initial_state(LAWS[scenario.mode], OBSERVERS[scenario.observer])
    freq_hz = plant.modes.freq_hz.copy()
    latency, rest = scenario.latency_us, TS_US - scenario.latency_us
    valve_lsb = 2.0 ** -fraction("valve")
    rows: list[tuple] = []
    append = rows.append
    for k in range(cycles):
        lever = profile.at(k * TS_US)
        readings = sample(plant)
        raw = readings.raw
        inputs = cycle.make_inputs(lever.raw_position, 1 if lever.deadman else 0, raw["angle"], raw["strain"],
                                   raw["gyro"], raw["length"], raw["load"])
        if tamper is not None:
            inputs = tamper(k, inputs)
        state, out = cycle.step(state, inputs)
        if observe is not None:
            observe(state, out)
        append((lever.position, lever.deadman, readings.angle_rad, readings.gyro_rad_s, plant.state, out))
        plant.advance(latency)
        plant.set_command(out.valve * valve_lsb)
        plant.advance(rest)
    lever_position, deadman, angle, gyro, truth, outputs = zip(*rows)
    truth = np.array(truth)
    columns = {name: np.array(values) for name, values in zip(Outputs._fields, zip(*outputs))}
    n_modes = plant.n_modes

    def physical(name: str, per_unit: float = 1.0) -> np.ndarray:
        return columns[name] * (per_unit * 2.0 ** -fraction(name))

    return FixedRunResult(
        scenario=scenario, freq_hz=freq_hz, end_stop_hits=plant.end_stop_hits,
        t=np.arange(cycles) * (TS_US * 1e-6), lever=np.array(lever_position), deadman=np.array(deadman),
        angle=np.array(angle), phi=truth[:, 0], dphi=truth[:, 1], v=truth[:, 2:2 + n_modes].sum(axis=1),
        v_modes=truth[:, 2:2 + n_modes], gyro=np.array(gyro),
        z_ref=np.column_stack([physical(name, _RAD_PER_MDEG) for name in ("z1_ref", "z2_ref", "z3_ref", "z4_ref")]),
        nu=physical("nu_ref", _RAD_PER_MDEG), reference_at_rest=columns["reference_at_rest"] == 1,
        u=physical("valve"), u_ff=physical("u_ff"), u_fb=physical("u_fb"),
        v0_hat=physical("v0_hat"), v1_hat=physical("v1_hat"), offset_hat=physical("offset_hat"),
        strain_deflection=physical("strain_deflection"),
        valve=columns["valve"], mode=columns["mode"], causes=columns["causes"], fault_code=columns["fault_code"],
        saturated=columns["saturated"], saturations=columns["saturations"], div_by_zero=columns["div_by_zero"],
    )
