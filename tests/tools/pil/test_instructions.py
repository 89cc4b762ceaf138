"""Instructions from the counting build's report (tools/pil/instructions.py): the line's
fields, the calibration (ticks per instruction), the two reads' cost taken off, and the
errors of a missing, incomplete or too coarse report."""
from __future__ import annotations

import pytest

from tools.pil.instructions import TickReport, protocol_input
from tools.vectors.controller import SPEC
from tools.vectors.spec import Case

LINE = ("# m4_ticks calibration_instructions=4000 calibration_ticks=102400 overhead_ticks=51 cycles=4 "
        "total_ticks=409804 min_ticks=25651 max_ticks=256051 max_cycle=2")


def test_the_report_line_becomes_instructions_per_cycle() -> None:
    report = TickReport.parse(f"READY\n0001 0002\n{LINE}\nDONE\n")
    assert report.ticks_per_instruction == 25.6
    assert report.min_instructions == pytest.approx(1000.0)
    assert report.max_instructions == pytest.approx(10000.0)
    assert report.mean_instructions == pytest.approx((409804 / 4 - 51) / 25.6)
    assert report.max_cycle == 2


@pytest.mark.parametrize(("output", "problem"), [
    ("READY\nDONE\n", "no '# m4_ticks' line"),
    (LINE.replace(" max_cycle=2", ""), "lacks max_cycle"),
    (LINE.replace("calibration_ticks=102400", "calibration_ticks=100"), "under one tick per instruction"),
])  # fmt: skip
def test_a_missing_incomplete_or_coarse_report_is_an_error(output: str, problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        TickReport.parse(output)


def test_a_case_becomes_its_protocol_lines() -> None:
    inputs = [tuple(0 for _ in SPEC.inputs)] * 2
    lines = protocol_input(SPEC, Case("two", "two cycles", {"law": 2, "observer": 1}, inputs)).splitlines()
    assert lines[0] == "RESET two law=2 observer=1" and lines[-1] == "END"
    assert len(lines) == 4 and len(lines[1].split()) == len(SPEC.inputs)
