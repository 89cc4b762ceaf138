"""The raising drive from valve command vs angle encoder: k_A(phi) and tau_A.

Model (plant_emulator/plant.py): dphi_A/dt = r, dr/dt = (k_A(phi) u - r) / tau_A, u held over
each cycle, the encoder reading phi_A at its delay before the command takes effect
(:class:`~tools.identify.signals.Recording`). k_A depends on the angle through the cylinder's lever
arm: its shape over the angle comes from the prior parameter file's cylinder geometry, taken at
the encoder's reading each cycle (the steps move the ladder by a degree or two), and each valve
step (or burst) is fitted with its own scale: k_A at the step's mean angle. One tau_A is common to all
steps; by least squares on the encoder (scipy.optimize.least_squares),
standard errors from the Jacobian at the optimum scaled by the residuals' variance.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from plant_emulator.params import PlantParams, load_params
from tools.identify.estimate import Estimate
from tools.identify.signals import Recording

if TYPE_CHECKING:
    from scipy import optimize

#: tau_A's starting value (s) and range searched (s)
TAU_START_S, TAU_BOUNDS_S = 0.05, (1e-3, 1.0)


@dataclass(frozen=True)
class ActuatorFit:
    """tau_A (s); gains: k_A per valve step (rad/s per unit command) at ``angles_rad`` (the
    mean angle while the step's valve is open, rad); rms_rad: the encoder residual's RMS."""

    tau_s: Estimate
    gains_rad_s: tuple[Estimate, ...]
    angles_rad: tuple[float, ...]
    rms_rad: float


def step_segments(valve: np.ndarray) -> list[tuple[int, int]]:
    """(first, end) sample of each excitation: from the valve leaving rest to its next leaving
    rest (or the end), the rest after it included; a burst of reversals is one excitation."""
    open_ = valve != 0.0
    starts = np.flatnonzero(open_ & ~np.concatenate([[False], open_[:-1]])).tolist()
    return list(zip(starts, [*starts[1:], len(valve)]))


def step_commands(recording: Recording, prior: PlantParams) -> tuple[list[np.ndarray], tuple[float, ...]]:
    """Per valve step (:func:`step_segments`): the command of that step alone, times the prior's
    k_A(phi) / k_A(step's mean angle) at each cycle's encoder reading (so that the step's gain
    is k_A at its mean angle), and those mean angles (rad: while the valve is open)."""
    gain = np.vectorize(prior.actuator.gain_rad_s)
    shape = gain(recording.angle_rad)
    pieces, angles = [], []
    for start, end in step_segments(recording.valve):
        open_ = recording.valve[start:end] != 0.0
        angle = float(np.mean(recording.angle_rad[start:end][open_]))
        piece = np.zeros_like(recording.valve)
        piece[start:end] = recording.valve[start:end] * shape[start:end] / gain(angle)
        pieces.append(piece)
        angles.append(angle)
    return pieces, tuple(angles)


def lag_response(valve: np.ndarray, tau_s: float, ts_s: float, angle_delay_s: float = 0.0,
                 rate_delay_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(angle, rate) of a unit-gain drive under ``valve`` (held per cycle from t_k), from rest: the
    rate through the first-order lag tau_s, discretized exactly (ZOH); the angle sampled at
    t_k - ``angle_delay_s``, the rate at t_k - ``rate_delay_s`` (s, each in [0, ts_s): a
    sensor's delay to the command taking effect, :class:`~tools.identify.signals.Recording`)."""
    from scipy import signal  # only when a recording is fitted: not paid by `ladder identify --help`

    a = np.exp(-ts_s / tau_s)
    # rate[k+1] = a rate[k] + (1 - a) u[k]; angle[k+1] = angle[k] + exact integral of the rate over the cycle
    rate = signal.lfilter([0.0, 1.0 - a], [1.0, -a], valve)
    angle = np.concatenate([[0.0], np.cumsum(_lag_advance(rate, valve, tau_s, ts_s)[0])[:-1]])

    def sampled(delay_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(angle, rate) at t_k - delay_s: ts_s - delay_s after t_{k-1} (0 at k = 0, from rest)."""
        if delay_s == 0.0:
            return angle, rate
        increment, later_rate = _lag_advance(rate, valve, tau_s, ts_s - delay_s)
        return (np.concatenate([[0.0], (angle + increment)[:-1]]), np.concatenate([[0.0], later_rate[:-1]]))

    return sampled(angle_delay_s)[0], sampled(rate_delay_s)[1]


def _lag_advance(rate: np.ndarray, valve: np.ndarray, tau_s: float, h_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(the angle's increment, the rate) ``h_s`` (s) after each sample time of a unit-gain drive
    at ``rate`` (rad/s) holding ``valve`` over that time (exact: the first-order lag's step)."""
    decay = np.exp(-h_s / tau_s)
    gain_from_rate = tau_s * (1.0 - decay)  # integral of e^(-t/tau) over h
    gain_from_u = h_s - gain_from_rate  # integral of (1 - e^(-t/tau)) over h
    return gain_from_rate * rate + gain_from_u * valve, decay * rate + (1.0 - decay) * valve


def fit_actuator(recording: Recording, prior: PlantParams | None = None) -> ActuatorFit:
    """k_A per valve step and tau_A from the encoder (see the module docstring); ``prior``: the
    parameter file whose cylinder geometry gives k_A's shape (default: the committed file)."""
    from scipy import optimize  # only when a recording is fitted

    basis_valves, angles = step_commands(recording, prior if prior is not None else load_params())
    measured = recording.angle_rad - recording.angle_rad[0]

    def residuals(theta: np.ndarray) -> np.ndarray:
        tau, gains = theta[0], theta[1:]
        model = np.sum([gain * lag_response(piece, tau, recording.ts_s, recording.angle_delay_s)[0]
                        for gain, piece in zip(gains, basis_valves)], axis=0)
        return model - measured

    nominal_rate = np.abs(np.diff(measured)).max() / recording.ts_s / np.abs(recording.valve).max()
    start = np.array([TAU_START_S, *[nominal_rate] * len(basis_valves)])
    lower = np.array([TAU_BOUNDS_S[0], *[0.0] * len(basis_valves)])
    upper = np.array([TAU_BOUNDS_S[1], *[np.inf] * len(basis_valves)])
    fit = optimize.least_squares(residuals, start, bounds=(lower, upper), x_scale="jac")
    std = parameter_std(fit)
    return ActuatorFit(Estimate(float(fit.x[0]), float(std[0])),
                       tuple(Estimate(float(x), float(s)) for x, s in zip(fit.x[1:], std[1:])),
                       angles, float(np.sqrt(np.mean(fit.fun ** 2))))


def parameter_std(fit: optimize.OptimizeResult) -> np.ndarray:
    """Standard errors of a least-squares fit's parameters: sqrt(diag((J^T J)^-1) s^2), s^2 the
    residuals' variance (sum of squares over the degrees of freedom)."""
    jacobian = fit.jac
    dof = max(1, len(fit.fun) - len(fit.x))
    variance = float(fit.fun @ fit.fun) / dof
    covariance = np.linalg.pinv(jacobian.T @ jacobian) * variance
    return np.sqrt(np.clip(np.diag(covariance), 0.0, None))
