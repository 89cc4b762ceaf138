"""On-line estimate of the strain gauge's sensitivity, and the schedule scaled by it (issue 15;
docs/controller.md section 5, "On-line adaptation").

A stiffness factor k moves the strain gauge's sensitivity by k (base moment per tip deflection) and
leaves the gyro's alone, so the strain gauge's mode-0 content, differentiated, over the gyro's
(both in deflection units: m/s) is k. Per cycle, on the raw sensors converted by the tables:

- a = the backward difference over Ts of ``strain - c_sigma v1`` (m/s), b = the mean of the last two
  ``gyro * gyro_to_rate - c_psi dv1`` (m/s) less the encoder angle's backward difference over Ts
  times gyro_to_rate (the ladder's own rate) and less the first cycle's gyro (its offset's start): both
  at t - Ts/2, and both less the overtone's forced part (v1, dv1 from the mode-1 model driven by the
  actuator model's acceleration, without correction: the observer's estimate would depend on g);
- each through the same filter around the model's f0: a notch at the model's f1 (quality
  NOTCH_Q), a Butterworth high-pass at BAND[0] f0 (2nd order) and two Butterworth low-pass sections
  at BAND[1] f0 (4th order); bilinear with prewarping, coefficients per schedule node
  (:func:`band_coefficients`, interpolated like the other coefficients);
- g = (sum(a b) + w) / (sum(b b) + w), the sums with an exponential forgetting of FORGETTING_S, w
  a prior towards g = 1 worth PRIOR_S seconds of the minimum excitation (MIN_RATE_RMS_M_S^2 PRIOR_S
  / Ts); g stays 1 until sum(b b) reaches MIN_RATE_RMS_M_S^2 / (1 - forgetting factor) (the
  band-passed rate's RMS over the forgetting time), and is clipped to GAIN_RANGE;
- a scheduled 1/w0^2 more than RESET_INV_W0_SQ off the one of the last reset (a new length or
  load) resets g to 1 and the sums to 0; the filters keep their state.

The controller divides the strain gauge by g and takes g for the stiffness factor: 1/w0^2 and
kappa0 times 1/g, the observer's two modes at w^2 g (:func:`stiffened`). The fixed-point cycle
(``firmware_ref/fixed/cycle.py``) computes the same in integers.
"""
from __future__ import annotations

import math

#: band-pass corners, as fractions of the model's f0
BAND = (0.7, 1.3)
#: quality of the notch at the model's f1 (the overtone, which the two sensors weigh differently)
NOTCH_Q = 1.0
#: forgetting time of the least squares (s)
FORGETTING_S = 3.0
#: weight of the prior g = 1, in seconds of the minimum excitation MIN_RATE_RMS_M_S (s)
PRIOR_S = 10.0
#: relative change of the scheduled 1/w0^2 that resets the estimate (a new length or load: 2 % of f0)
RESET_INV_W0_SQ = 0.04
#: the gain stays 1 until the band-passed rate has this RMS over the forgetting time (m/s)
MIN_RATE_RMS_M_S = 0.005
#: the estimate's clip (strain sensitivity over the model's)
GAIN_RANGE = (0.8, 1.25)

#: the filter sections in chain order, and the coefficients of each (b2 = b0 for all three)
SECTIONS = ("notch", "high", "low")
SECTION_COEFFICIENTS = ("b0", "b1", "p1", "p2")
#: the schedule's names of the band filter's coefficients (schedule.SHARED_COEFFICIENTS)
BAND_COEFFICIENTS = tuple(f"band_{section}_{name}" for section in SECTIONS for name in SECTION_COEFFICIENTS)
#: the chain: the notch, the high-pass and the low-pass twice (indices into SECTIONS)
CHAIN = (0, 1, 2, 2)


def forgetting_factor(ts_s: float) -> float:
    """exp(-Ts / FORGETTING_S): the sums' weight per cycle."""
    return math.exp(-ts_s / FORGETTING_S)


def prior_weight(ts_s: float) -> float:
    """w = MIN_RATE_RMS_M_S^2 PRIOR_S / Ts ((m/s)^2): the prior's weight in both sums."""
    return MIN_RATE_RMS_M_S ** 2 * PRIOR_S / ts_s


def excitation_threshold(ts_s: float) -> float:
    """The sum(b b) ((m/s)^2) from which g leaves 1."""
    return MIN_RATE_RMS_M_S ** 2 / (1.0 - forgetting_factor(ts_s))


