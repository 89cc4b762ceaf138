"""Flatness-based feedforward and the z3 feedback gain (notes section 2).

Design model (paper eq. 4) written with the fundamental's modal numbers:
``L_eff = -kappa0 w0^2`` (m), flat output ``y~ = phi_A + v0/L_eff`` (rad),
``z = (y~, dy~, ddy~, dddy~)``, ``z3 = -w0^2 v0 / L_eff`` so ``v0 = kappa0 z3``.

Feedforward (paper eq. 8 on the reference, with the mode's damping D0: the paper's is for
d_v = 0), as an angular rate (rad/s)::

    k_A(phi_ref) u_ff = z2 + tau z3 + (z4 + tau nu) / w0^2 + (2 D0 / w0) (z3 + tau z4),
    phi_ref = z1 + z3 / w0^2

(with damping, v0 = kappa0 z3 asks ``ddphi = z3 + (2 D0 / w0) z4 + nu / w0^2``; the k_A look-up
angle phi_ref leaves out the damping's (2 D0 / w0) z2, under 0.05 deg).

Feedback on the z3 error only, in deflection units (rad/s)::

    k_A(phi_ref) u_fb = (k3 tau / L_eff) (v0_hat - v0_ref),  v0_ref = kappa0 z3_ref

Error dynamics ``s (s^3 + s^2/tau + (w0^2 + k3) s + w0^2/tau)``: the cubic is stable
for every k3 > 0; its complex pair's damping ratio rises with k3 to a maximum and
falls again. :func:`design_k3` picks the smallest k3 that reaches the target ratio,
or the k3 of the best ratio where the target cannot be reached. That maximum is in
closed form: with the real root -a, ``zeta^2 = a (1/tau - a)^2 tau / (4 w0^2)`` is
largest at ``a = 1/(3 tau)``: ``zeta_max = 1 / (3 sqrt(3) tau w0)`` at
``k3 = 2 w0^2 + 2 / (9 tau^2)`` (no optimizer on a flat maximum, so the tables do not
depend on the machine's LAPACK there).
"""
from __future__ import annotations

import math

import numpy as np

#: design rule of the feedback gain: target damping ratio of the error cubic (derived;
#: the notes' 0.44 let a tip push settle in 0.84-1.0 T0, too close to the one-period
#: bound, 0.55 in 0.4-0.7 T0, see docs/controller.md)
K3_TARGET_DAMPING = 0.55


def feedforward_rate(z: tuple[float, float, float, float], nu: float, tau_s: float, inv_w0_sq: float,
                     damping_s: float = 0.0) -> float:
    """k_A u_ff (rad/s) for reference z (rad, rad/s, rad/s^2, rad/s^3), snap nu (rad/s^4);
    damping_s: 2 D0 / w0 (s), 0 for the paper's undamped eq. 8."""
    return z[1] + tau_s * z[2] + (z[3] + tau_s * nu) * inv_w0_sq + damping_s * (z[2] + tau_s * z[3])


def reference_base_angle(z: tuple[float, float, float, float], inv_w0_sq: float) -> float:
    """phi_A (rad) of the design model on the reference: z1 + z3 / w0^2."""
    return z[0] + z[2] * inv_w0_sq


def error_cubic_damping(k3: float, omega0: float, tau_s: float) -> float:
    """Damping ratio of the complex pair of s^3 + s^2/tau + (w0^2 + k3) s + w0^2/tau
    (1.0 when all three roots are real)."""
    roots = np.roots([1.0, 1.0 / tau_s, omega0 * omega0 + k3, omega0 * omega0 / tau_s])
    pair = roots[np.abs(roots.imag) > 1e-12 * np.abs(roots)]
    if pair.size == 0:
        return 1.0
    return float(-pair[0].real / abs(pair[0]))


def design_k3(omega0: float, tau_s: float, target_damping: float = K3_TARGET_DAMPING) -> float:
    """k3 (1/s^2): smallest gain whose error cubic reaches ``target_damping``, capped
    at the gain of the best achievable damping ratio (closed form, module doc)."""
    k3_best = 2.0 * omega0 * omega0 + 2.0 / (9.0 * tau_s * tau_s)
    if 1.0 / (3.0 * math.sqrt(3.0) * tau_s * omega0) <= target_damping:
        return k3_best
    import scipy.optimize  # design time only: not paid by verbs that never design

    return float(scipy.optimize.brentq(
        lambda k3: error_cubic_damping(k3, omega0, tau_s) - target_damping, 0.0, k3_best, xtol=1e-12,
    ))
