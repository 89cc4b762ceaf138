"""The controller cycles behind the ECU node: fixed-point firmware and design controller."""
from __future__ import annotations

from fractions import Fraction

import pytest

from can_io.codec import load_codec
from can_io.contract import DIAGNOSTICS
from can_io.mailbox import Mailboxes
from can_io.nodes.controller import DesignCycle, FixedCycle
from firmware_ref.design.controller import ControllerConfig
from firmware_ref.fixed import cycle
from firmware_ref.fixed.qformats import QFORMATS

CODEC = load_codec()
AT_REST = {"HandLever": [1, 0], "AngleEncoder": [65_000], "StrainGauge": [0], "TipGyro": [0], "LengthLoad": [53_200, 3000]}
#: physical unit of each fixed-cycle output per unit of its DBC signal
UNIT_PER_DBC_UNIT = {"v0_hat": 1, "v1_hat": 1, "offset_hat": 1, "z1_ref": 1000, "z2_ref": 1000, "z3_ref": 1000,
                     "u_ff": 1, "u_fb": 1}


def latched(boxes: Mailboxes, t_us: int, counter: int, values=AT_REST, skip: tuple[str, ...] = ()):
    for name, raw in values.items():
        if name not in skip:
            boxes.receive(CODEC[name].frame_id, CODEC[name].encode(raw, counter), t_us)
    return boxes.latch(t_us)


@pytest.mark.parametrize("diagnostic", DIAGNOSTICS, ids=lambda diagnostic: diagnostic.signal)
def test_diagnostic_requantization_matches_both_tables(diagnostic) -> None:
    output = diagnostic.fixed_output
    scale = Fraction(repr(CODEC[diagnostic.message].message.get_signal_by_name(diagnostic.signal).scale))
    lsb = Fraction(1, 2 ** QFORMATS[output].fraction_length)
    assert Fraction(diagnostic.multiplier, 2 ** diagnostic.shift) == lsb / (scale * UNIT_PER_DBC_UNIT[output])


def test_fixed_adapter_feeds_the_firmware_the_latched_raw_values() -> None:
    adapter = FixedCycle(CODEC, ControllerConfig("full", "paper"))
    reference = cycle.initial_state(cycle.LAW_FULL, cycle.OBSERVER_PAPER)
    boxes = Mailboxes.for_node(CODEC, "ECU")
    for k in range(30):
        skip = ("StrainGauge",) if 12 <= k < 20 else ()
        snapshot = latched(boxes, k * 10_000, k, skip=skip)
        out = adapter.step(snapshot)
        fresh = [int(snapshot.fresh[name]) for name in ("HandLever", "AngleEncoder", "StrainGauge", "TipGyro", "LengthLoad")]
        reference, expected = cycle.step(reference, cycle.make_inputs(0, 1, 65_000, 0, 0, 53_200, 3000, *fresh))
        assert out.valve_command == expected.valve and out.saturation_count == expected.saturations
        assert out.state == ("INIT", "STANDBY", "ACTIVE", "FAULT")[expected.mode]
        assert out.diagnostics["DiagRef_Z1Ref"] == (expected.z1_ref + 128) >> 8
    assert adapter.state == "FAULT"  # the strain gauge went stale


def test_fixed_adapter_refuses_a_fixed_gain() -> None:
    with pytest.raises(ValueError, match="no fixed_k3"):
        FixedCycle(CODEC, ControllerConfig(fixed_k3=30.0))


def test_design_adapter_waits_for_inputs_ramps_down_when_they_go_and_restarts() -> None:
    adapter = DesignCycle(CODEC)
    boxes = Mailboxes.for_node(CODEC, "ECU")
    moving = {**AT_REST, "HandLever": [1, 1000]}
    assert adapter.step(latched(boxes, 0, 0, skip=("LengthLoad",))).state == "INIT"
    commands = []
    for k in range(1, 300):
        skip = ("TipGyro",) if k >= 250 else ()
        out = adapter.step(latched(boxes, k * 10_000, k, moving, skip))
        commands.append(out.valve_command)
    assert adapter.state == "FAULT"
    steps = [abs(b) - abs(a) for a, b in zip(commands[252:], commands[253:])]
    assert commands[-1] == 0 and max(steps) <= 0 and min(steps) >= -1638  # 5/s ramp: full stroke in 0.2 s
    out = adapter.step(latched(boxes, 3_000_000, 300, moving))
    assert out.state == "ACTIVE" and out.valve_command == commands[0]  # a fresh start, like the first one
    assert set(out.diagnostics) == {diagnostic.signal for diagnostic in DIAGNOSTICS}
