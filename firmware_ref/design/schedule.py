"""Gain schedule: coefficient tables over (ladder length, payload) and over angle.

Breakpoints sit on the *raw* bus integers at a power-of-two spacing (length: mm,
payload: 0.1 kg, angle: 0.001 deg), so the fixed-point firmware finds the cell with
a shift and the fraction in the low bits. Outside the grid the tables clamp.
Every scheduled coefficient is interpolated bilinearly every cycle, the discrete
observer matrices included: no matrix exponential or pole placement at run time.

:func:`design_node` (design time) turns the beam's modal numbers at one node into
the coefficients; ``tools/tables/design.py`` evaluates the beam model at every node and
writes ``firmware_ref/generated/design_schedule.py``. All values there are
*derived* from the plant model (ladder-notes.md section 3), not measured: replace
the plant parameter file and regenerate to use identified values.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import ModuleType

from firmware_ref.design.adaptation import BAND_COEFFICIENTS, band_coefficients
from firmware_ref.design.flatness import design_k3
from firmware_ref.design.choices import OBSERVER_VARIANTS, ObserverVariant
from firmware_ref.design.observer import ModalNumbers, design_discrete_observer

#: overtone model clamp (derived): above this the mode-1 model runs at this frequency,
#: so it can be sampled at Ts = 10 ms (10 samples a period) and the schedule is
#: continuous in L
OVERTONE_MODEL_MAX_HZ = 10.0

#: grid spacings as powers of two of the raw units (derived): 2048 mm, 102.4 kg, 4.096 deg
LENGTH_SHIFT = 11
PAYLOAD_SHIFT = 10
ANGLE_SHIFT = 12
#: the committed position keeps this far from the end stops (derived)
END_STOP_MARGIN_DEG = 1.0
#: reference velocity at full lever / the rate the valve can give at that angle
#: (derived: the feedforward's overshoot over the cruise is up to 8.7 % at 53.2 m)
CRUISE_MARGIN = 0.9
#: error poles of the actuator model's encoder correction (1/s, derived)
ACTUATOR_MODEL_POLES_RAD_S = (25.0, 25.0)

#: coefficients shared by both observer variants, in table order
SHARED_COEFFICIENTS = (
    "inv_w0_sq",             # 1/w0^2 (s^2)
    "kappa0",                # v0 per rad/s^2 of ddphi_A (m s^2); v0_ref = kappa0 z3_ref
    "inv_l_eff",             # 1/L_eff = -1/(kappa0 w0^2) (1/m)
    "k3",                    # feedback gain on the z3 error (1/s^2)
    "strain_to_deflection",  # m of v0 per unit of the strain signal
    "gyro_to_rate",          # 1/psi0: m/s of dv0 per rad/s of gyro-minus-dphi (m/rad)
    "ff_damping",            # 2 D0 / w0: the feedforward's damping term (s; flatness.feedforward_rate)
    "ad00", "ad01", "ad10", "ad11",  # ZOH mode-0 block (1, s, 1/s, 1)
    "ad22", "ad23", "ad32", "ad33",  # ZOH mode-1 block
    "bd0", "bd1", "bd2", "bd3",      # ZOH input column (m, m/s per rad/s^2)
    *BAND_COEFFICIENTS,              # the strain-gain estimate's band filter (adaptation.py; 1)
)
#: coefficients of one observer variant, in table order
VARIANT_COEFFICIENTS = (
    "c_sigma",  # strain row: v0 + c_sigma v1
    "c_psi",    # gyro row: dv0 + c_psi dv1 + offset
    "m00", "m01", "m10", "m11", "m20", "m21", "m30", "m31", "m40", "m41",  # gain 5x2
)


@dataclass(frozen=True)
class Axis:
    """Breakpoints ``origin_raw + i * 2**shift`` (i < count) on a raw integer axis."""

    origin_raw: int
    shift: int
    count: int

    def node_raw(self, index: int) -> int:
        return self.origin_raw + (index << self.shift)

    def locate(self, raw: float) -> tuple[int, float]:
        """(cell index, fraction in [0, 1]) of ``raw``, clamped to the grid."""
        position = (raw - self.origin_raw) / (1 << self.shift)
        if position <= 0.0:
            return 0, 0.0
        if position >= self.count - 1:
            return self.count - 2, 1.0
        index = int(position)
        return index, position - index


@dataclass(frozen=True)
class NodeInputs:
    """The beam's two modes at one (L, tip mass): omega (rad/s), damping (1),
    kappa (m s^2), psi (1/m), sigma (N m/m), mode 0 first."""

    omega: tuple[float, float]
    damping: tuple[float, float]
    kappa: tuple[float, float]
    psi: tuple[float, float]
    sigma: tuple[float, float]


def design_node(inputs: NodeInputs, tau_s: float, strain_per_moment: float, ts_s: float) -> dict[str, float]:
    """All scheduled coefficients at one node (design time).

    ``strain_per_moment``: strain-signal units per N m of base bending moment.
    Returns {name: value} for SHARED_COEFFICIENTS and ``<variant>.<name>`` for each
    variant's VARIANT_COEFFICIENTS.
    """
    w0, w1 = inputs.omega
    numbers = ModalNumbers(
        omega=(w0, min(w1, 2.0 * math.pi * OVERTONE_MODEL_MAX_HZ)),
        damping=inputs.damping,
        kappa=inputs.kappa,
        psi_ratio=inputs.psi[1] / inputs.psi[0],
        sigma_ratio=inputs.sigma[1] / inputs.sigma[0],
    )
    kappa0 = inputs.kappa[0]
    values = {
        "inv_w0_sq": 1.0 / (w0 * w0),
        "kappa0": kappa0,
        "inv_l_eff": -1.0 / (kappa0 * w0 * w0),
        "k3": design_k3(w0, tau_s),
        "strain_to_deflection": 1.0 / (strain_per_moment * inputs.sigma[0]),
        "gyro_to_rate": 1.0 / inputs.psi[0],
        "ff_damping": 2.0 * inputs.damping[0] / w0,
        **band_coefficients(w0, numbers.omega[1], ts_s),
    }
    for variant in OBSERVER_VARIANTS:
        observer = design_discrete_observer(numbers, variant, ts_s)
        ad, bd, c, m = observer.ad, observer.bd, observer.c, observer.m
        if variant == OBSERVER_VARIANTS[0]:
            values.update({f"ad{i}{j}": float(ad[i, j]) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1),
                                                                       (2, 2), (2, 3), (3, 2), (3, 3))})
            values.update({f"bd{i}": float(bd[i]) for i in range(4)})
        values[f"{variant}.c_sigma"] = float(c[0, 2])
        values[f"{variant}.c_psi"] = float(c[1, 3])
        values.update({f"{variant}.m{i}{j}": float(m[i, j]) for i in range(5) for j in range(2)})
    return values


def cruise_fraction(ka_rad_s: float, max_rate_rad_s: float) -> float:
    """Reference rate at full lever over the max rate: CRUISE_MARGIN of what the
    valve can give at this k_A (rad/s per unit command), capped by the max rate."""
    return CRUISE_MARGIN * min(max_rate_rad_s, ka_rad_s) / max_rate_rad_s


def angle_window_rad(end_stop_min_deg: float, end_stop_max_deg: float) -> tuple[float, float]:
    """The window (rad) the committed position must stay in: the end stops minus the margin."""
    margin = math.radians(END_STOP_MARGIN_DEG)
    return math.radians(end_stop_min_deg) + margin, math.radians(end_stop_max_deg) - margin


class Schedule:
    """Run-time tables: bilinear over (length, payload), linear over angle.

    Built from a generated module (``firmware_ref.generated.design_schedule``);
    :meth:`coefficients` returns SHARED_COEFFICIENTS followed by the variant's
    VARIANT_COEFFICIENTS as plain floats.
    """

    def __init__(self, module: ModuleType) -> None:
        if tuple(module.SHARED_COEFFICIENTS) != SHARED_COEFFICIENTS or \
                tuple(module.VARIANT_COEFFICIENTS) != VARIANT_COEFFICIENTS:
            raise ValueError(
                f"{module.__name__} was generated for other coefficient names: "
                "regenerate it with `ladder tables generate`"
            )
        self.length_axis = Axis(*module.LENGTH_AXIS)   # raw mm
        self.payload_axis = Axis(*module.PAYLOAD_AXIS)  # raw 0.1 kg
        self.angle_axis = Axis(*module.ANGLE_AXIS)      # raw 0.001 deg
        self.ts_s: float = module.TS_S
        self.tau_s: float = module.TAU_S
        self.max_rate_rad_s: float = module.MAX_RATE_RAD_S
        self.angle_window_rad: tuple[float, float] = tuple(module.ANGLE_WINDOW_RAD)
        self.actuator_model_gains: tuple[float, float] = tuple(module.ACTUATOR_MODEL_GAINS)
        self.ka_rad_s: tuple[float, ...] = tuple(module.KA_RAD_S)
        self.cruise_fraction: tuple[float, ...] = tuple(module.CRUISE_FRACTION)
        n_payload = self.payload_axis.count
        self._nodes = {
            variant: [
                [tuple(shared) + tuple(own) for shared, own in zip(
                    module.NODES_SHARED[i * n_payload:(i + 1) * n_payload],
                    module.NODES_VARIANT[variant][i * n_payload:(i + 1) * n_payload])]
                for i in range(self.length_axis.count)
            ]
            for variant in OBSERVER_VARIANTS
        }

    def coefficients(self, length_m: float, payload_kg: float, variant: ObserverVariant) -> list[float]:
        """Bilinear interpolation at (length_m, payload_kg) of every coefficient."""
        i, fi = self.length_axis.locate(length_m * 1000.0)
        j, fj = self.payload_axis.locate(payload_kg * 10.0)
        rows = self._nodes[variant]
        n00, n01, n10, n11 = rows[i][j], rows[i][j + 1], rows[i + 1][j], rows[i + 1][j + 1]
        w00, w01, w10, w11 = (1 - fi) * (1 - fj), (1 - fi) * fj, fi * (1 - fj), fi * fj
        return [w00 * a + w01 * b + w10 * c + w11 * d for a, b, c, d in zip(n00, n01, n10, n11)]

    def ka_at(self, angle_rad: float) -> float:
        """k_A (rad/s per unit command) at ``angle_rad``."""
        return _interpolate(self.ka_rad_s, self.angle_axis.locate(angle_rad * _RAD_TO_MDEG))

    def cruise_at(self, angle_rad: float) -> float:
        """Cruise fraction (reference rate at full lever / max rate) at ``angle_rad``."""
        return _interpolate(self.cruise_fraction, self.angle_axis.locate(angle_rad * _RAD_TO_MDEG))


_RAD_TO_MDEG = 180_000.0 / math.pi


def _interpolate(table: tuple[float, ...], cell: tuple[int, float]) -> float:
    index, fraction = cell
    return table[index] + fraction * (table[index + 1] - table[index])


@functools.lru_cache(maxsize=1)
def load_default() -> Schedule:
    """The committed schedule (firmware_ref/generated/design_schedule.py), loaded once."""
    from firmware_ref.generated import design_schedule

    return Schedule(design_schedule)
