"""On-line estimate of the strain gauge's sensitivity (a design study, issue 15; docs/controller.md
section 5, "On-line adaptation (study)").

A stiffness factor k moves the strain gauge's sensitivity by k (base moment per tip deflection) and
leaves the gyro's alone, so the strain gauge's mode-0 content, differentiated, over the gyro's
(both in deflection units: m and m/s) is k. Both signals, with the overtone's forced part taken out
by the caller (``c_sigma v1`` of the strain, ``c_psi dv1`` of the gyro, v1 from the mode-1 model
driven by the actuator model's acceleration without correction: not the observer's estimate, which
depends on the gain), go through the same filter around the model's f0 (a notch at the model's f1,
a Butterworth high-pass, 2nd order, whose double zero at DC also removes the gyro's offset, and a
4th-order low-pass; bilinear with prewarping). The strain's is differentiated
(backward difference over Ts), the gyro's averaged over the same two samples (both at t - Ts/2),
less the encoder angle's difference (the ladder's own rate: the actuator model's rate is 30 % of
the sway's rate off in that band, measured at 40 m).
The gain is their least-squares ratio with an exponential forgetting of FORGETTING_S, regularized
towards 1 by a prior of PRIOR_S seconds of the minimum excitation (``(sum(ab) + w) / (sum(bb) + w)``,
w = MIN_RATE_RMS_M_S^2 PRIOR_S / Ts: the first seconds of a sway, whose band-passed ratio was
measured 0.75-0.96 on the nominal plant at 40 m, move it little; a sway of 0.1 m/s RMS in the band
sums to 120 w, biased by under 1 % of its distance to 1); it is 1 until the gyro's
band-passed RMS reaches MIN_RATE_RMS_M_S, and clipped to GAIN_RANGE. A change of the model's f0 by
more than RESET_F0 (a new length or load) resets it to 1 and its sums to 0.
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
#: relative change of the model's f0 that resets the estimate (a new length or load)
RESET_F0 = 0.02
#: the gain stays 1 until the band-passed gyro (deflection rate) has this RMS over the forgetting time (m/s)
MIN_RATE_RMS_M_S = 0.005
#: the estimate's clip (strain sensitivity over the model's)
GAIN_RANGE = (0.8, 1.25)


def stiffened(ad_00: float, ad_10: float, gain: float) -> tuple[float, float]:
    """A mode's ZOH block [[ad_00, ad_01], [ad_10, ad_11]] (position m, rate m/s; Ts a cycle) with
    its w^2 times ``gain`` (a stiffness factor: the frequency by sqrt(gain)), to first order in w Ts:
    the -w^2 Ts^2 / 2 of ad_00 and the -w^2 Ts of ad_10 scale by gain; ad_01, ad_11 (the damping's
    change, of order D w Ts) and the input's column (inertial) stay. Returns (ad_00, ad_10)."""
    return 1.0 - gain * (1.0 - ad_00), gain * ad_10


class _Biquad:
    """One 2nd-order section, direct form II transposed; ``design`` keeps the state."""

    def __init__(self) -> None:
        self._b = self._a = (0.0, 0.0, 0.0)
        self._s1 = self._s2 = 0.0

    def design(self, corner_hz: float, ts_s: float, high: bool) -> None:
        """Butterworth (Q = 1/sqrt(2)) low- or high-pass at corner_hz (Hz), sample time ts_s (s)."""
        k = math.tan(math.pi * corner_hz * ts_s)
        norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
        b0 = norm if high else k * k * norm
        self._b = (b0, -2.0 * b0 if high else 2.0 * b0, b0)
        self._a = (1.0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm)

    def design_notch(self, centre_hz: float, ts_s: float) -> None:
        """Notch at centre_hz (Hz), quality NOTCH_Q, sample time ts_s (s)."""
        w = 2.0 * math.pi * centre_hz * ts_s
        alpha = math.sin(w) / (2.0 * NOTCH_Q)
        norm = 1.0 / (1.0 + alpha)
        self._b = (norm, -2.0 * math.cos(w) * norm, norm)
        self._a = (1.0, -2.0 * math.cos(w) * norm, (1.0 - alpha) * norm)

    def step(self, x: float) -> float:
        b0, b1, b2 = self._b
        _, a1, a2 = self._a
        y = b0 * x + self._s1
        self._s1 = b1 * x - a1 * y + self._s2
        self._s2 = b2 * x - a2 * y
        return y


