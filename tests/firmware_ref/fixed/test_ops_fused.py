"""The fused operators of firmware_ref/fixed/ops.py against the compositions they are
defined by: the same result, the same saturation and division counts, and the same
exception (type and message) wherever the composition raises one.

The operands are drawn within the preconditions (int32 factors and table values, an
int64 accumulator, static parameters in their ranges; bad parameters separately), with
the words' ends and the int64 overflow boundaries weighted in.
"""
from __future__ import annotations

from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_ref.fixed import ops
from firmware_ref.fixed.ops import INT32_MAX, INT32_MIN, INT64_MAX, INT64_MIN, SatCounter

EDGES_32 = [INT32_MIN, INT32_MIN + 1, -(1 << 30), -1, 0, 1, 1 << 30, INT32_MAX - 1, INT32_MAX]
EDGES_64 = EDGES_32 + [INT64_MIN, INT64_MIN + 1, -(1 << 62), 1 << 62, INT64_MAX - (1 << 62), INT64_MAX - 1,
                       INT64_MAX]
I32 = st.one_of(st.sampled_from(EDGES_32), st.integers(-(1 << 12), 1 << 12), st.integers(INT32_MIN, INT32_MAX))
I64 = st.one_of(st.sampled_from(EDGES_64), st.integers(INT64_MIN, INT64_MAX))
SHIFT = st.integers(0, 63)
WORD = st.one_of(st.just(32), st.integers(1, 32))
FUSED = settings(max_examples=600, derandomize=True, deadline=None)


def outcome(function: Callable[[SatCounter], int]) -> tuple[object, ...]:
    """(result or exception type and message, saturations, div_by_zero) of one call on a
    counter that starts near nothing in particular."""
    counter = SatCounter()
    counter.saturations, counter.div_by_zero = 7, 3
    try:
        result: object = function(counter)
    except (OverflowError, ValueError) as error:
        result = (type(error), str(error))
    return result, counter.saturations, counter.div_by_zero


def assert_same(fused: Callable[[SatCounter], int], composition: Callable[[SatCounter], int]) -> None:
    assert outcome(fused) == outcome(composition)


@FUSED
@given(acc=I64, a0=I32, b0=I32, a1=I32, b1=I32)
def test_mac2_is_two_macs(acc: int, a0: int, b0: int, a1: int, b1: int) -> None:
    assert_same(lambda c: ops.mac2(acc, a0, b0, a1, b1), lambda c: ops.mac(ops.mac(acc, a0, b0), a1, b1))


@FUSED
@given(acc=I64, a0=I32, b0=I32, a1=I32, b1=I32, a2=I32, b2=I32)
def test_mac3_is_three_macs(acc: int, a0: int, b0: int, a1: int, b1: int, a2: int, b2: int) -> None:
    assert_same(lambda c: ops.mac3(acc, a0, b0, a1, b1, a2, b2),
                lambda c: ops.mac(ops.mac(ops.mac(acc, a0, b0), a1, b1), a2, b2))


@FUSED
@given(x=I64, n=SHIFT, bits=WORD)
def test_requant_is_sat_of_shr_round(x: int, n: int, bits: int) -> None:
    assert_same(lambda c: ops.requant(c, x, n, bits), lambda c: ops.sat(c, ops.shr_round(x, n), bits))


@FUSED
@given(a0=I32, b0=I32, a1=I32, b1=I32, n=SHIFT, bits=WORD)
def test_dot2_requant_is_requant_of_mac2(a0: int, b0: int, a1: int, b1: int, n: int, bits: int) -> None:
    assert_same(lambda c: ops.dot2_requant(c, a0, b0, a1, b1, n, bits),
                lambda c: ops.sat(c, ops.shr_round(ops.mac(ops.mac(0, a0, b0), a1, b1), n), bits))


@FUSED
@given(a0=I32, b0=I32, a1=I32, b1=I32, a2=I32, b2=I32, n=SHIFT, bits=WORD)
def test_dot3_requant_is_requant_of_mac3(a0: int, b0: int, a1: int, b1: int, a2: int, b2: int, n: int,
                                         bits: int) -> None:
    assert_same(lambda c: ops.dot3_requant(c, a0, b0, a1, b1, a2, b2, n, bits),
                lambda c: ops.sat(c, ops.shr_round(ops.mac(ops.mac(ops.mac(0, a0, b0), a1, b1), a2, b2), n), bits))


@st.composite
def fractions(draw: st.DrawFn) -> tuple[int, int]:
    """(frac, bits) for interp: bits 0..30 (the small ones and the cycle's weighted in),
    frac 0..2**bits with both ends, the ties' half and its neighbours."""
    bits = draw(st.one_of(st.sampled_from([0, 1, 2, 10, 11, 20, 30]), st.integers(0, 30)))
    one = 1 << bits
    return draw(st.one_of(st.sampled_from(sorted({0, 1, one >> 1, one - 1, one})), st.integers(0, one))), bits


