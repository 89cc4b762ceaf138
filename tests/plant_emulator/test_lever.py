"""Lever profiles: interpolation, deadman, named profiles and loading from a scenario file."""
from __future__ import annotations

import bisect

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plant_emulator.config import ConfigError, Field, load_toml, prefixed
from plant_emulator.lever import (CRUISE_RATE_DEG_S, LEVER_POSITION_STEP, LEVER_SCHEMA, NAMED_PROFILES, LeverPoint,
                                  LeverProfile, lever_profile_from_config, named_profile, profile_from_seconds)
from plant_emulator.sensors import to_raw


def lever_integral_s(profile: LeverProfile, step_us: int = 1_000) -> float:
    return sum(profile.at(t).position for t in range(0, profile.duration_us, step_us)) * step_us * 1e-6


def test_a_profile_in_seconds_rounds_half_up_to_microseconds_and_ends_at_its_last_breakpoint():
    profile = profile_from_seconds("p", [(0.0, 0.0, False), (2.5e-6, 0.5, True), (1.25, 0.5, True)])
    assert [point.t_us for point in profile.points] == [0, 3, 1_250_000]  # 2.5 us: up, not to even
    assert profile.duration_us == 1_250_000
    assert profile_from_seconds("p", [(0.0, 0.0, True)], 2.0, 40.0, "d").duration_us == 2_000_000


def test_position_is_linear_between_breakpoints_and_steps_at_repeated_times():
    profile = LeverProfile("t", [LeverPoint(0, 0.0, False), LeverPoint(1_000_000, 1.0, True),
                                 LeverPoint(2_000_000, 1.0, True), LeverPoint(2_000_000, -0.5, False)])
    assert profile.at(-5).position == 0.0 and not profile.at(-5).deadman
    assert profile.at(250_000).position == 0.25 and not profile.at(250_000).deadman
    assert profile.at(1_000_000).deadman
    assert profile.at(1_999_999).position == 1.0
    state = profile.at(2_000_000)
    assert state.position == -0.5 and not state.deadman and state.raw_position == -500
    assert profile.at(9_000_000).position == -0.5


def interpolated(profile: LeverProfile, t_us: float) -> tuple[str, bool, int]:
    """The breakpoints interpolated directly (position as float.hex, deadman, raw)."""
    points = profile.points
    index = bisect.bisect_right([point.t_us for point in points], t_us) - 1
    if index < 0 or index == len(points) - 1:
        position, deadman = points[max(index, 0)].position, points[max(index, 0)].deadman
    else:
        here, after = points[index], points[index + 1]
        fraction = (t_us - here.t_us) / (after.t_us - here.t_us)
        position, deadman = here.position + fraction * (after.position - here.position), here.deadman
    raw = to_raw(position, LEVER_POSITION_STEP, "lever")
    return (raw * LEVER_POSITION_STEP).hex(), deadman, raw


#: (gap to the breakpoint before in us, position, deadman): levels, steps, ramps, and
#: positions and times that make interpolated positions fall on half raw steps (ties)
breakpoints = st.lists(st.tuples(st.sampled_from([0, 1, 3, 1_000, 3_000, 123_456]),
                                 st.one_of(st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 0.005, 0.0075, -0.003]),
                                           st.floats(-1.0, 1.0)),
                                 st.booleans()), min_size=1, max_size=10)


@given(breakpoints, st.lists(st.one_of(st.integers(-10_000, 2_000_000), st.floats(-1e4, 2e6)), max_size=20))
def test_at_equals_the_breakpoints_interpolated_to_the_bit(gaps_positions_deadman, times):
    points, t_us = [], 0
    for gap, position, deadman in gaps_positions_deadman:
        t_us += gap
        points.append(LeverPoint(t_us, position, deadman))
    profile = LeverProfile("t", points)
    tenths = [here.t_us + (after.t_us - here.t_us) * k // 10
              for here, after in zip(points, points[1:]) for k in range(10)]
    for t in [point.t_us + offset for point in points for offset in (-1, 0, 1)] + tenths + times:
        state = profile.at(t)
        assert (state.position.hex(), state.deadman, state.raw_position) == interpolated(profile, t)


