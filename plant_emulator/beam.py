"""Stepped Euler-Bernoulli beam of the telescopic ladder by finite elements, and its modes.

Model (ladder-notes.md section 3, all *derived*): ``section_count`` sections of
``section_length_m`` extend together, section k spanning [k s, k s + section_length]
with s = (L - section_length)/(section_count - 1); EI and mass per length are summed
where sections overlap. Hermite cubic beam elements (at most ``MAX_ELEMENT_M`` long, breaks
at the section ends), consistent mass, a rotational spring at the pivot, the
tip mass as a point mass on the last node's deflection. Coordinates are relative to the
rigid ladder axis at raising angle phi_A; deflection positive towards increasing phi_A.

Modal quantities (mass-normalised mode shapes phi_i, tip deflection t_i = phi_i(L)):
- kappa_i = -t_i (phi_i^T M r) / omega_i^2, r = rigid-rotation influence (x for
  deflections, 1 for rotations): tip deflection of mode i per rad/s^2 of ddphi_A (m s^2).
- tip_force_gain g_i = t_i^2: modal acceleration per newton at the tip (m/s^2/N).
- psi_i = (tip slope incl. the pivot spring's rotation) / t_i (1/m).
- sigma_i = k_base * (pivot spring rotation) / t_i: base bending moment per tip
  deflection (N m/m); the moment at the pivot spring equals the bending moment there.
These quantities do not depend on the sign of the mode shape.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from plant_emulator.params import BeamParams

#: Longest element (m): modes 0 and 1 agree with a 4x finer mesh to 1e-4 (mode 2: 1e-3).
MAX_ELEMENT_M = 2.0
#: Section ends closer than this (m) to a node lie inside an element instead of on a
#: node; with the exact element integrals the model then jumps by < 0.25 % at most
#: (kappa_1, where section ends cross) instead of becoming ill-conditioned.
MIN_PIECE_M = 0.01
_GAUSS_POINTS, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)


@dataclass(frozen=True, eq=False)
class ModalSet:
    """Modal parameters of the ladder at one length and tip mass, mode 0 first.

    Arrays (read-only, one entry per mode): freq_hz (Hz), omega (rad/s), kappa (m s^2),
    tip_force_gain (m/s^2 per N), psi (1/m), sigma (N m/m). Modal equation:
    ddv_i + 2 D_i w_i dv_i + w_i^2 v_i = kappa_i w_i^2 ddphi_A + g_i F_tip.
    """

    freq_hz: np.ndarray
    omega: np.ndarray
    kappa: np.ndarray
    tip_force_gain: np.ndarray
    psi: np.ndarray
    sigma: np.ndarray


def modal_set(beam: BeamParams, length_m: float, tip_mass_kg: float, n_modes: int) -> ModalSet:
    """The first ``n_modes`` bending modes at ladder length ``length_m`` (m) with tip mass (kg).

    Results are cached per (beam, length, tip mass, n_modes). Raises ValueError for a
    length the sections cannot form, a negative tip mass or n_modes out of 1..6.
    """
    length_m, tip_mass_kg = float(length_m), float(tip_mass_kg)
    shortest, longest = beam.section_length_m, beam.section_count * beam.section_length_m
    if not shortest <= length_m <= longest:
        raise ValueError(
            f"ladder length {length_m:g} m is outside what the {beam.section_count} sections of "
            f"{beam.section_length_m:g} m can form ({shortest:g} .. {longest:g} m)"
        )
    if not tip_mass_kg >= 0.0:
        raise ValueError(f"tip mass {tip_mass_kg:g} kg must be >= 0")
    if not 1 <= n_modes <= 6:
        raise ValueError(f"n_modes = {n_modes} must be in 1..6")
    return _modal_set_cached(beam, length_m, tip_mass_kg, int(n_modes))


@functools.lru_cache(maxsize=4096)
def _modal_set_cached(beam: BeamParams, length_m: float, tip_mass_kg: float, n_modes: int) -> ModalSet:
    stiffness, mass, rigid = _assemble(beam, length_m, tip_mass_kg)
    # Inverse problem M v = mu K v (mu = 1/omega^2) with Jacobi scaling: its largest
    # eigenvalues, the low modes, stay accurate however short an element is.
    scale = 1.0 / np.sqrt(np.diag(stiffness))
    dofs = len(scale)
    import scipy.linalg  # only when a beam is solved: not paid by verbs that never simulate

    mu, scaled_shapes = scipy.linalg.eigh(mass * np.outer(scale, scale), stiffness * np.outer(scale, scale),
                                          subset_by_index=[dofs - n_modes, dofs - 1])
    mu, scaled_shapes = mu[::-1], scaled_shapes[:, ::-1]
    eigenvalues = 1.0 / mu
    shapes = scale[:, None] * scaled_shapes / np.sqrt(mu)  # mass-normalised
    omega = np.sqrt(eigenvalues)
    # Free DOFs: [pivot rotation, w_1, theta_1, ..., w_N, theta_N]
    pivot_rotation, tip_deflection, tip_slope = shapes[0], shapes[-2], shapes[-1]
    participation = shapes.T @ mass @ rigid
    base_spring = beam.stiffness_scale * beam.base_spring_Nm_per_rad
    arrays = {
        "freq_hz": omega / (2.0 * np.pi),
        "omega": omega,
        "kappa": -tip_deflection * participation / eigenvalues,
        "tip_force_gain": tip_deflection**2,
        "psi": tip_slope / tip_deflection,
        "sigma": base_spring * pivot_rotation / tip_deflection,
    }
    for array in arrays.values():
        array.setflags(write=False)
    return ModalSet(**arrays)


def _node_positions(beam: BeamParams, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Node positions (m) and each section's start (m) along the ladder.

    Nodes sit at the section ends, except where one is closer than MIN_PIECE_M to the
    previous node or to the tip (section ends cross at L = 21, 23.6, 28, 36.75 m): that
    step then lies inside an element, whose integrals are exact.
    """
    count, section = beam.section_count, beam.section_length_m
    spacing = (length_m - section) / (count - 1) if count > 1 else 0.0
    starts = spacing * np.arange(count)
    breaks = [0.0]
    for position in np.unique(np.concatenate((starts, starts + section))):
        if position - breaks[-1] >= MIN_PIECE_M and length_m - position >= MIN_PIECE_M:
            breaks.append(float(position))
    breaks.append(length_m)
    nodes = [
        np.linspace(start, end, int(np.ceil((end - start) / MAX_ELEMENT_M)), endpoint=False)
        for start, end in zip(breaks[:-1], breaks[1:])
    ]
    return np.append(np.concatenate(nodes), length_m), starts


