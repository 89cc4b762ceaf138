"""The on-line strain-gain estimate (firmware_ref/design/adaptation.py, a design study)."""
from __future__ import annotations

import math

import pytest

from firmware_ref.design.adaptation import GAIN_RANGE, StrainGainEstimator
from firmware_ref.design.controller import ControllerConfig

TS = 0.01
F0, F1 = 0.5, 3.0


def _converged_gain(sensitivity: float, overtone_m: float = 0.0, seconds: float = 30.0) -> float:
    """Sway at F0 (0.05 m), an overtone at F1 weighed -2 by the strain gauge and 4 by the gyro, the
    ladder turning at 0.01 rad/s plus an offset of the gyro; returns the estimate at the end."""
    estimator = StrainGainEstimator(TS)
    estimator.tune(F0, F1)
    w0, w1 = 2 * math.pi * F0, 2 * math.pi * F1
    for k in range(int(seconds / TS)):
        t = k * TS
        v0, dv0 = 0.05 * math.sin(w0 * t), 0.05 * w0 * math.cos(w0 * t)
        v1, dv1 = overtone_m * math.sin(w1 * t), overtone_m * w1 * math.cos(w1 * t)
        angle_m, rate_m_s = 30.0 * (1.0 + 0.01 * t), 30.0 * 0.01
        estimator.update(sensitivity * (0.3 + v0 - 2.0 * v1), rate_m_s + dv0 + 4.0 * dv1 + 0.1, angle_m)
    return estimator.gain


@pytest.mark.parametrize("sensitivity", [0.9, 1.0, 1.1])
def test_the_estimate_converges_to_the_strain_gauges_sensitivity(sensitivity: float) -> None:
    assert _converged_gain(sensitivity) == pytest.approx(sensitivity, rel=2e-3)


def test_an_overtone_biases_it_little() -> None:
    """5 mm at F1: the gyro's overtone rate is 2.4x the sway's; measured bias -0.6 %."""
    assert _converged_gain(1.1, overtone_m=0.005) == pytest.approx(1.1, rel=1e-2)


def test_it_is_one_until_there_is_sway_and_clipped_beyond() -> None:
    assert StrainGainEstimator(TS).gain == 1.0
    assert _converged_gain(2.0) == GAIN_RANGE[1]


def test_the_schedule_adaptation_needs_the_strain_gain() -> None:
    with pytest.raises(ValueError, match="adapt_strain_gain"):
        ControllerConfig(adapt_schedule=True)
