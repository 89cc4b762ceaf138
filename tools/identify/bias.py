"""The gyro bias at rest: the mean gyro reading while the valve is at rest at the start."""
from __future__ import annotations

import math

import numpy as np

from tools.identify.estimate import Estimate
from tools.identify.signals import Recording


def gyro_bias(recording: Recording) -> Estimate:
    """The gyro bias (rad/s) from the rest at the recording's start (the ladder still): the
    mean reading, its standard error from the readings' spread (a recording that passed
    :meth:`Recording.checked`: at least MIN_REST_S at rest)."""
    rest = recording.rest_samples()
    readings = recording.gyro_rad_s[:rest]
    return Estimate(float(np.mean(readings)), float(np.std(readings, ddof=1)) / math.sqrt(rest))
