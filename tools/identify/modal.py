"""The bending modes from a valve-step recording: f_i, D_i and the modal gains in strain and gyro.

Model (plant_emulator/plant.py, docs/controller.md), driven by the drive's rate r (the
actuator fit: r' = (k_A u - r) / tau_A, one k_A per step):

    v_i'' = -2 D_i w_i v_i' - w_i^2 v_i + w_i^2 r'          (v_i: mode i per unit kappa_i)
    strain = sum_i b_i v_i + c_strain                        b_i = strain_per_moment sigma_i kappa_i
    gyro   = r + sum_i g_i v_i' + bias                       g_i = psi_i kappa_i

An output-error fit: the model is simulated from the recorded valve command (exact ZOH
discretization per mode, scipy.signal.cont2discrete + lfilter, each sensor sampled at its
delay before the command takes effect: :class:`~tools.identify.signals.Recording`) and its strain and gyro are
fitted to the readings by scipy.optimize.least_squares, each channel weighted by its
residual's RMS (two passes), all of f_i, D_i, b_i, g_i, c_strain, bias together. The gains
enter linearly: for given (f_i, D_i) they are solved by linear least squares, which gives
the starting point (a grid over f_i around the prior model's frequencies, so that a plant
15 % off the committed file is not caught in a neighbouring minimum). Standard errors come
from the Jacobian at the optimum (:func:`tools.identify.actuator.parameter_std`).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant_emulator.beam import modal_set
from plant_emulator.params import PlantParams, load_params
from tools.identify.actuator import ActuatorFit, lag_response, parameter_std, step_commands
from tools.identify.estimate import Estimate
from tools.identify.signals import Recording

#: the frequency grid searched for the starting point: factors of the prior's frequencies
FREQUENCY_GRID = np.linspace(0.7, 1.4, 36)


@dataclass(frozen=True)
class ModalFit:
    """Per mode (mode 0 first): freq_hz (Hz), damping (D_i), strain_gain b_i (microstrain per
    rad/s^2), gyro_gain g_i (s^2); strain_offset (microstrain), gyro_offset (rad/s: the mean
    bias over the recording); rms_strain (microstrain) and
    rms_gyro (rad/s): the residuals' RMS; residual_strain / residual_gyro: the residuals (per
    sample, microstrain and rad/s). A value the recording barely excites or observes (e.g. the
    overtone's strain gain on a short ladder: its strain is near the gauge's noise) has a wide
    interval: :meth:`Estimate.determined` tells."""

    freq_hz: tuple[Estimate, ...]
    damping: tuple[Estimate, ...]
    strain_gain: tuple[Estimate, ...]
    gyro_gain: tuple[Estimate, ...]
    strain_offset: Estimate
    gyro_offset: Estimate
    rms_strain: float
    rms_gyro: float
    residual_strain: np.ndarray
    residual_gyro: np.ndarray


def drive_input(recording: Recording, actuator: ActuatorFit, prior: PlantParams) -> np.ndarray:
    """The drive's commanded rate k_A(phi) u per cycle (rad/s): each step's shaped command
    (:func:`tools.identify.actuator.step_commands`) times its fitted gain."""
    pieces = step_commands(recording, prior)[0]
    return np.sum([piece * gain.value for piece, gain in zip(pieces, actuator.gains_rad_s)], axis=0)


def mode_responses(command: np.ndarray, tau_s: float, freq_hz: float, damping: float, ts_s: float,
                   strain_delay_s: float = 0.0, gyro_delay_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(v, v') of one mode per unit kappa, driven by the held rate command ``command`` (rad/s, from
    t_k) through the drive's lag ``tau_s``; the state [r, v, v'] discretized exactly; v sampled
    at t_k - ``strain_delay_s``, v' at t_k - ``gyro_delay_s`` (s, each in [0, ts_s))."""
    omega = 2.0 * math.pi * freq_hz
    a = np.array([[-1.0 / tau_s, 0.0, 0.0],
                  [0.0, 0.0, 1.0],
                  [-omega ** 2 / tau_s, -omega ** 2, -2.0 * damping * omega]])
    b = np.array([[1.0 / tau_s], [0.0], [omega ** 2 / tau_s]])
    c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    v, dv = held_input_response(a, b, c, ts_s, (strain_delay_s, gyro_delay_s), command)
    return v, dv


def held_input_response(a: np.ndarray, b: np.ndarray, c: np.ndarray, ts_s: float, delays_s: Sequence[float],
                        command: np.ndarray) -> list[np.ndarray]:
    """The outputs y_i = c_i x of x' = a x + b u, from rest, under ``command`` held from each t_k
    to t_{k+1} (ts_s apart), y_i sampled at t_k - ``delays_s[i]`` (s, in [0, ts_s)); exact (ZOH):
    with x_k = x(t_k), x_k = A x_{k-1} + B u_{k-1} (the cycle's discretization) and
    y_i(t_k - delay) = c_i (A_h x_{k-1} + B_h u_{k-1}) (the discretization over h = ts_s - delay),
    a state space in x_{k-1} driven by u_{k-1} (scipy.signal.cont2discrete, ss2tf, lfilter)."""
    from scipy import signal  # only when a recording is fitted: not paid by `ladder identify --help`

    def discretized(h_s: float) -> tuple[np.ndarray, np.ndarray]:
        ad, bd, _, _, _ = signal.cont2discrete((a, b, c, np.zeros((len(c), 1))), h_s, method="zoh")
        return ad, bd

    cycle = discretized(ts_s)
    within = {delay: discretized(ts_s - delay) for delay in set(delays_s) if delay != 0.0}
    previous = np.concatenate([[0.0], command[:-1]])  # u_{k-1}; at rest before the recording
    outputs = []
    for row, delay in zip(c, delays_s):
        row = row[np.newaxis, :]
        if delay == 0.0:
            numerators, denominator = signal.ss2tf(*cycle, row, np.zeros((1, 1)))
            outputs.append(signal.lfilter(numerators[0], denominator, command))
        else:
            ah, bh = within[delay]
            numerators, denominator = signal.ss2tf(*cycle, row @ ah, row @ bh)
            outputs.append(signal.lfilter(numerators[0], denominator, previous))
    return outputs


