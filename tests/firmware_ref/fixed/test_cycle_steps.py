"""The fixed-point cycle on synthetic raw inputs: construction, the state machine, the
saturation counter, the schedule clamp, and the reference against the design's."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_ref.design.controller import ControllerConfig, DesignController, Measurements
from firmware_ref.fixed import cycle
from firmware_ref.fixed.calibration import DEFAULT
from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.cycle import Inputs, initial_state, make_inputs, schedule_coefficients, state_values, step
from firmware_ref.fixed.ops import SatCounter
from firmware_ref.fixed.qformats import COEFFICIENTS, STATES, fraction

STEADY = make_inputs(lever=0, deadman=0, angle=40_000, strain=0, gyro=0, length=30_000, load=1_000)
RAD_PER_MDEG = math.pi / 180_000.0


def run(inputs: list[Inputs], state: cycle.State | None = None) -> tuple[cycle.State, list[cycle.Outputs]]:
    state = state or initial_state()
    outputs = []
    for cycle_inputs in inputs:
        state, out = step(state, cycle_inputs)
        outputs.append(out)
    return state, outputs


def active_state(lever: int = 0) -> cycle.State:
    """A state in ACTIVE after INIT and STANDBY, the lever at ``lever`` for 2 s."""
    state, outputs = run([STEADY] * sm.INIT_CYCLES + [STEADY._replace(deadman=1)]
                         + [STEADY._replace(deadman=1, lever=lever)] * 200)
    assert outputs[-1].mode == sm.ACTIVE
    return state


# --- construction ---------------------------------------------------------------------------

@pytest.mark.parametrize(("field", "value", "message"), [
    ("angle", 1 << 19, r"angle = 524288 is not a raw int20 integer \(-524288..524287, mdeg\)"),
    ("lever", 40_000, "lever = 40000 is not a raw int16"),
    ("length", -1, "length = -1 is not a raw uint16"),
    ("deadman", 2, "deadman = 2 is not a raw uint1"),
    ("gyro", 1.5, "gyro = 1.5 is not a raw int16"),
])
def test_make_inputs_refuses_values_outside_the_raw_word(field: str, value, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_inputs(**{**STEADY._asdict(), field: value})


def test_make_inputs_accepts_bools_numpy_ints_and_implausible_values_inside_the_word() -> None:
    inputs = make_inputs(0, True, np.int32(90_000), 0, 0, 30_000, 0, gyro_fresh=False)
    assert (inputs.deadman, inputs.gyro_fresh, inputs.angle) == (1, 0, 90_000)
    assert type(inputs.deadman) is int and type(inputs.angle) is int


@pytest.mark.parametrize(("law", "observer", "message"), [(3, 0, "control law 3"), (2, 2, "observer variant 2")])
def test_initial_state_refuses_unknown_configurations(law: int, observer: int, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        initial_state(law, observer)


def test_state_values_follow_the_q_format_table_and_fit_their_words() -> None:
    cached = {f"sched_{entry.name}" for entry in COEFFICIENTS}
    table = {entry.name for entry in STATES} - cached - {"saturations", "div_by_zero"}
    assert table == {field.name for field in dataclasses.fields(cycle.State)} - {"coef", "counter", "calibration"}
    state = active_state(lever=700)
    values = state_values(state)
    assert len(values) == sum(entry.count for entry in STATES)
    position = 0
    for entry in STATES:
        low, high = entry.word_range
        for value in values[position:position + entry.count]:
            assert low <= value <= high, entry.name
        position += entry.count


def test_two_states_fed_the_same_inputs_agree_to_the_bit() -> None:
    inputs = [STEADY] * 11 + [STEADY._replace(deadman=1, lever=k % 900, strain=k * 37, gyro=(k * 53) % 900)
                              for k in range(300)]
    first, out_first = run(inputs)
    second, out_second = run(inputs)
    assert out_first == out_second and state_values(first) == state_values(second)


# --- state machine --------------------------------------------------------------------------

def test_init_lasts_init_cycles_of_valid_inputs_then_standby() -> None:
    _, outputs = run([STEADY] * (sm.INIT_CYCLES + 2))
    modes = [out.mode for out in outputs]
    assert modes == [sm.INIT] * (sm.INIT_CYCLES - 1) + [sm.STANDBY] * 3
    assert all(out.valve == 0 and out.causes == 0 for out in outputs)


def test_init_waits_for_an_input_that_never_arrives() -> None:
    missing = STEADY._replace(gyro_fresh=0)
    state, outputs = run([missing] * 50)
    assert all(out.mode == sm.INIT for out in outputs)
    assert outputs[sm.STALE_LIMIT_CYCLES - 1].causes == sm.GYRO_STALE  # never received counts as stale
    assert outputs[-1].fault_code == 0  # INIT reports causes, it does not latch faults
    _, outputs = run([STEADY] * sm.INIT_CYCLES, state)
    assert outputs[-1].mode == sm.STANDBY


def test_pressing_the_deadman_enters_active_with_the_reference_at_rest_at_the_angle() -> None:
    state = active_state(lever=1000)  # moving
    _, outputs = run([STEADY._replace(lever=1000)] * 20 + [STEADY._replace(deadman=1, lever=1000)] * 2, state)
    assert outputs[19].mode == sm.STANDBY and not outputs[19].reference_at_rest  # still decelerating
    assert outputs[20].mode == sm.ACTIVE
    first_active = outputs[21]
    assert first_active.z1_ref == STEADY.angle << fraction("z1_ref") and first_active.z2_ref == 0


def test_releasing_the_deadman_ramps_the_valve_to_zero_at_the_stop_ramp() -> None:
    state = active_state(lever=1000)
    valves = [state.valve]
    assert valves[0] > 10 * sm.STOP_RAMP
    _, outputs = run([STEADY._replace(lever=1000)] * 200, state)
    valves += [out.valve for out in outputs]
    steps = [after - before for before, after in zip(valves, valves[1:])]
    assert outputs[0].mode == sm.STANDBY
    assert abs(steps[0]) <= sm.SLEW_ACTIVE  # seen at the end of its cycle: the ramp starts in the next
    assert all(-sm.STOP_RAMP <= change <= 0 for change in steps[1:])
    assert valves.index(0) == 1 + math.ceil(valves[1] / sm.STOP_RAMP)


def test_a_stale_input_faults_after_the_limit_ramps_down_and_recovers_only_released() -> None:
    moving = STEADY._replace(deadman=1, lever=1000)
    state = active_state(lever=1000)
    stale = moving._replace(gyro_fresh=0)
    state, outputs = run([stale] * sm.STALE_LIMIT_CYCLES, state)
    assert all(out.mode == sm.ACTIVE and out.causes == 0 for out in outputs)
    valve_before = state.valve
    state, outputs = run([stale] * 30, state)
    assert outputs[0].mode == sm.FAULT and outputs[0].fault_code == sm.GYRO_STALE
    valves = [valve_before] + [out.valve for out in outputs]
    assert all(-sm.STOP_RAMP <= after - before <= 0 for before, after in zip(valves[1:], valves[2:]))
    state, outputs = run([moving] * (sm.RECOVERY_CYCLES + 50), state)  # fresh, but the deadman is held
    assert all(out.mode == sm.FAULT and out.fault_code == sm.GYRO_STALE for out in outputs)
    assert outputs[-1].valve == 0
    released = STEADY._replace(lever=1000)
    state, outputs = run([released] * 2, state)
    assert outputs[0].mode == sm.STANDBY and outputs[0].fault_code == 0


@pytest.mark.parametrize(("field", "bad", "plausible", "bit"), [
    ("lever", 1001, 1000, sm.LEVER_RANGE), ("lever", -1001, -1000, sm.LEVER_RANGE),
    ("angle", 78_001, 78_000, sm.ANGLE_RANGE), ("angle", -15_001, -15_000, sm.ANGLE_RANGE),
    ("strain", 300_001, 300_000, sm.STRAIN_RANGE), ("gyro", -30_001, -30_000, sm.GYRO_RANGE),
    ("length", 9_999, 10_000, sm.LENGTH_RANGE), ("length", 56_001, 56_000, sm.LENGTH_RANGE),
    ("load", 5_001, 5_000, sm.LOAD_RANGE),
])
def test_a_value_outside_its_plausible_range_is_a_fault_cause(field: str, bad: int, plausible: int, bit: int) -> None:
    _, outputs = run([STEADY._replace(**{field: bad})] * 20)
    assert outputs[-1].mode == sm.INIT and outputs[-1].causes == bit
    _, outputs = run([STEADY._replace(**{field: plausible})] * 20)
    assert outputs[-1].mode == sm.STANDBY and outputs[-1].causes == 0


@pytest.mark.parametrize(("field", "base", "limit", "bit"), [
    ("angle", 40_000, sm.ANGLE_JUMP_MDEG, sm.ANGLE_JUMP), ("length", 30_000, sm.LENGTH_JUMP_MM, sm.LENGTH_JUMP),
    ("load", 0, sm.LOAD_JUMP_RAW, sm.LOAD_JUMP),
])
@pytest.mark.parametrize("direction", [1, -1])
def test_a_jump_larger_than_its_limit_faults_one_at_the_limit_does_not(field, base, limit, bit, direction) -> None:
    if field == "load" and direction < 0:
        base = limit + 1
    start = [STEADY._replace(**{field: base})] * (sm.INIT_CYCLES + 1)
    _, outputs = run(start + [STEADY._replace(**{field: base + direction * limit})])
    assert outputs[-1].mode == sm.STANDBY and outputs[-1].causes == 0
    _, outputs = run(start + [STEADY._replace(**{field: base + direction * (limit + 1)})])
    assert outputs[-1].mode == sm.FAULT and outputs[-1].causes == bit


def test_an_input_far_outside_its_range_saturates_and_the_counter_reports_it() -> None:
    state = active_state(lever=500)
    assert state.counter.saturations == 0
    _, outputs = run([STEADY._replace(deadman=1, lever=500, strain=8_000_000)] * 3, state)
    first = outputs[0]
    assert first.saturated == 1 and first.saturations > 0 and first.div_by_zero == 0
    assert first.strain_deflection == (1 << 31) - 1  # 80 000 microstrain: far beyond 32 m of deflection
    assert first.mode == sm.FAULT and first.causes & sm.STRAIN_RANGE
    assert outputs[2].saturations >= outputs[1].saturations >= first.saturations


def test_length_outside_the_grid_is_clamped_and_reported() -> None:
    counter = SatCounter()
    _, outputs = run([STEADY._replace(length=11_000)] * 12)
    assert outputs[-1].schedule_clamped == 1 and outputs[-1].mode == sm.STANDBY
    assert schedule_coefficients(counter, 11_000, 1_000, 0, DEFAULT) == schedule_coefficients(counter, 12_000, 1_000, 0,
                                                                                              DEFAULT)
    _, outputs = run([STEADY] * 12)
    assert outputs[-1].schedule_clamped == 0


# --- the reference against the design's trajectory generator --------------------------------

def design_and_fixed_references(levers: list[int], angle_mdeg: int):
    """Both controllers on the same constant sensors; the lever (raw) from the cycle in
    which the fixed cycle is ACTIVE (INIT_CYCLES + 1)."""
    lead = sm.INIT_CYCLES + 1
    design = DesignController(ControllerConfig(mode="feedforward"))
    state = initial_state(cycle.LAW_FEEDFORWARD)
    pairs = []
    for k, lever in enumerate([0] * lead + levers):
        deadman = k >= lead - 1
        angle_rad = math.radians(angle_mdeg / 1000.0)
        reference = design.step(Measurements(lever / 1000.0, deadman, angle_rad, 0.0, 0.0, 30.0, 100.0))
        state, out = step(state, make_inputs(lever, int(deadman), angle_mdeg, 0, 0, 30_000, 1_000))
        pairs.append((reference, out))
    return pairs


def assert_references_agree(pairs) -> None:
    for reference, out in pairs:
        z_fixed = [out.z1_ref * 2.0 ** -8, out.z2_ref * 2.0 ** -15, out.z3_ref * 2.0 ** -12, out.z4_ref * 2.0 ** -12]
        for fixed, designed, tolerance in zip(z_fixed, reference.z_ref, (0.005, 1e-4, 1e-3, 1e-3)):
            assert fixed * RAD_PER_MDEG == pytest.approx(designed, abs=tolerance * RAD_PER_MDEG)
        assert out.nu_ref * 2.0 ** -12 * RAD_PER_MDEG == pytest.approx(reference.nu, abs=1e-3 * RAD_PER_MDEG)
        assert bool(out.reference_at_rest) == reference.reference_at_rest


SEGMENTS = st.lists(st.tuples(st.integers(-10, 10).map(lambda level: 100 * level), st.integers(0, 60)),
                    min_size=1, max_size=4)


@settings(max_examples=25, derandomize=True, deadline=None)
@given(SEGMENTS)
def test_the_reference_is_the_design_generators_to_the_lsb(segments) -> None:
    """Lever steps (multiples of 0.1) from 75.501 deg, above the window (74 deg) where the
    cruise fraction is exactly 0.9: the same commands enter both generators. The distance
    to the window's edge is not a whole number of committed steps (0.03 mdeg): at a whole
    number the float floor and the Q33 one may differ by a step, and so the end-stop clip
    (from 75.5 deg: -50,000 steps; fixed -50,001; docs/fixed_point.md, "Known difference")."""
    levers = [level for level, cycles in segments for _ in range(cycles)] + [0] * (DEFAULT.at_rest_cycles + 35)
    pairs = design_and_fixed_references(levers, 75_501)
    assert_references_agree(pairs)
    assert pairs[-1][1].reference_at_rest


def test_a_full_lever_up_stops_at_the_window_like_the_design() -> None:
    pairs = design_and_fixed_references([1000] * 300 + [0] * (DEFAULT.at_rest_cycles + 35), 72_000)
    assert_references_agree(pairs)
    highest_mdeg = max(out.z1_ref for _, out in pairs) * 2.0 ** -8  # then it re-anchors to the (fixed) sensor
    assert 73_990 < highest_mdeg <= 74_000
