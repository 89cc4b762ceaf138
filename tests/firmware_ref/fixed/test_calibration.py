"""The cycle's calibration (firmware_ref/fixed/calibration.py): built from a tables module,
checked there, and the values every cycle reads."""
from __future__ import annotations

import dataclasses
from types import ModuleType
from typing import Any

import pytest

from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.calibration import DEFAULT, Calibration
from firmware_ref.fixed.cycle import Outputs, initial_state, make_inputs, state_values, step
from firmware_ref.generated import fixed_schedule
from plant_emulator.params import scaled_params
from tools.tables import design, fixed

STEADY = make_inputs(lever=0, deadman=0, angle=40_000, strain=0, gyro=0, length=30_000, load=1_000)
#: INIT -> STANDBY, deadman -> ACTIVE, then the lever raised for 1.5 s
SEQUENCE = [STEADY] * sm.INIT_CYCLES + [STEADY._replace(deadman=1)] + [STEADY._replace(deadman=1, lever=700)] * 150
FIRST_ACTIVE = sm.INIT_CYCLES + 1


def tables_with(**changes: Any) -> ModuleType:
    """A copy of the committed tables module with ``changes`` (None: the table removed)."""
    module = ModuleType("changed_schedule")
    tables = {name: value for name, value in vars(fixed_schedule).items() if name.isupper()}
    vars(module).update({name: value for name, value in {**tables, **changes}.items() if value is not None})
    return module


def drive(calibration: Calibration) -> list[Outputs]:
    state = initial_state(calibration=calibration)
    return [step(state, inputs)[1] for inputs in SEQUENCE]


def test_the_default_is_the_committed_tables_and_what_a_state_runs_on_unless_told() -> None:
    state = initial_state()
    assert state.calibration is DEFAULT and DEFAULT.source == fixed_schedule.__name__
    assert (DEFAULT.gain_phi, DEFAULT.ka, DEFAULT.nodes) == (fixed_schedule.GAIN_PHI, fixed_schedule.KA,
                                                             fixed_schedule.NODES)
    assert DEFAULT.at_rest_cycles == sum(fixed_schedule.WINDOWS) + 1 == state.idle_cycles
    copy = Calibration.from_tables(tables_with())
    assert copy == dataclasses.replace(DEFAULT, source="changed_schedule")
    assert drive(copy) == drive(DEFAULT)
    assert len(state_values(initial_state(calibration=copy))) == len(state_values(state))


@pytest.mark.parametrize(("table", "output"), [("FF_VEL", "u_ff"), ("TAU_MDEG", "u_fb")])
def test_a_changed_gain_changes_the_cycle_that_runs_on_it(table: str, output: str) -> None:
    changed = Calibration.from_tables(tables_with(**{table: getattr(fixed_schedule, table) * 2}))
    committed, other = drive(DEFAULT), drive(changed)
    assert other[:FIRST_ACTIVE] == committed[:FIRST_ACTIVE]
    assert [out.z1_ref for out in other] == [out.z1_ref for out in committed]  # the reference is not a gain
    moved = [index for index, (a, b) in enumerate(zip(committed, other)) if getattr(a, output) != getattr(b, output)]
    assert moved and moved[0] >= FIRST_ACTIVE
    assert other[-1].valve != committed[-1].valve


def test_changed_trajectory_windows_change_the_reference() -> None:
    n1, n2, n3 = fixed_schedule.WINDOWS
    changed = Calibration.from_tables(tables_with(WINDOWS=(n1 // 2, n2, n3)))
    assert changed.at_rest_cycles == DEFAULT.at_rest_cycles - n1 // 2
    committed, other = drive(DEFAULT), drive(changed)
    assert [out.z2_ref for out in other[:FIRST_ACTIVE + 1]] == [0] * (FIRST_ACTIVE + 1)
    assert [out.z2_ref for out in other] != [out.z2_ref for out in committed]


@pytest.mark.parametrize(("changes", "problem"), [
    ({"KA": fixed_schedule.KA[:-1]}, r"KA must be 23 int32 integer\(s\) \(qformats.CONSTANTS\)"),
    ({"ANGLE_AXIS": (-12288, 12, 22)}, "KA and CRUISE must have one entry per ANGLE_AXIS point"),
    ({"COEFFICIENTS": fixed_schedule.COEFFICIENTS[::-1]}, "COEFFICIENTS, FRACTION_LENGTHS or OBSERVERS differ"),
    ({"OBSERVERS": ("mimo",)}, "COEFFICIENTS, FRACTION_LENGTHS or OBSERVERS differ"),
    ({"NODES": None}, "the table NODES is missing"),
    ({"NODES": fixed_schedule.NODES[:1]}, "NODES must hold 2 x LENGTH_AXIS x LOAD_AXIS points"),
    ({"LOAD_AXIS": (0, 10, 5)}, "NODES must hold"),
    ({"LOAD_AXIS": (0, 10)}, r"LOAD_AXIS must be 3 integer\(s\)"),
    ({"GAIN_PHI": 1 << 40}, r"GAIN_PHI must be 1 int32 integer\(s\)"),
    ({"ANGLE_WINDOW": (0,)}, "ANGLE_WINDOW must be 2 int32"),
    ({"WINDOWS": (256, 128, 64)}, r"the trajectory windows \(256, 128, 64\) give reference counts beyond"),
    ({"OFF_RATE_PER_STEP": (1 << 31) - 1}, "law off: LEVER_FULL times OFF_RATE_PER_STEP leaves int32"),
], ids=["ka-short", "angle-axis", "coefficients", "observers", "nodes-missing", "nodes-observers", "load-axis", "load-axis-short", "gain-word",
        "angle-window", "windows", "off-rate"])
def test_inconsistent_tables_are_refused_naming_the_table(changes: dict[str, Any], problem: str) -> None:
    with pytest.raises(ValueError, match=problem) as refused:
        Calibration.from_tables(tables_with(**changes))
    assert str(refused.value).startswith("fixed-point calibration from changed_schedule: ")
    assert "ladder tables generate" in str(refused.value)


def test_tables_built_from_another_plant_run_the_cycle_on_that_plant() -> None:
    """The path of ``--params FILE``: design tables, then fixed-point tables, then a calibration."""
    params = scaled_params(stiffness_factor=1.3)
    tables = fixed.build(design.build(params, "stiffer plant"), "stiffer plant")
    stiffer = Calibration.from_tables(tables)
    assert stiffer.nodes != DEFAULT.nodes and stiffer.ka == DEFAULT.ka
    committed, other = drive(DEFAULT), drive(stiffer)
    assert [out.z1_ref for out in other] == [out.z1_ref for out in committed]
    assert [out.u_ff for out in other] != [out.u_ff for out in committed]
