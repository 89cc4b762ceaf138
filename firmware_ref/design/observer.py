"""Disturbance-observer design (design time: numpy/scipy, never per cycle).

Observer state ``x = [v0, dv0, v1, dv1, offset]`` (m, m/s, m, m/s, m/s): the tip
deflections of the fundamental and the overtone (paper eq. 10) and the gyro offset
in deflection-rate units (d offset/dt = 0, notes section 2). Input: the ladder's
angular acceleration ddphi_A (rad/s^2). Outputs, both in deflection units:

- strain gauge converted to deflection: ``v0 + (sigma1/sigma0) v1``;
- gyro minus dphi_A, divided by psi0: ``dv0 + (psi1/psi0) dv1 + offset``.

Variants: ``paper`` assumes the strain gauge sees only v0 and psi1 = psi0 (eq. 14)
and uses the paper's structured gain from the observer canonical form (eqs. 15-17,
construction of notes section 2); ``mimo`` models the leakage and the gyro's
psi1/psi0 and places all five poles with ``scipy.signal.place_poles``.

Discrete time: the model is ZOH-discretized at Ts (input held over the cycle: the
cycle's mean acceleration), and both gains are designed *in discrete time* for the
poles ``exp(p Ts)``; the run-time observer is the current-estimator form
``x_c = x_p + M (y - C x_p)``, ``x_p' = Ad x_c + Bd a`` whose error evolves with
``Ad (I - M C)`` (eigenvalues = the placed poles). :func:`structured_gain` works on
either a continuous ``A`` (the paper's H, eig(A + H C) = poles) or the discrete Ad.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from firmware_ref.design.choices import OBSERVER_VARIANTS, ObserverVariant


#: pole placement of notes section 2 (derived): 2 w0 and 1.5 w1 at damping 0.7,
#: offset pole -0.5 /s
POLE_SCALE_FUNDAMENTAL = 2.0
POLE_SCALE_OVERTONE = 1.5
POLE_DAMPING = 0.7
OFFSET_POLE_PER_S = -0.5


@dataclass(frozen=True)
class ModalNumbers:
    """The beam's two modes at one (L, tip mass), as the observer models them.

    omega (rad/s), damping (1), kappa (m s^2: static tip deflection per rad/s^2 of
    ddphi_A), psi_ratio = psi1/psi0 and sigma_ratio = sigma1/sigma0 (1).
    """

    omega: tuple[float, float]
    damping: tuple[float, float]
    kappa: tuple[float, float]
    psi_ratio: float
    sigma_ratio: float


@dataclass(frozen=True)
class DiscreteObserver:
    """Current-estimator observer at Ts: ``ad`` (5x5), ``bd`` (5, m per rad/s^2 of
    held acceleration), ``c`` (2x5, the variant's output model), ``m`` (5x2 gain)."""

    ad: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    m: np.ndarray

    def error_matrix(self) -> np.ndarray:
        """Ad (I - M C): the estimation error's one-cycle transition."""
        return self.ad @ (np.eye(5) - self.m @ self.c)


def modal_model(numbers: ModalNumbers) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of paper eqs. (12), (13) with the offset state (5 states)."""
    (w0, w1), (d0, d1), (k0, k1) = numbers.omega, numbers.damping, numbers.kappa
    a = np.zeros((5, 5))
    a[0, 1] = a[2, 3] = 1.0
    a[1, 0], a[1, 1] = -w0 * w0, -2.0 * d0 * w0
    a[3, 2], a[3, 3] = -w1 * w1, -2.0 * d1 * w1
    b = np.array([0.0, k0 * w0 * w0, 0.0, k1 * w1 * w1, 0.0])
    return a, b


def output_matrix(numbers: ModalNumbers, variant: ObserverVariant) -> np.ndarray:
    """C (2x5): rows strain-as-deflection, gyro-as-deflection-rate."""
    sigma, psi = (0.0, 1.0) if variant == "paper" else (numbers.sigma_ratio, numbers.psi_ratio)
    return np.array([[1.0, 0.0, sigma, 0.0, 0.0], [0.0, 1.0, 0.0, psi, 1.0]])


def continuous_poles(numbers: ModalNumbers) -> np.ndarray:
    """Observer poles (1/s): fundamental pair, overtone pair, offset pole."""
    w0, w1 = numbers.omega
    return np.array([
        *_pole_pair(POLE_SCALE_FUNDAMENTAL * w0, POLE_DAMPING),
        *_pole_pair(POLE_SCALE_OVERTONE * w1, POLE_DAMPING),
        complex(OFFSET_POLE_PER_S),
    ])


def structured_gain(a: np.ndarray, c: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """The paper's observer gain H (5x2) with eig(a + H c) = poles.

    ``a`` has the block structure of :func:`modal_model` (continuous, or its ZOH
    discretization), ``c`` the paper's output rows (strain sees v0 only). ``poles``:
    fundamental pair first, then the overtone pair and the offset pole. The gyro
    column never corrects v0, dv0; the cross terms are chosen to decouple the two
    error subsystems (notes section 2).
    """
    c1, c2 = c
    stacked = np.vstack([c1, c1 @ a, c2, c2 @ a, c2 @ a @ a])
    if np.linalg.matrix_rank(stacked) < 5:
        raise ValueError("observer model is not observable with indices (2, 3): omega1 must be > 0")
    inverse = np.linalg.inv(stacked)
    q1, q2 = inverse[:, 1], inverse[:, 4]
    t = np.column_stack([q1, a @ q1, q2, a @ q2, a @ a @ q2])
    a_o = np.linalg.solve(t, a @ t)  # observer canonical form, paper eq. (15)
    first = np.real(np.poly(poles[:2]))   # s^2 + p11 s + p10
    second = np.real(np.poly(poles[2:]))  # s^3 + p22 s^2 + p21 s + p20
    h_o = np.zeros((5, 2))
    h_o[0, 0] = -a_o[0, 1] - first[2]
    h_o[1, 0] = -a_o[1, 1] - first[1]
    h_o[2:, 0] = -a_o[2:, 1]  # decoupling cross terms
    h_o[2, 1] = -a_o[2, 4] - second[3]
    h_o[3, 1] = -a_o[3, 4] - second[2]
    h_o[4, 1] = -a_o[4, 4] - second[1]
    return t @ h_o


def mimo_gain(a: np.ndarray, c: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Full MIMO pole placement: H (5x2) with eig(a + H c) = poles."""
    import scipy.signal  # design time only: not paid by verbs that never design

    placed = scipy.signal.place_poles(a.T, c.T, poles, method="YT")
    return -placed.gain_matrix.T


def zoh(a: np.ndarray, b: np.ndarray, ts_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization (matrix exponential) of (a, b) at ts_s."""
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n] = a, b
    import scipy.linalg  # design time only

    phi = scipy.linalg.expm(block * ts_s)
    return phi[:n, :n], phi[:n, n]


def design_discrete_observer(numbers: ModalNumbers, variant: ObserverVariant, ts_s: float) -> DiscreteObserver:
    """ZOH model at ts_s and the variant's gain designed for the poles exp(p ts_s)."""
    if variant not in OBSERVER_VARIANTS:
        raise ValueError(f"unknown observer variant {variant!r}: use one of {', '.join(OBSERVER_VARIANTS)}")
    a, b = modal_model(numbers)
    ad, bd = zoh(a, b, ts_s)
    c = output_matrix(numbers, variant)
    poles = np.exp(continuous_poles(numbers) * ts_s)
    gain = structured_gain if variant == "paper" else mimo_gain
    h = gain(ad, c, poles)
    m = -np.linalg.solve(ad, h)  # Ad + H C = Ad (I - M C)
    return DiscreteObserver(ad=ad, bd=bd, c=c, m=m)


def actuator_model_gains(tau_s: float, ts_s: float, poles_rad_s: tuple[float, float]) -> tuple[float, float]:
    """Encoder correction (rad per rad, rad/s per rad) of the controller's actuator model.

    Model ``[phi, dphi]``, ``ddphi = (k_A u - dphi)/tau``, ZOH-discretized:
    ``Ad = [[1, g], [0, e]]`` with ``e = exp(-Ts/tau)``, ``g = tau (1 - e)``; the
    encoder sees phi. Returns the current-estimator gain whose error poles are
    ``exp(-poles_rad_s Ts)`` (closed form from the characteristic polynomial of
    ``Ad + h [1, 0]``). Neither pole may equal 1/tau (no velocity correction then).
    """
    decay = math.exp(-ts_s / tau_s)
    coupling = tau_s * (1.0 - decay)
    p1, p2 = (math.exp(-pole * ts_s) for pole in poles_rad_s)
    h_phi = p1 + p2 - 1.0 - decay
    h_dphi = ((1.0 + h_phi) * decay - p1 * p2) / coupling
    ad = np.array([[1.0, coupling], [0.0, decay]])
    gains = -np.linalg.solve(ad, np.array([h_phi, h_dphi]))
    return float(gains[0]), float(gains[1])


def _pole_pair(natural_rad_s: float, damping: float) -> tuple[complex, complex]:
    pole = natural_rad_s * cmath.exp(1j * (math.pi - math.acos(damping)))
    return pole, pole.conjugate()
