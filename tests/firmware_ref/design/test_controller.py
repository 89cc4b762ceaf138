"""DesignController: configuration errors, limits, modes, determinism (no plant needed)."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_ref.design.controller import (
    OFF_RAMP_PER_S,
    ControllerConfig,
    DesignController,
    Measurements,
)
from firmware_ref.design.schedule import SHARED_COEFFICIENTS, load_default

SCHEDULE = load_default()


def measurements(lever=0.0, deadman=True, angle_deg=65.0, strain=0.0, gyro=0.0, length=53.2, payload=300.0):
    return Measurements(lever, deadman, math.radians(angle_deg), strain, gyro, length, payload)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"mode": "fast"}, "controller mode 'fast' is unknown"),
    ({"observer": "kalman"}, "observer 'kalman' is unknown"),
    ({"fixed_k3": -3.0}, "fixed_k3"),
    ({"fixed_k3": float("nan")}, "fixed_k3"),
])
def test_bad_configuration_is_refused_with_the_allowed_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ControllerConfig(**kwargs)


def test_non_finite_measurement_is_refused():
    controller = DesignController()
    with pytest.raises(ValueError, match="non-finite measurement"):
        controller.step(measurements(strain=float("nan")))


@settings(max_examples=80, deadline=None)
@given(
    mode=st.sampled_from(["off", "feedforward", "full"]),
    inputs=st.lists(st.tuples(
        st.floats(-1.0, 1.0), st.booleans(), st.floats(-12.0, 75.0), st.floats(-5000.0, 5000.0),
        st.floats(-0.5, 0.5), st.floats(12.0, 53.2), st.floats(0.0, 300.0)), min_size=1, max_size=60),
)
def test_command_stays_within_the_valve_and_rate_limits_whatever_the_sensors_say(mode, inputs):
    controller = DesignController(ControllerConfig(mode=mode))
    for lever, deadman, angle_deg, strain, gyro, length, payload in inputs:
        out = controller.step(measurements(lever, deadman, angle_deg, strain, gyro, length, payload))
        assert abs(out.u) <= 1.0
        assert abs(SCHEDULE.ka_at(math.radians(angle_deg)) * out.u) <= SCHEDULE.max_rate_rad_s * (1 + 1e-12)


def test_deadman_released_means_lever_zero():
    controller = DesignController()
    outs = [controller.step(measurements(lever=1.0, deadman=False)) for _ in range(50)]
    assert all(out.reference_at_rest and out.u == 0.0 for out in outs)


def test_reference_starts_at_the_measured_angle_and_follows_the_lever():
    controller = DesignController()
    first = controller.step(measurements(angle_deg=40.0))
    assert first.z_ref == (math.radians(40.0), 0.0, 0.0, 0.0)
    outs = [controller.step(measurements(lever=1.0, angle_deg=40.0)) for _ in range(300)]
    # full lever asks for the cruise rate at the reference angle (rising with it)
    low = SCHEDULE.cruise_at(math.radians(40.0)) * SCHEDULE.max_rate_rad_s
    high = SCHEDULE.cruise_at(outs[-1].z_ref[0]) * SCHEDULE.max_rate_rad_s
    assert low < outs[-1].z_ref[1] < high
    assert outs[-1].u > 0.0 and outs[-1].u_ff > 0.0


def test_off_mode_ramps_the_valve_and_applies_no_law():
    controller = DesignController(ControllerConfig(mode="off"))
    outs = [controller.step(measurements(lever=1.0)) for _ in range(60)]
    steps = [b.u - a.u for a, b in zip(outs, outs[1:])]
    assert max(steps) <= OFF_RAMP_PER_S * 0.01 + 1e-12
    assert all(out.u_ff == 0.0 and out.u_fb == 0.0 for out in outs)
    # settles at the velocity command (the cruise rate at the reference angle) over k_A
    rate = SCHEDULE.ka_at(math.radians(65.0)) * outs[-1].u
    assert rate == pytest.approx(SCHEDULE.cruise_at(outs[-2].z_ref[0]) * SCHEDULE.max_rate_rad_s, rel=2e-3)


def test_feedback_acts_on_the_estimated_sway_and_scales_with_k3():
    def feedback(config: ControllerConfig) -> float:
        # first cycle: the estimate is the gain times the strain residual (the ladder is bent)
        return DesignController(config).step(measurements(strain=300.0)).u_fb

    scheduled = feedback(ControllerConfig())
    assert scheduled != 0.0
    assert feedback(ControllerConfig(fixed_k3=10.0)) == pytest.approx(scheduled * 10.0 / _k3(), rel=1e-9)
    assert feedback(ControllerConfig(mode="feedforward")) == 0.0


def _k3() -> float:
    return SCHEDULE.coefficients(53.2, 300.0, "mimo")[SHARED_COEFFICIENTS.index("k3")]


def test_same_inputs_give_bit_identical_outputs():
    sequence = [measurements(lever=math.sin(k / 30), strain=20 * math.sin(k / 7), gyro=0.01 * math.cos(k / 5),
                             length=53.2 + 0.001 * (k % 3)) for k in range(400)]
    runs = [[DesignController(ControllerConfig(observer=variant)).step(m) for m in sequence]
            for variant in ("mimo", "mimo", "paper")]
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_firmware_ref_imports_neither_the_plant_nor_the_tools():
    code = ("import sys, firmware_ref.design, firmware_ref.generated.design_schedule; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'plant_emulator', 'tools', 'can_io'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
