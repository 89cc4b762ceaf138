"""The design model's mode logic (modes.py) against the firmware's state machine, and the
gated design controller (ControllerConfig(state_machine=True))."""
from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_ref.design import modes
from firmware_ref.design.controller import ControllerConfig, DesignController, Measurements
from firmware_ref.design.trajectory import LEVER_FULL_RAW, TrajectoryGenerator
from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.qformats import fraction
from firmware_ref.fixed.state import initial_state

VALVE_ONE = 1 << fraction("valve")


def test_the_thresholds_are_the_firmwares_before_quantization() -> None:
    assert modes.INIT_CYCLES == sm.INIT_CYCLES
    assert sm.STOP_RAMP == math.floor(modes.STOP_RAMP * VALVE_ONE + 0.5)
    assert sm.SLEW_ACTIVE == math.floor(modes.SLEW_ACTIVE * VALVE_ONE + 0.5)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=60))
def test_the_modes_follow_the_firmwares_state_machine_without_faults(deadman: list[bool]) -> None:
    logic, state = modes.ModeLogic(), initial_state()
    for pressed in deadman:
        state.deadman, state.valve, state.pending = 1 if pressed else 0, 0, 0
        reset = logic.advance(pressed)
        sm.advance(state, 0)
        assert logic.mode == sm.MODE_NAMES[state.mode]
        assert reset == bool(state.pending & sm.RESET_REFERENCE)


def test_the_valve_follows_the_law_only_in_active_and_never_jumps() -> None:
    logic = modes.ModeLogic()
    assert logic.applied(0.5, 1.0) == 0.5 - modes.STOP_RAMP  # INIT: ramp to 0
    assert logic.applied(0.01, 1.0) == 0.0
    while not logic.active:
        logic.advance(True)
    assert logic.applied(0.5, 1.0) == 0.75 and logic.applied(0.5, 0.6) == 0.6


def measurements(deadman: bool, angle_deg: float = 65.0) -> Measurements:
    return Measurements(1.0, deadman, math.radians(angle_deg), 0.0, 0.0, 53.2, 300.0)


def test_the_gated_controller_moves_only_from_the_cycle_after_the_press_in_standby() -> None:
    gated = DesignController(ControllerConfig(state_machine=True))
    ungated = DesignController()
    outputs = [gated.step(measurements(True)) for _ in range(sm.INIT_CYCLES + 3)]
    states = [out.state for out in outputs]
    assert states == ["INIT"] * sm.INIT_CYCLES + ["STANDBY", "ACTIVE", "ACTIVE"]
    assert all(out.u == 0.0 and out.z_ref[3] == 0.0 for out in outputs[:sm.INIT_CYCLES + 1])
    assert outputs[-1].u > 0.0 and outputs[-1].z_ref[3] > 0.0
    first = ungated.step(measurements(True))
    assert first.state is None and first.u > 0.0  # the default damps and moves from the first cycle


def test_entering_active_resets_the_reference_to_rest_at_the_encoder_angle() -> None:
    gated = DesignController(ControllerConfig(state_machine=True))
    for _ in range(sm.INIT_CYCLES + 1 + 50):  # INIT, STANDBY, then 50 cycles moving
        out = gated.step(measurements(True))
    assert out.state == "ACTIVE" and not out.reference_at_rest
    gated.step(measurements(False))  # released: STANDBY next
    assert gated.step(measurements(False, 66.0)).state == "STANDBY"
    out = gated.step(measurements(True, 66.0))  # pressed in STANDBY: the next cycle resets
    assert out.state == "STANDBY"
    out = gated.step(measurements(True, 66.5))
    assert out.state == "ACTIVE" and out.z_ref[0] == math.radians(66.5) and out.z_ref[1:] == (0.0, 0.0, 0.0)


def test_a_reset_generator_is_at_rest_and_anchors_at_the_next_angle() -> None:
    generator = TrajectoryGenerator(math.radians(2.7), math.radians(-12.0), math.radians(75.0))
    for _ in range(40):
        generator.step(LEVER_FULL_RAW, 0.5)
    assert not generator.at_rest
    generator.reset()
    assert generator.at_rest
    reference = generator.step(0, 0.7)
    assert reference.z == (0.7, 0.0, 0.0, 0.0) and reference.nu == 0.0 and reference.at_rest