def band_coefficients(w0_rad_s: float, w1_rad_s: float, ts_s: float) -> dict[str, float]:
    """The band filter's sections at one schedule node: {BAND_COEFFICIENTS name: value}. Each
    section y = b0 x + s1, s1' = b1 x + p1 y + s2, s2' = b0 x + p2 y (p1 = -a1, p2 = -a2);
    w0, w1: the model's mode frequencies (rad/s; w1 the observer's, clamped), ts_s: Ts (s)."""
    values: dict[str, float] = {}
    w = w1_rad_s * ts_s
    alpha = math.sin(w) / (2.0 * NOTCH_Q)
    norm = 1.0 / (1.0 + alpha)
    sections = {"notch": (norm, -2.0 * math.cos(w) * norm, 2.0 * math.cos(w) * norm, -(1.0 - alpha) * norm)}
    for section, corner, high in (("high", BAND[0], True), ("low", BAND[1], False)):
        k = math.tan(0.5 * corner * w0_rad_s * ts_s)
        norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
        b0 = norm if high else k * k * norm
        sections[section] = (b0, -2.0 * b0 if high else 2.0 * b0, -2.0 * (k * k - 1.0) * norm,
                             -(1.0 - math.sqrt(2.0) * k + k * k) * norm)
    for section in SECTIONS:
        values.update({f"band_{section}_{name}": value
                       for name, value in zip(SECTION_COEFFICIENTS, sections[section])})
    return values


def stiffened(ad_00: float, ad_10: float, gain: float) -> tuple[float, float]:
    """A mode's ZOH block [[ad_00, ad_01], [ad_10, ad_11]] (position m, rate m/s; Ts a cycle) with
    its w^2 times ``gain`` (a stiffness factor: the frequency by sqrt(gain)), to first order in w Ts:
    the -w^2 Ts^2 / 2 of ad_00 and the -w^2 Ts of ad_10 scale by gain; ad_01, ad_11 (the damping's
    change, of order D w Ts) and the input's column (inertial) stay. Returns (ad_00, ad_10)."""
    return 1.0 - gain * (1.0 - ad_00), gain * ad_10


class StrainGainEstimator:
    """The strain gauge's sensitivity relative to the tables' (dimensionless), once per cycle."""

    def __init__(self, ts_s: float) -> None:
        self._ts = ts_s
        self._forget = forgetting_factor(ts_s)
        self._prior = prior_weight(ts_s)
        self._threshold = excitation_threshold(ts_s)
        self._a_states = [0.0] * (2 * len(CHAIN))
        self._b_states = [0.0] * (2 * len(CHAIN))
        self._inv_w0_sq_at_reset = 0.0
        self._primed = False
        self._strain = self._gyro = self._gyro_first = self._angle = 0.0
        self._sab = self._sbb = 0.0
        self.gain = 1.0

    def update(self, strain_m: float, gyro_m_s: float, angle_rad: float, gyro_to_rate: float, inv_w0_sq: float,
               band: list[float]) -> float:
        """strain_m: the strain gauge by the tables less c_sigma v1 (m); gyro_m_s: the gyro in
        deflection units less c_psi dv1 (m/s, the ladder's rate not taken out); angle_rad: the encoder
        angle (rad), its difference converted by gyro_to_rate (m/rad: the scheduled coefficient moves
        with the length reading's noise, so the difference is converted, not the angle);
        inv_w0_sq: the scheduled 1/w0^2 (s^2); band: the scheduled BAND_COEFFICIENTS. Returns the new
        gain. The first call only takes the samples."""
        if abs(inv_w0_sq - self._inv_w0_sq_at_reset) > RESET_INV_W0_SQ * self._inv_w0_sq_at_reset:
            self._inv_w0_sq_at_reset = inv_w0_sq
            self._sab = self._sbb = 0.0
            self.gain = 1.0
        if not self._primed:
            self._primed = True
            self._strain, self._gyro, self._gyro_first, self._angle = strain_m, gyro_m_s, gyro_m_s, angle_rad
            return self.gain
        a_in = (strain_m - self._strain) / self._ts
        b_in = 0.5 * (gyro_m_s + self._gyro) - (angle_rad - self._angle) * gyro_to_rate / self._ts - self._gyro_first
        self._strain, self._gyro, self._angle = strain_m, gyro_m_s, angle_rad
        a = _filtered(self._a_states, band, a_in)
        b = _filtered(self._b_states, band, b_in)
        self._sab = self._forget * self._sab + a * b
        self._sbb = self._forget * self._sbb + b * b
        if self._sbb >= self._threshold:
            ratio = (self._sab + self._prior) / (self._sbb + self._prior)
            self.gain = max(GAIN_RANGE[0], min(GAIN_RANGE[1], ratio))
        return self.gain


def _filtered(states: list[float], band: list[float], x: float) -> float:
    """x through the CHAIN's sections (direct form II transposed; ``states`` two a section)."""
    for index, section in enumerate(CHAIN):
        b0, b1, p1, p2 = band[4 * section:4 * section + 4]
        s1, s2 = states[2 * index], states[2 * index + 1]
        y = b0 * x + s1
        states[2 * index] = b1 * x + p1 * y + s2
        states[2 * index + 1] = b0 * x + p2 * y
        x = y
    return x
