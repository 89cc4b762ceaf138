"""The on-line strain-gain estimate (firmware_ref/design/adaptation.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from firmware_ref.design.adaptation import (BAND_COEFFICIENTS, GAIN_RANGE, RESET_INV_W0_SQ, StrainGainEstimator,
                                            band_coefficients, stiffened)

TS = 0.01
F0, F1 = 0.5, 3.0
W0, W1 = 2 * math.pi * F0, 2 * math.pi * F1
INV_W0_SQ = 1.0 / W0**2
BAND = [band_coefficients(W0, W1, TS)[name] for name in BAND_COEFFICIENTS]


def _converged_gain(sensitivity: float, overtone_m: float = 0.0, seconds: float = 30.0,
                    estimator: StrainGainEstimator | None = None) -> float:
    """Sway at F0 (0.05 m), an overtone at F1 weighed -2 by the strain gauge and 4 by the gyro, the
    ladder turning at 0.01 rad/s plus an offset of the gyro; returns the estimate at the end."""
    if estimator is None:
        estimator = StrainGainEstimator(TS)
    w0, w1 = W0, W1
    for k in range(int(seconds / TS)):
        t = k * TS
        v0, dv0 = 0.05 * math.sin(w0 * t), 0.05 * w0 * math.cos(w0 * t)
        v1, dv1 = overtone_m * math.sin(w1 * t), overtone_m * w1 * math.cos(w1 * t)
        angle_rad, rate_m_s = 1.0 + 0.01 * t, 30.0 * 0.01  # 30 m/rad: the gyro_to_rate
        estimator.update(sensitivity * (0.3 + v0 - 2.0 * v1), rate_m_s + dv0 + 4.0 * dv1 + 0.1, angle_rad, 30.0,
                         INV_W0_SQ, BAND)
    return estimator.gain


@pytest.mark.parametrize("sensitivity", [0.9, 1.0, 1.1])
def test_the_estimate_converges_to_the_strain_gauges_sensitivity(sensitivity: float) -> None:
    assert _converged_gain(sensitivity) == pytest.approx(sensitivity, rel=2e-3)


def test_an_overtone_biases_it_little() -> None:
    """5 mm at F1: the gyro's overtone rate is 2.4x the sway's; measured bias -0.6 %."""
    assert _converged_gain(1.1, overtone_m=0.005) == pytest.approx(1.1, rel=1e-2)


def _gain_after_onset(sway_m: float, seconds: float, sensitivity: float = 0.9) -> float:
    """A sway at F0 growing from rest to sway_m over 1 s, the ladder at rest; the estimate after ``seconds``."""
    estimator = StrainGainEstimator(TS)
    w0 = W0
    for k in range(int(seconds / TS)):
        t = k * TS
        ramp, slope = min(1.0, t), (1.0 if t < 1.0 else 0.0)
        v0 = sway_m * ramp * math.sin(w0 * t)
        dv0 = sway_m * (slope * math.sin(w0 * t) + ramp * w0 * math.cos(w0 * t))
        estimator.update(sensitivity * v0, dv0, 0.0, 30.0, INV_W0_SQ, BAND)
    return estimator.gain


def test_the_prior_holds_a_weak_sway_near_one_and_yields_to_a_strong_one() -> None:
    """The same 4 s of onset at 0.9: 6 mm of sway moves the estimate less than 50 mm (the prior's
    weight is fixed, the sums grow with the square of the sway); 50 mm is within 1 % of 0.9."""
    weak, strong = _gain_after_onset(0.006, 4.0), _gain_after_onset(0.05, 4.0)
    assert 0.9 < strong < weak < 1.0
    assert strong == pytest.approx(0.9, rel=1e-2)


def test_a_new_length_resets_it_to_one_a_small_change_does_not() -> None:
    estimator = StrainGainEstimator(TS)
    assert _converged_gain(0.9, estimator=estimator) == pytest.approx(0.9, rel=2e-3)
    # the length sensor's noise, a small load change: the gain stays (no excitation: it holds)
    assert estimator.update(0.0, 0.0, 0.0, 30.0, INV_W0_SQ * (1.0 + 0.5 * RESET_INV_W0_SQ), BAND) == \
        pytest.approx(0.9, rel=2e-3)
    # a new length: back to 1, and its sums went too (no excitation left to move it)
    assert estimator.update(0.0, 0.0, 0.0, 30.0, INV_W0_SQ * (1.0 + 2.0 * RESET_INV_W0_SQ), BAND) == 1.0
    assert estimator.update(0.0, 0.0, 0.0, 30.0, INV_W0_SQ * (1.0 + 2.0 * RESET_INV_W0_SQ), BAND) == 1.0


def test_it_is_one_until_there_is_sway_and_clipped_beyond() -> None:
    assert StrainGainEstimator(TS).gain == 1.0
    assert _converged_gain(2.0) == GAIN_RANGE[1]


def test_the_band_filter_passes_f0_and_stops_the_overtone_the_ladders_turn_and_dc() -> None:
    """The chain's gain (adaptation.CHAIN of band_coefficients) at f0 over 0.5 (0.66 measured), at f1 and at
    0.05 f0 (a slow turn) under 2 %, at DC 0."""
    def gain_at(freq_hz: float) -> float:
        z = np.exp(1j * 2 * math.pi * freq_hz * TS)
        total = 1.0
        for section in (0, 1, 2, 2):
            b0, b1, p1, p2 = BAND[4 * section:4 * section + 4]
            total *= (b0 + b1 / z + b0 / z**2) / (1.0 - p1 / z - p2 / z**2)
        return abs(total)

    assert 0.5 < gain_at(F0) <= 1.0
    assert gain_at(F1) < 0.02 and gain_at(0.05 * F0) < 0.02 and gain_at(1e-9) < 1e-9


def _zoh_block(freq_hz: float, damping: float) -> np.ndarray:
    omega = 2 * math.pi * freq_hz
    return expm(np.array([[0.0, 1.0], [-omega * omega, -2.0 * damping * omega]]) * TS)


def _frequency_hz(block: np.ndarray) -> float:
    return float(abs(np.angle(np.linalg.eigvals(block)[0]))) / (2 * math.pi * TS)


@pytest.mark.parametrize("freq_hz, damping, tolerance", [(0.5, 0.02, 1e-3), (3.0, 0.08, 1e-2), (10.0, 0.08, 5e-2)])
@pytest.mark.parametrize("gain", [0.9, 1.1])
def test_a_stiffened_block_moves_the_frequency_by_the_square_root(freq_hz: float, damping: float, tolerance: float,
                                                                   gain: float) -> None:
    """Against the exact ZOH block at sqrt(gain) f: the frequency within ``tolerance`` of its shift
    (f0 at 53.2 m, f1 at 40 m, the overtone clamp's 10 Hz)."""
    block = _zoh_block(freq_hz, damping)
    exact = _frequency_hz(_zoh_block(freq_hz * math.sqrt(gain), damping))
    approximate = block.copy()
    approximate[0, 0], approximate[1, 0] = stiffened(block[0, 0], block[1, 0], gain)
    assert abs(_frequency_hz(approximate) - exact) < tolerance * abs(exact - _frequency_hz(block))
    assert stiffened(block[0, 0], block[1, 0], 1.0) == (block[0, 0], block[1, 0])


def test_the_fixed_point_cycle_runs_the_design_models_chain() -> None:
    """The fixed-point cycle (and through its vectors the C twin) filters with the same sections in
    the same order, and its calibration resets at the design's relative change of 1/w0^2."""
    from firmware_ref.design.adaptation import CHAIN
    from firmware_ref.fixed import cycle
    from firmware_ref.fixed.calibration import DEFAULT

    assert cycle.BAND_CHAIN == CHAIN and cycle.N_BAND == len(BAND_COEFFICIENTS)
    assert DEFAULT.adapt_reset_fraction == round(1.0 / RESET_INV_W0_SQ)
