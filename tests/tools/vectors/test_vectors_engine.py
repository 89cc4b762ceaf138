"""generate and verify in process: a pass on the reference, the exact first divergence
on a deliberately different implementation, all-or-nothing generation, crash reports."""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vectors_support import TiesToEvenIir
from tools.vectors import (
    Case, Column, CycleSpec, ImplementationError, VectorFormatError, generate, read_case,
    verify,
)
from tools.vectors.engine import first_divergence
from tools.vectors.iir import IirLowpass
from tools.vectors.targets import Target


def test_reference_passes_every_case(iir: Target, iir_vectors: list[Path]) -> None:
    report = verify(iir_vectors, IirLowpass())
    assert report.passed and not report.failed
    assert [result.case for result in report.results] == [c.name for c in iir.cases(1)]
    assert [result.cycles for result in report.results] == [len(c.inputs) for c in iir.cases(1)]
    assert report.text().endswith("6 cases against python tools.vectors.iir.IirLowpass: "
                                  "6 passed, 0 failed")


def test_ties_to_even_is_caught_at_the_first_tie(iir_vectors: list[Path]) -> None:
    """The 'ties' case starts at state 3 with alpha 1/2 and input 0: state 3 -> 1.5 -> 2,
    2 -> 1, then 1 -> 0.5, which ties toward +inf to 1 but to even gives 0 (cycle 2)."""
    report = verify(iir_vectors, TiesToEvenIir())
    verdicts = {result.case: result for result in report.results}
    ties = verdicts["ties"].divergence
    assert ties is not None
    assert (ties.cycle, ties.signal, ties.expected_hex, ties.actual_hex, ties.lsb_difference) \
        == (2, "state", "00000001", "00000000", -1)
    assert ties.other_signals == ()
    assert ties.mismatched_cycles >= 6  # cycles 2..7 at least (state 1 against 0)
    # alpha 0 makes no ties: the double agrees there
    assert verdicts["alpha_zero"].passed
    assert not report.passed
    assert ("FAIL ties: cycle 2, signal state: expected 00000001, actual 00000000 (-1 LSB); "
            f"{ties.mismatched_cycles} of 508 cycles differ") in report.text()


def test_negative_tie_reports_twos_complement_hex(iir: Target, tmp_path: Path) -> None:
    """From state -3: -1.5 ties toward +inf to -1 (FFFFFFFF), to even to -2 (FFFFFFFE)."""
    case = Case("negative_tie", "", {"alpha": 1 << 14, "initial": -3}, [(0,)] * 3)
    folders = generate([case], iir.python(), tmp_path, spec=iir.spec, generator="iir_lowpass",
                       generator_version=iir.version, seed=0)
    divergence = verify(folders, TiesToEvenIir()).results[0].divergence
    assert divergence is not None
    assert (divergence.cycle, divergence.signal, divergence.expected_hex,
            divergence.actual_hex, divergence.lsb_difference) \
        == (0, "state", "FFFFFFFF", "FFFFFFFE", -1)


def test_first_divergence_orders_by_cycle_then_column() -> None:
    columns = (Column("a", 8), Column("b", 8, signed=False), Column("c", 64))
    expected = [(0, 0, 0), (1, 2, 3), (5, 5, 5), (7, 7, 7)]
    actual = [(0, 0, 0), (1, 255, -(1 << 63)), (5, 5, 5), (-128, 7, 7)]
    divergence = first_divergence(columns, expected, actual)
    assert divergence is not None
    assert (divergence.cycle, divergence.signal, divergence.expected_hex,
            divergence.actual_hex, divergence.lsb_difference, divergence.other_signals,
            divergence.mismatched_cycles) == (1, "b", "02", "FF", 253, ("c",), 2)
    assert first_divergence(columns, expected, expected) is None


def test_verify_reads_every_case_before_running(iir_vectors: list[Path],
                                                case_copy, tmp_path: Path) -> None:
    broken = case_copy("alpha_zero")
    (broken / "inputs.hex").unlink()

    class Counting(IirLowpass):
        resets = 0

        def reset(self, params: Mapping[str, int]) -> None:
            Counting.resets += 1
            super().reset(params)

    with pytest.raises(VectorFormatError, match="inputs.hex: missing"):
        verify([iir_vectors[0], broken], Counting())
    assert Counting.resets == 0


# --- implementations that cannot be run -------------------------------------------