def _assemble(beam: BeamParams, length_m: float, tip_mass_kg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stiffness, mass and rigid-rotation influence vector over the free DOFs.

    Element integrals of EI N''N'' and mu N N are exact: 4-point Gauss on every piece
    of constant cross-section inside the element.
    """
    nodes, starts = _node_positions(beam, length_m)
    ends = starts + beam.section_length_m
    cuts = np.unique(np.concatenate((nodes, np.clip(np.concatenate((starts, ends)), 0.0, length_m))))
    low, high = cuts[:-1], cuts[1:]
    low, high = low[high - low > 1e-12], high[high - low > 1e-12]
    middle, half = 0.5 * (low + high), 0.5 * (high - low)
    element = np.clip(np.searchsorted(nodes, middle) - 1, 0, len(nodes) - 2)
    covers = (middle[:, None] >= starts) & (middle[:, None] <= ends)
    ei = covers @ np.array(beam.section_ei_Nm2())
    mass_per_length = covers @ (np.array(beam.section_masses_kg()) / beam.section_length_m)

    h = (nodes[1:] - nodes[:-1])[element][:, None]
    xi = (middle[:, None] + half[:, None] * _GAUSS_POINTS - nodes[element][:, None]) / h
    weight = half[:, None] * _GAUSS_WEIGHTS
    shape = np.stack([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                      3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)], axis=-1)
    curvature = np.stack([12 * xi - 6, h * (6 * xi - 4), 6 - 12 * xi, h * (6 * xi - 2)], axis=-1) / h[..., None] ** 2
    k_pieces = np.einsum("pq,pqi,pqj->pij", weight * ei[:, None], curvature, curvature)
    m_pieces = np.einsum("pq,pqi,pqj->pij", weight * mass_per_length[:, None], shape, shape)

    dofs = 2 * len(nodes)
    index = 2 * element[:, None] + np.arange(4)
    flat_index = (index[:, :, None] * dofs + index[:, None, :]).ravel()
    stiffness = np.bincount(flat_index, k_pieces.ravel(), dofs * dofs).reshape(dofs, dofs)
    mass = np.bincount(flat_index, m_pieces.ravel(), dofs * dofs).reshape(dofs, dofs)
    stiffness[1, 1] += beam.stiffness_scale * beam.base_spring_Nm_per_rad
    mass[-2, -2] += tip_mass_kg
    rigid = np.empty(dofs)
    rigid[0::2], rigid[1::2] = nodes, 1.0
    free = slice(1, None)  # the pivot's deflection is fixed
    return stiffness[free, free], mass[free, free], rigid[free]
