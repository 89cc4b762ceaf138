"""The paper's experiments as functions: each runs its closed loops and returns figures.

Shared by ``ladder run`` and the acceptance tests, so the printed figures and the
asserted ones are the same numbers. Definitions of the metrics: tools/core/metrics.py and
docs/controller.md.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_ref.period import TS_US
from plant_emulator.beam import modal_set
from plant_emulator.lever import overtone_burst
from plant_emulator.plant import TipForce
from tools.core import metrics
from tools.core.loop import RunResult, simulate
from tools.core.scenario import Scenario, make_plant, model_params, plant_params, with_changes

#: the tip push of the damping experiment: a 0.5 s gust of 1 kN at 1 s (derived size)
DEFAULT_PUSH = TipForce(start_us=1_000_000, duration_us=500_000, peak_n=1000.0, shape="one_minus_cosine")
PUSH_RECORD_S = 12.0
#: the observer's errors are counted from this time on (its start-up transient before)
OBSERVER_SETTLE_S = 1.0
#: the valve step response for the spectrum (Fig. 2): from rest at STEP_START_ANGLE_DEG
#: the valve opens fully and stays open; STEP_RECORD_S recorded from the step (the
#: ladder rises at 3 deg/s, staying clear of the end stop at 75 deg)
STEP_START_ANGLE_DEG = -10.0
STEP_RECORD_S = 25.0
#: the modal amplitudes are fitted from this long after the step (5 actuator lags)
STEP_SETTLE_S = 0.3
#: mode 1's spectral peak is taken over this many of its ring-down times 1 / (D1 w1)
OVERTONE_RECORD_DECAYS = 5.0

Progress = Callable[[str], None]
#: a closed-loop run of a scenario with some controller: tools.core.loop.simulate (the design
#: controller, ``ladder run``'s) or simulate_fixed (the fixed-point cycle)
Simulator = Callable[[Scenario], RunResult]


def _quiet(_: str) -> None:
    pass


@dataclass(frozen=True)
class MoveFigures:
    """A lever move run off, feedforward-only and full; sway in m, delays in s."""

    runs: dict[str, RunResult]
    peak: dict[str, float]
    residual: dict[str, float]
    tracking_delay_s: dict[str, float]
    lever_delay_s: dict[str, float]

    def peak_ratio(self, mode: str) -> float:
        return self.peak[mode] / self.peak["off"]

    def residual_ratio(self, mode: str) -> float:
        return self.residual[mode] / self.residual["off"]


def lever_move(base: Scenario, progress: Progress = _quiet, simulator: Simulator = simulate) -> MoveFigures:
    """Run ``base`` uncontrolled, with feedforward alone and fully controlled (by ``simulator``)."""
    runs = {}
    for mode in ("off", "feedforward", "full"):
        progress(f"lever move, mode {mode}")
        runs[mode] = simulator(with_changes(base, mode=mode))
    return MoveFigures(
        runs=runs,
        peak={mode: metrics.peak(run) for mode, run in runs.items()},
        residual={mode: metrics.residual(run) for mode, run in runs.items()},
        tracking_delay_s={mode: metrics.half_move_delay(run, run.z_ref[:, 0]) for mode, run in runs.items()},
        lever_delay_s={mode: metrics.half_move_delay(run, metrics.lever_ideal_angle(run))
                       for mode, run in runs.items()},
    )


@dataclass(frozen=True)
class BusMoveFigures:
    """The controlled move (mode full) in lock-step over the bus model with the scenario's frame
    faults (tools.core.nodes.run_hil, in memory): the plant's truth t (s) and v (m) every 10 ms."""

    t: np.ndarray
    v: np.ndarray


def on_bus(scenario: Scenario) -> bool:
    """The scenario has what only a bus has: frame faults, jitter or error frames (its controlled
    move also runs over the lock-step bus: :func:`bus_move`)."""
    return bool(scenario.faults or scenario.jitter_us or scenario.error_frames_per_s)