def prior_frequencies(prior: PlantParams, length_m: float, payload_kg: float) -> np.ndarray:
    """The prior model's modal frequencies (Hz) at ``length_m`` (m) and ``payload_kg`` (kg)."""
    beam = prior.beam
    return modal_set(beam, length_m, beam.cage_mass_kg + payload_kg, beam.mode_count).freq_hz


def fit_modes(recording: Recording, actuator: ActuatorFit, prior: PlantParams | None = None) -> ModalFit:
    """The modal fit of ``recording`` (see the module docstring) with the drive of ``actuator``;
    ``prior``: the parameter file whose frequencies and damping start the search (default: the
    committed file)."""
    from scipy import optimize  # only when a recording is fitted

    prior = prior if prior is not None else load_params()
    n = prior.beam.mode_count
    ts, tau = recording.ts_s, actuator.tau_s.value
    delays = (recording.strain_delay_s, recording.gyro_delay_s)
    command = drive_input(recording, actuator, prior)
    rate = lag_response(command, tau, ts, rate_delay_s=recording.gyro_delay_s)[1]
    strain, gyro = recording.strain_microstrain, recording.gyro_rad_s
    samples = len(strain)

    def columns(dynamics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The strain and gyro regressors of (f_i, D_i): strain [v_i..., 1], gyro [v'_i..., 1]."""
        responses = [mode_responses(command, tau, dynamics[2 * i], dynamics[2 * i + 1], ts, *delays)
                     for i in range(n)]
        ones = np.ones((samples, 1))
        return (np.column_stack([v for v, _ in responses] + [ones]),
                np.column_stack([dv for _, dv in responses] + [ones]))

    def linear_gains(dynamics: np.ndarray, weights: tuple[float, float]) -> tuple[np.ndarray, float]:
        strain_columns, gyro_columns = columns(dynamics)
        strain_fit, strain_cost = np.linalg.lstsq(strain_columns, strain, rcond=None)[:2]
        gyro_fit, gyro_cost = np.linalg.lstsq(gyro_columns, gyro - rate, rcond=None)[:2]
        cost = float(np.sum(strain_cost)) / weights[0] ** 2 + float(np.sum(gyro_cost)) / weights[1] ** 2
        return np.concatenate([strain_fit, gyro_fit]), cost

    def residuals(theta: np.ndarray, weights: tuple[float, float]) -> np.ndarray:
        strain_columns, gyro_columns = columns(theta[: 2 * n])
        gains = theta[2 * n:]
        return np.concatenate([(strain_columns @ gains[: n + 1] - strain) / weights[0],
                               (gyro_columns @ gains[n + 1:] + rate - gyro) / weights[1]])

    weights = (max(float(np.std(strain[: recording.rest_samples()])), 0.01),
               max(float(np.std(gyro[: recording.rest_samples()])), 1e-5))
    dynamics = np.ravel([[f, d] for f, d in zip(prior_frequencies(prior, recording.length_m, recording.payload_kg),
                                                 prior.damping.ratios[:n])])
    for i in range(n):  # one mode at a time, the others held: a grid around the prior's frequency
        trials = []
        for factor in FREQUENCY_GRID:
            trial = dynamics.copy()
            trial[2 * i] = dynamics[2 * i] * factor
            trials.append((linear_gains(trial, weights)[1], factor))
        dynamics[2 * i] *= min(trials)[1]
    start = np.concatenate([dynamics, linear_gains(dynamics, weights)[0]])
    lower = np.full(len(start), -np.inf)
    upper = np.full(len(start), np.inf)
    lower[: 2 * n], upper[1: 2 * n: 2] = 1e-3, 1.0
    for _ in range(2):  # the second pass weights each channel by its residual's RMS
        fit = optimize.least_squares(residuals, start, bounds=(lower, upper), x_scale="jac", args=(weights,))
        weighted_strain, weighted_gyro = np.split(fit.fun, 2)
        strain_residual, gyro_residual = weighted_strain * weights[0], weighted_gyro * weights[1]
        weights = (float(np.sqrt(np.mean(strain_residual ** 2))), float(np.sqrt(np.mean(gyro_residual ** 2))))
        start = fit.x
    std = parameter_std(fit)
    values = [Estimate(float(x), float(s)) for x, s in zip(fit.x, std)]
    return ModalFit(
        freq_hz=tuple(values[0: 2 * n: 2]), damping=tuple(values[1: 2 * n: 2]),
        strain_gain=tuple(values[2 * n: 3 * n]), strain_offset=values[3 * n],
        gyro_gain=tuple(values[3 * n + 1: 4 * n + 1]), gyro_offset=values[4 * n + 1],
        rms_strain=weights[0], rms_gyro=weights[1],
        residual_strain=strain_residual, residual_gyro=gyro_residual)