@FUSED
@given(y00=I32, y01=I32, y10=I32, y11=I32, i=fractions(), j=fractions())
def test_interp2_is_three_interps(y00: int, y01: int, y10: int, y11: int, i: tuple[int, int],
                                  j: tuple[int, int]) -> None:
    (frac_i, bits_i), (frac_j, bits_j) = i, j
    assert_same(lambda c: ops.interp2(y00, y01, y10, y11, frac_i, bits_i, frac_j, bits_j),
                lambda c: ops.interp(ops.interp(y00, y01, frac_j, bits_j), ops.interp(y10, y11, frac_j, bits_j),
                                     frac_i, bits_i))


@FUSED
@given(table=st.lists(I32, min_size=2, max_size=30).map(tuple), x=I32, origin=I32, shift=st.integers(0, 30),
       near=st.booleans(), step=st.integers(-2, 40))
def test_interp_table_is_a_breakpoint_lookup_and_interp(table: tuple[int, ...], x: int, origin: int, shift: int,
                                                        near: bool, step: int) -> None:
    if near:  # on and around the breakpoints, the table's ends included
        x = max(INT32_MIN, min(INT32_MAX, origin + (step << shift) + x % 3 - 1))

    def composition(c: SatCounter) -> int:
        index, frac = ops.locate_breakpoint(ops.sub_sat(c, x, origin, 32), shift, len(table))
        return ops.interp(table[index], table[index + 1], frac, shift)

    assert_same(lambda c: ops.interp_table(c, table, x, origin, shift), composition)


def test_overflow_in_a_partial_sum_raises_even_when_the_total_is_back_in_int64() -> None:
    """(-2^31)^2 + (-2^31)^2 = 2^63 leaves int64 before the third product brings it back."""
    big = INT32_MIN
    with pytest.raises(OverflowError, match="int64 accumulator overflow"):
        ops.mac3(0, big, big, big, big, big, INT32_MAX)
    with pytest.raises(OverflowError, match="int64 accumulator overflow"):
        ops.dot3_requant(SatCounter(), big, big, big, big, -1, 1, 0, 32)
    assert ops.mac(ops.mac(0, big, big), -1, 1) == (1 << 62) - 1  # fine one product at a time


@pytest.mark.parametrize(("call", "message"), [
    (lambda c: ops.requant(c, 1, 64, 32), "shift count 64"),
    (lambda c: ops.requant(c, 1, 3, 0), "signed word length 0"),
    (lambda c: ops.requant(c, 1, -1, 40), "shift count -1"),  # the composition checks the shift first
    (lambda c: ops.dot2_requant(c, 1, 2, 3, 4, 64, 32), "shift count 64"),
    (lambda c: ops.dot3_requant(c, 1, 2, 3, 4, 5, 6, 2, 33), "signed word length 33"),
    (lambda c: ops.interp2(0, 1, 2, 3, 0, 31, 0, 2), "fraction length 31"),
    (lambda c: ops.interp2(0, 1, 2, 3, 0, 2, 0, -1), "fraction length -1"),
    (lambda c: ops.interp_table(c, (1, 2, 3), 5, 0, 31), "breakpoint shift 31"),
    (lambda c: ops.interp_table(c, (1,), 5, 0, 3), "table size 1"),
])
def test_bad_static_parameters_raise_the_compositions_value_error(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call(SatCounter())


def test_a_saturating_fused_op_counts_once_like_its_composition() -> None:
    counter = SatCounter()
    assert ops.dot2_requant(counter, INT32_MAX, INT32_MAX, INT32_MAX, INT32_MAX, 0, 32) == INT32_MAX
    assert ops.requant(counter, INT64_MIN, 1, 16) == -(1 << 15)
    assert ops.interp_table(counter, (5, 9), INT32_MIN, INT32_MAX, 4) == 5  # x - origin saturates
    assert counter.saturations == 3


def test_the_ops_benchmark_times_each_fused_op_next_to_its_composition(capsys: pytest.CaptureFixture[str]) -> None:
    """tools/bench/ops.py runs (figures are printed, not asserted) and its
    composition statements give the fused ops' results on its operands."""
    from tools.bench.ops import FUSED, bench_ops

    figures = bench_ops(repeats=1, calls=10)
    assert {f"{name} composition" for name in FUSED} <= set(figures) and set(FUSED) <= set(figures)
    assert all(value > 0 for value in figures.values())
    assert "dot3_requant" in capsys.readouterr().out