def bus_move(base: Scenario, progress: Progress = _quiet) -> BusMoveFigures:
    """Run ``base`` fully controlled by its controller's ECU node over the lock-step bus (its frame
    faults, jitter and injected frames apply there)."""
    from tools.core.nodes import run_hil  # the bus: only for the runs that have one

    progress("lever move over the bus, mode full")
    trajectory = run_hil(with_changes(base, mode="full")).trajectory
    return BusMoveFigures(trajectory.t_us * 1e-6, trajectory.v)


@dataclass(frozen=True)
class PushFigures:
    """A tip push with the lever idle: uncontrolled peak (m) and the time (in T0) the
    controlled sway takes to stay below 10 % of it."""

    runs: dict[str, RunResult]
    uncontrolled_peak: float
    settle_periods: float


def tip_push(base: Scenario, push: TipForce = DEFAULT_PUSH, progress: Progress = _quiet,
             simulator: Simulator = simulate) -> PushFigures:
    """Push the tip with the lever at rest and the deadman pressed (profile ``hold``: the
    ECU is active; with the deadman released it stands by), off and full (by ``simulator``),
    for PUSH_RECORD_S."""
    runs = {}
    for mode in ("off", base.mode if base.mode != "off" else "full"):
        progress(f"tip push, mode {mode}")
        runs[mode] = simulator(with_changes(base, mode=mode, lever="hold", disturbances=(push,),
                                           duration_s=PUSH_RECORD_S))
    off, controlled = runs.values()
    uncontrolled_peak = metrics.peak(off)
    settle = metrics.settling_time(controlled, 0.1 * uncontrolled_peak, push.start_us * 1e-6)
    return PushFigures(runs, uncontrolled_peak, settle / controlled.period0_s)


@dataclass(frozen=True)
class ObserverFigures:
    """RMS error (m) of v0_hat per observer variant and of the raw strain gauge."""

    runs: dict[str, RunResult]
    rms_estimate: dict[str, float]
    rms_strain: float

    def improvement(self, variant: str) -> float:
        return self.rms_strain / self.rms_estimate[variant]


def observer_separation(base: Scenario, progress: Progress = _quiet,
                        simulator: Simulator = simulate) -> ObserverFigures:
    """Uncontrolled (the lever drives the valve), a lever square wave at the model's f1
    (plant_emulator.lever.overtone_burst), each observer variant (run by ``simulator``)
    estimating v0; the errors count from OBSERVER_SETTLE_S on."""
    params = model_params(base)
    f1_hz = float(modal_set(params.beam, base.length_m, params.beam.cage_mass_kg + base.payload_kg, 2).freq_hz[1])
    runs = {}
    for variant in ("mimo", "paper"):
        progress(f"observer, variant {variant}")
        runs[variant] = simulator(with_changes(base, mode="off", observer=variant, lever=overtone_burst(f1_hz),
                                              duration_s=None, start_angle_deg=None))
    rms = {variant: metrics.estimate_error(run, run.v0_hat, OBSERVER_SETTLE_S) for variant, run in runs.items()}
    strain = metrics.estimate_error(runs["mimo"], runs["mimo"].strain_deflection, OBSERVER_SETTLE_S)
    return ObserverFigures(runs, rms, strain)


@dataclass(frozen=True)
class SpectrumFigures:
    """The plant's response to a valve step (no controller, no ramps) sampled every 10 ms:
    spectral peaks (Hz, magnitude) of gyro and strain gauge near f0 (the whole record,
    Hann window) and f1 (:func:`overtone_peak`), and each
    mode's amplitude in each sensor (signal units) once the actuator has settled."""

    length_m: float
    freq_hz: np.ndarray
    t: np.ndarray
    gyro: np.ndarray
    strain: np.ndarray
    gyro_peaks: list[tuple[float, float]]
    strain_peaks: list[tuple[float, float]]
    gyro_amplitude: tuple[float, ...]
    strain_amplitude: tuple[float, ...]

    @property
    def gyro_ratio(self) -> float:
        """Mode 1's amplitude over mode 0's in the gyro."""
        return self.gyro_amplitude[1] / self.gyro_amplitude[0]

    @property
    def strain_ratio(self) -> float:
        """Mode 1's amplitude over mode 0's in the strain gauge."""
        return self.strain_amplitude[1] / self.strain_amplitude[0]


