"""Trajectory generator: limits, exact consistency, rest, end stops (firmware_ref.design.trajectory)."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_ref.design.trajectory import TS_S, WINDOWS, TrajectoryGenerator

CRUISE = math.radians(3.0)
T1, T2, T3 = (n * TS_S for n in WINDOWS)
SETTLE_CYCLES = sum(WINDOWS)
LOW, HIGH = math.radians(-11.0), math.radians(74.0)


def run(commands: list[int], start_rad: float = math.radians(65.0), generator: TrajectoryGenerator | None = None):
    generator = generator or TrajectoryGenerator(CRUISE, LOW, HIGH)
    return generator, [generator.step(w, start_rad) for w in commands]


def test_full_lever_respects_velocity_acceleration_jerk_and_snap_limits():
    _, refs = run([1000] * 500 + [-1000] * 600 + [0] * 300)
    assert max(abs(r.z[1]) for r in refs) == pytest.approx(CRUISE, rel=1e-12)
    # acceleration limited to V / T1 even in the full reversal
    assert max(abs(r.z[2]) for r in refs) == pytest.approx(CRUISE / T1, rel=1e-9)
    assert min(r.z[2] for r in refs) == pytest.approx(-CRUISE / T1, rel=1e-9)
    # jerk and snap: V/(T1 T2) and V/(T1 T2 T3) from rest, twice that in the reversal
    start = refs[:400]
    assert max(abs(r.z[3]) for r in start) == pytest.approx(CRUISE / (T1 * T2), rel=1e-9)
    assert max(abs(r.nu) for r in start) == pytest.approx(CRUISE / (T1 * T2 * T3), rel=1e-9)
    assert max(abs(r.z[3]) for r in refs) <= 2 * CRUISE / (T1 * T2) * (1 + 1e-12)
    assert max(abs(r.nu) for r in refs) <= 2 * CRUISE / (T1 * T2 * T3) * (1 + 1e-12)


def test_reference_is_the_exact_integral_of_its_piecewise_constant_snap():
    _, refs = run([0] * 3 + [700] * 180 + [-300] * 90 + [0] * 200)
    h = TS_S
    moving = [(now, nxt) for now, nxt in zip(refs, refs[1:]) if not nxt.at_rest]  # at rest it re-anchors
    assert len(moving) > 400
    for now, nxt in moving:
        y, v, a, j = now.z
        s = now.nu
        assert nxt.z[3] == pytest.approx(j + h * s, abs=1e-12)
        assert nxt.z[2] == pytest.approx(a + h * j + h**2 / 2 * s, abs=1e-12)
        assert nxt.z[1] == pytest.approx(v + h * a + h**2 / 2 * j + h**3 / 6 * s, abs=1e-12)
        assert nxt.z[0] == pytest.approx(y + h * v + h**2 / 2 * a + h**3 / 6 * j + h**4 / 24 * s, abs=1e-12)
        g = h / 2
        expected_mid = (y + g * v + g**2 / 2 * a + g**3 / 6 * j + g**4 / 24 * s,
                        v + g * a + g**2 / 2 * j + g**3 / 6 * s, a + g * j + g**2 / 2 * s, j + g * s)
        assert now.z_mid == pytest.approx(expected_mid, abs=1e-12)


def test_comes_exactly_to_rest_at_the_committed_position_sum_of_windows_after_the_lever():
    generator, refs = run([1000] * 150)
    committed = generator.committed_position_rad()
    assert committed == pytest.approx(math.radians(65.0) + CRUISE * 1.5, rel=1e-12)
    idle = [generator.step(0, 0.0) for _ in range(SETTLE_CYCLES + 25)]
    moving = [not r.at_rest for r in idle]
    assert moving[:SETTLE_CYCLES] == [True] * SETTLE_CYCLES and not any(moving[SETTLE_CYCLES + 1:])
    rest = idle[-1]
    assert rest.z[1:] == (0.0, 0.0, 0.0) and rest.nu == 0.0
    # while at rest the generator re-anchors to the measured angle (here 0.0 was given)
    assert idle[SETTLE_CYCLES].z[0] == pytest.approx(committed, abs=1e-12)


def test_starts_at_rest_at_the_measured_angle():
    _, refs = run([0, 0], start_rad=0.5)
    assert refs[0].at_rest and refs[0].z == (0.5, 0.0, 0.0, 0.0)


def test_lever_beyond_full_scale_is_clipped_to_full_lever():
    _, big = run([5000] * 50)
    _, full = run([1000] * 50)
    assert [r.z for r in big] == [r.z for r in full]


@settings(max_examples=60, deadline=None)
@given(
    start_deg=st.floats(-11.0, 74.0),
    segments=st.lists(st.tuples(st.integers(-1000, 1000), st.integers(1, 400)), min_size=1, max_size=8),
)
def test_never_plans_past_an_end_stop_nor_beyond_the_derivative_limits(start_deg, segments):
    commands = [w for w, n in segments for _ in range(n)] + [0] * 180
    generator, refs = run(commands, start_rad=math.radians(start_deg))
    eps = 1e-9
    assert all(LOW - eps <= r.z[0] <= HIGH + eps for r in refs)
    for r in refs:
        assert abs(r.z[1]) <= CRUISE * (1 + eps) and abs(r.z[2]) <= CRUISE / 1.0 * (1 + eps)
        assert abs(r.z[3]) <= 2 * CRUISE / 0.5 * (1 + eps) and abs(r.nu) <= 4 * CRUISE / 0.125 * (1 + eps)
    assert LOW - eps <= generator.committed_position_rad() <= HIGH + eps


def test_from_outside_the_window_only_moves_back_in_are_allowed():
    outside = math.radians(74.5)
    _, refs = run([1000] * 20, start_rad=outside)
    assert all(r.command_raw == 0 for r in refs)
    _, refs = run([-1000] * 20, start_rad=outside)
    assert all(r.command_raw == -1000 for r in refs)


def test_rejects_bad_construction_arguments():
    with pytest.raises(ValueError, match="cruise rate"):
        TrajectoryGenerator(0.0, LOW, HIGH)
    with pytest.raises(ValueError, match="angle window is empty"):
        TrajectoryGenerator(CRUISE, HIGH, LOW)