def test_position_is_quantized_to_the_raw_step():
    profile = LeverProfile("t", [LeverPoint(0, 0.0, True), LeverPoint(3_000, 0.001, True)])
    state = profile.at(1_500)  # 0.0005 exactly half a step: rounds up
    assert state.raw_position == 1 and state.position == 0.001
    assert profile.at(1_000).raw_position == 0


def test_paper_profile_asks_for_six_degrees_at_cruise_rate():
    profile = named_profile("paper_raise_65_71")
    assert profile.start_angle_deg == 65.0
    assert lever_integral_s(profile) * CRUISE_RATE_DEG_S == pytest.approx(6.0, abs=0.01)
    assert profile.at(1_500_000).position == 1.0 and profile.at(1_500_000).deadman
    assert profile.at(3_500_000).position == 0.0


@pytest.mark.parametrize("name, sign", [("raise_full", 1), ("lower_full", -1)])
def test_full_moves(name, sign):
    profile = named_profile(name)
    assert profile.at(5_000_000).position == sign
    assert lever_integral_s(profile) == pytest.approx(sign * 10.2, abs=0.01)


def test_idle_never_presses_the_deadman():
    profile = named_profile("idle")
    assert all(not profile.at(t).deadman and profile.at(t).position == 0.0 for t in range(0, 10_000_000, 100_000))


def test_overtone_rich_reverses_at_the_second_modes_half_period_and_ends_near_its_start():
    profile = named_profile("overtone_rich")
    positions = [profile.at(t).position for t in range(0, profile.duration_us, 10_000)]
    reversals = [k for k, (a, b) in enumerate(zip(positions, positions[1:])) if a * b < 0]
    assert len(reversals) == 48  # two bursts of 12 cycles
    spacing_s = (reversals[1] - reversals[0]) * 0.01
    assert spacing_s == pytest.approx(0.5 / 1.53, abs=0.011)
    assert abs(lever_integral_s(profile)) < 0.5  # net move below 1.5 deg


def test_all_named_profiles_build():
    for name in NAMED_PROFILES:
        assert named_profile(name).duration_us > 0
    with pytest.raises(ValueError, match="unknown lever profile 'fast'; choose one of paper_raise_65_71"):
        named_profile("fast")


SCENARIO_SCHEMA = {**prefixed("lever", LEVER_SCHEMA), "scenario.name": Field(str, required=True)}


def load_scenario(tmp_path, text):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return lever_profile_from_config(load_toml(path, SCENARIO_SCHEMA), str(path))


def test_scripted_segments_load_from_a_scenario_table(tmp_path):
    profile = load_scenario(tmp_path, """
[scenario]
name = "nudge"
[lever]
duration_s = 4.0
[[lever.segments]]
t_s = 0
position = 0
deadman = false
[[lever.segments]]
t_s = 1.0
position = 0.5
[[lever.segments]]
t_s = 2
position = 0.5
""")
    assert profile.duration_us == 4_000_000
    assert profile.at(500_000).position == 0.25 and not profile.at(500_000).deadman
    assert profile.at(1_500_000).position == 0.5 and profile.at(1_500_000).deadman


def test_named_profile_loads_from_a_scenario_table(tmp_path):
    profile = load_scenario(tmp_path, '[scenario]\nname = "paper"\n[lever]\nprofile = "paper_raise_65_71"\n')
    assert profile.name == "paper_raise_65_71" and profile.duration_us == 20_000_000


@pytest.mark.parametrize("lever, message", [
    ("", "give exactly one of lever.profile"),
    ('profile = "idle"\n[[lever.segments]]\nt_s = 0\nposition = 0\n', "give exactly one of"),
    ("[[lever.segments]]\nt_s = 0\nposition = 1.5\n", "lever.segments[0].position = 1.5 is out of range (must be in [-1, 1])"),
    ("[[lever.segments]]\nt_s = 2\nposition = 0\n[[lever.segments]]\nt_s = 1\nposition = 0\n",
     "lever.segments[1].t_s = 1 is earlier than the segment before (2)"),
    ('profile = "wobble"\n', "lever.profile = 'wobble' is not allowed"),
])
def test_scenario_mistakes_are_refused(tmp_path, lever, message):
    with pytest.raises(ConfigError) as caught:
        load_scenario(tmp_path, '[scenario]\nname = "x"\n[lever]\n' + lever)
    assert message in str(caught.value)
    assert "scenario.toml" in str(caught.value)
