"""tools.core.metrics on sampled records (peak_of, residual_of): the same figures as on a run."""
from __future__ import annotations

import numpy as np
import pytest

from tools.core import metrics
from tools.core.loop import simulate
from tools.core.scenario import Scenario

SHORT = Scenario(length_m=30.0, payload_kg=100.0, lever="raise_full")


def test_record_metrics_give_the_run_metrics():
    run = simulate(SHORT)
    stop_s = metrics.reference_stop_time(run)
    assert metrics.peak_of(run.v) == metrics.peak(run)
    assert metrics.residual_of(run.t, run.v, stop_s) == metrics.residual(run)
    assert metrics.residual_of(run.t, run.v, stop_s + 1.0) == metrics.residual(run, delay_s=1.0)


def test_residual_of_a_record_takes_the_sway_from_the_instant_on():
    t = np.arange(5) * 0.01
    sway = np.array([0.0, -4.0, 1.0, -2.0, 0.5])
    assert metrics.peak_of(sway) == 4.0
    assert metrics.residual_of(t, sway, 0.02) == 2.0
    assert metrics.residual_of(t, sway, 0.04) == 0.5  # the last sample, at the instant (to 1e-9 s)


def test_a_record_that_ends_before_the_instant_has_no_residual():
    t = np.arange(5) * 0.01
    with pytest.raises(ValueError, match=r"the run ends at 0.04 s, before 0.05 s"):
        metrics.residual_of(t, np.zeros(5), 0.05)