class StrainGainEstimator:
    """The strain gauge's sensitivity relative to the tables' (dimensionless), once per cycle."""

    def __init__(self, ts_s: float) -> None:
        self._ts = ts_s
        self._forget = math.exp(-ts_s / FORGETTING_S)
        self._strain = (_Biquad(), _Biquad(), _Biquad(), _Biquad())
        self._rate = (_Biquad(), _Biquad(), _Biquad(), _Biquad())
        self._angle = (_Biquad(), _Biquad(), _Biquad(), _Biquad())
        self._tuned: tuple[float, float] | None = None
        self._f0_at_reset = 0.0
        self._last_strain = self._last_rate = self._last_angle = 0.0
        self._first: tuple[float, float, float] | None = None
        self._sab = self._sbb = 0.0
        self._prior = MIN_RATE_RMS_M_S ** 2 * PRIOR_S / ts_s
        self.gain = 1.0

    def tune(self, f0_hz: float, f1_hz: float) -> None:
        """Band-pass around the model's f0 (Hz), notch at its f1 (Hz); the filters keep their state.
        An f0 more than RESET_F0 off the one of the last reset (or the first) resets the gain to 1."""
        if (f0_hz, f1_hz) == self._tuned:
            return
        self._tuned = (f0_hz, f1_hz)
        if abs(f0_hz - self._f0_at_reset) > RESET_F0 * f0_hz:
            self._f0_at_reset = f0_hz
            self._sab = self._sbb = 0.0
            self.gain = 1.0
        for notch, high_pass, *low_passes in (self._strain, self._rate, self._angle):
            notch.design_notch(f1_hz, self._ts)
            high_pass.design(BAND[0] * f0_hz, self._ts, True)
            for low_pass in low_passes:
                low_pass.design(BAND[1] * f0_hz, self._ts, False)

    def update(self, strain_m: float, gyro_m_s: float, angle_m: float) -> float:
        """strain_m: the strain gauge's mode-0 deflection by the tables (m); gyro_m_s: the gyro's
        mode-0 rate in deflection units (m/s, the ladder's rate not taken out); angle_m: the encoder
        angle in the same units (m; its difference is the ladder's rate, without the actuator model's
        error). Returns the new gain. The first cycle's values are the filters' rest (no start-up
        transient of the static deflection or the angle)."""
        if self._first is None:
            self._first = (strain_m, gyro_m_s, angle_m)
        strain0, gyro0, angle0 = self._first
        strain = self._filtered(self._strain, strain_m - strain0)
        rate = self._filtered(self._rate, gyro_m_s - gyro0)
        angle = self._filtered(self._angle, angle_m - angle0)
        a = (strain - self._last_strain) / self._ts
        b = 0.5 * (rate + self._last_rate) - (angle - self._last_angle) / self._ts
        self._last_strain, self._last_rate, self._last_angle = strain, rate, angle
        self._sab = self._forget * self._sab + a * b
        self._sbb = self._forget * self._sbb + b * b
        if self._sbb * (1.0 - self._forget) >= MIN_RATE_RMS_M_S ** 2:
            ratio = (self._sab + self._prior) / (self._sbb + self._prior)
            self.gain = max(GAIN_RANGE[0], min(GAIN_RANGE[1], ratio))
        return self.gain

    @staticmethod
    def _filtered(sections: tuple[_Biquad, ...], x: float) -> float:
        for section in sections:
            x = section.step(x)
        return x