def _free_decay_columns(tau: np.ndarray, freq_hz, damping) -> list[np.ndarray]:
    """A constant and exp(-D w tau) cos / sin (w_d tau) of each mode (frequency in Hz, damping ratio)."""
    columns = [np.ones_like(tau)]
    for frequency, ratio in zip(freq_hz, damping):
        omega = 2.0 * math.pi * float(frequency)
        decay = np.exp(-ratio * omega * tau)
        damped = omega * math.sqrt(1.0 - ratio * ratio)
        columns += [decay * np.cos(damped * tau), decay * np.sin(damped * tau)]
    return columns


def modal_amplitudes(t: np.ndarray, signal: np.ndarray, freq_hz: np.ndarray,
                     damping: tuple[float, ...]) -> tuple[float, ...]:
    """Amplitude of each mode at ``t[0]`` in a free decay, by linear least squares on
    exp(-D w t) cos / sin (w_d t) of each mode's known frequency and damping, plus a
    constant. Spectral peak heights depend on each mode's damping and on the record's
    length (mode 0 rings about 20x longer than mode 1); these amplitudes do not."""
    basis = np.column_stack(_free_decay_columns(t - t[0], freq_hz, damping))
    coefficients, *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return tuple(float(np.hypot(*coefficients[1 + 2 * i:3 + 2 * i])) for i in range(len(freq_hz)))


def overtone_peak(t: np.ndarray, signal: np.ndarray, f0_hz: float, d0: float, f1_hz: float,
                  d1: float) -> tuple[float, float]:
    """(frequency in Hz, magnitude) of mode 1's spectral peak in a free decay sampled at
    ``t`` (s): the constant and mode 0 (at its measured frequency ``f0_hz`` and damping
    ``d0``) removed by least squares, then the spectrum without a window of the first
    OVERTONE_RECORD_DECAYS ring-down times 1 / (D1 w1) of the rest. Mode 1 rings down
    about 20x faster than mode 0: over the whole record a Hann window weighs its few
    seconds down about 100x and mode 0's leakage hides it."""
    tau = t - t[0]
    basis = np.column_stack(_free_decay_columns(tau, (f0_hz,), (d0,)))
    coefficients, *_ = np.linalg.lstsq(basis, signal, rcond=None)
    rest = signal - basis @ coefficients
    ring_down_s = 1.0 / (d1 * 2.0 * math.pi * f1_hz)
    kept = tau <= OVERTONE_RECORD_DECAYS * ring_down_s
    return metrics.spectral_peaks(rest[kept], float(t[1] - t[0]), (f1_hz,), padding=64, window=False)[0]


def step_spectrum(base: Scenario, progress: Progress = _quiet) -> SpectrumFigures:
    """Open the valve fully from rest and record STEP_RECORD_S of the response."""
    from plant_emulator.sensors import sample

    progress("valve step response, no controller")
    params = plant_params(base)
    plant = make_plant(with_changes(base, disturbances=()), STEP_START_ANGLE_DEG)
    plant.set_command(1.0)
    readings = []
    for _ in range(int(STEP_RECORD_S * 1e6) // TS_US):
        readings.append(sample(plant))
        plant.advance(TS_US)
    t = np.arange(len(readings)) * (TS_US * 1e-6)
    gyro = np.array([reading.gyro_rad_s for reading in readings])
    strain = np.array([reading.strain_microstrain for reading in readings])
    freq_hz = plant.modes.freq_hz[:2].copy()
    damping = params.damping.ratios[:2]
    expected = tuple(float(f) for f in freq_hz)
    settled = t >= STEP_SETTLE_S

    def peaks(signal: np.ndarray) -> list[tuple[float, float]]:
        fundamental = metrics.spectral_peaks(signal, TS_US * 1e-6, expected[:1])[0]
        return [fundamental, overtone_peak(t[settled], signal[settled], fundamental[0], damping[0],
                                           expected[1], damping[1])]

    return SpectrumFigures(
        base.length_m, freq_hz, t, gyro, strain, peaks(gyro), peaks(strain),
        modal_amplitudes(t[settled], gyro[settled], freq_hz, damping),
        modal_amplitudes(t[settled], strain[settled], freq_hz, damping))