class Overflowing(IirLowpass):
    def step(self, inputs: tuple[int, ...]) -> tuple[int, int, int]:
        if inputs == (16384,):
            raise OverflowError("int64 accumulator overflow")
        return super().step(inputs)


class Answering(IirLowpass):
    def __init__(self, answer: object) -> None:
        super().__init__()
        self.answer = answer

    def step(self, inputs: tuple[int, ...]):
        return self.answer


@pytest.mark.parametrize(("implementation", "problem"), [
    (Overflowing(), r"step raised OverflowError at cycle 20 of case 'step_1hz': int64 "
                    r"accumulator overflow"),
    (Answering((1, 2)), r"step's answer at cycle 0 of case 'step_1hz': 2 values, expected 3 "
                        r"\(y state saturations\)"),
    (Answering((1, 2, -1)), r"column 'saturations': -1 does not fit its uint32 word"),
    (Answering((1, 2.0, 3)), r"\(1, 2.0, 3\) is not a sequence of integers"),
    (Answering(None), r"None is not a sequence of integers"),
])
def test_broken_implementation_is_reported(iir_vectors: list[Path], implementation: object,
                                           problem: str) -> None:
    with pytest.raises(ImplementationError, match=problem):
        verify(iir_vectors[:1], implementation)


def test_generate_writes_nothing_when_a_case_fails(iir: Target, tmp_path: Path) -> None:
    cases = iir.cases(1)  # step_1hz (first) runs fine, then the 16384 input overflows
    assert cases[0].name == "step_1hz"
    with pytest.raises(ImplementationError, match="OverflowError"):
        generate(cases[1:2] + cases[:1], Overflowing(), tmp_path, spec=iir.spec,
                 generator="iir_lowpass", generator_version=iir.version, seed=1)
    assert os.listdir(tmp_path) == []


def test_generate_refuses_out_of_range_outputs(iir: Target, tmp_path: Path) -> None:
    with pytest.raises(VectorFormatError, match=r"case 'step_1hz', outputs, cycle 0, column "
                       r"'state': value 8388608 \(0x00800000\) is outside the declared range"):
        generate(iir.cases(1)[:1], Answering((0, 1 << 23, 0)), tmp_path, spec=iir.spec,
                 generator="iir_lowpass", generator_version=iir.version, seed=1)
    assert os.listdir(tmp_path) == []


def test_generate_refuses_duplicate_case_names(iir: Target, tmp_path: Path) -> None:
    case = iir.cases(1)[0]
    with pytest.raises(VectorFormatError, match=r"case names \['step_1hz'\] appear more"):
        generate([case, case], iir.python(), tmp_path, spec=iir.spec, generator="x",
                 generator_version="1", seed=0)


def test_spec_and_provenance_come_back(iir: Target, iir_vectors: list[Path]) -> None:
    vector = read_case(iir_vectors[1])
    assert vector.spec == iir.spec
    assert (vector.provenance.generator, vector.provenance.version, vector.provenance.seed) \
        == ("iir_lowpass", "1", 1)
    assert vector.outputs[0] == (32767, 0x7FFF88, 1)  # the one saturation, cycle 0


def test_spec_rejects_duplicate_columns() -> None:
    with pytest.raises(ValueError, match=r"outputs: column names \['y'\] appear more"):
        CycleSpec(inputs=(Column("x", 8),), outputs=(Column("y", 8), Column("y", 4)))


# --- the example itself: the Python reference against exact arithmetic ------------

@settings(max_examples=200, deadline=None, derandomize=True)
@given(alpha=st.integers(0, 32767), initial=st.integers(-(1 << 23), (1 << 23) - 1),
       samples=st.lists(st.integers(-32768, 32767), min_size=1, max_size=30))
def test_example_filter_against_rationals(alpha: int, initial: int, samples: list[int]) -> None:
    """state' = floor(state + alpha (256 x - state) / 2^15 + 1/2), y = sat16(floor(state / 256
    + 1/2)): the round-half-up definition, checked with exact integer arithmetic."""
    filt = IirLowpass()
    filt.reset({"alpha": alpha, "initial": initial})
    state, saturations = initial, 0
    for x in samples:
        state = math.floor(state + Fraction(alpha * (256 * x - state), 1 << 15) + Fraction(1, 2))
        y = math.floor(Fraction(state, 256) + Fraction(1, 2))
        if y > 32767:
            y, saturations = 32767, saturations + 1
        assert -(1 << 23) <= state < (1 << 23)
        assert filt.step((x,)) == (y, state, saturations)
