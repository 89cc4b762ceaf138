"""The Python operator set against answers computed independently (exact rationals).

Each oracle below uses fractions.Fraction and math.floor/trunc, not the shifts and
tables of ops.py, so a shared mistake is unlikely.
"""
from __future__ import annotations

import ast
import inspect
import math
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_ref.fixed import ops
from tools.native.groups import FIXED
from firmware_ref.fixed.ops import (COUNTER_MAX, INT32_MAX, INT32_MIN, INT64_MAX,
                                    INT64_MIN, SatCounter)

HALF = Fraction(1, 2)
I32 = st.integers(INT32_MIN, INT32_MAX)
I64 = st.integers(INT64_MIN, INT64_MAX)
WORD = st.integers(1, 32)
SHIFT = st.integers(0, 63)
EXACT = settings(max_examples=300, derandomize=True, deadline=None)


def word_range(bits: int) -> tuple[int, int]:
    return -(2 ** (bits - 1)), 2 ** (bits - 1) - 1


def saturated(exact: int, bits: int) -> tuple[int, int]:
    """(expected result, expected saturation count) for an exact integer result."""
    lo, hi = word_range(bits)
    return min(max(exact, lo), hi), int(not lo <= exact <= hi)


def check_counted(result: int, counter: SatCounter, exact: int, bits: int) -> None:
    assert (result, counter.saturations) == saturated(exact, bits)


# --- known answers -----------------------------------------------------------------

@pytest.mark.parametrize(("x", "n", "expected"), [
    (5, 1, 3), (-5, 1, -2), (3, 1, 2), (-3, 1, -1), (1, 1, 1), (-1, 1, 0),
    (6, 2, 2), (-6, 2, -1), (7, 2, 2), (-7, 2, -2), (5, 2, 1), (-5, 2, -1),
    (123, 0, 123), (INT64_MAX, 63, 1), (INT64_MIN, 63, -1), (-(1 << 62), 63, 0),
])
def test_shr_round_ties_go_toward_plus_infinity(x: int, n: int, expected: int) -> None:
    assert ops.shr_round(x, n) == expected


def test_shr_round_differs_from_pythons_round_on_ties() -> None:
    assert round(2.5) == 2 and ops.shr_round(5, 1) == 3  # ties-to-even never leaks in


@pytest.mark.parametrize(("x", "n", "expected"), [
    (-1, 1, -1), (-2, 1, -1), (-3, 1, -2), (7, 1, 3), (INT64_MIN, 63, -1), (-1, 63, -1),
])
def test_shr_floor_is_floor(x: int, n: int, expected: int) -> None:
    assert ops.shr_floor(x, n) == expected


@pytest.mark.parametrize(("a", "b", "n", "bits", "expected", "saturations"), [
    (16384, 16384, 15, 16, 8192, 0),           # Q15: 0.5 * 0.5 = 0.25
    (-32768, -32768, 15, 16, 32767, 1),        # Q15: -1 * -1 saturates
    (-32768, 16384, 15, 16, -16384, 0),
    (1, 1, 1, 32, 1, 0), (-1, 1, 1, 32, 0, 0),  # +-0.5 LSB ties
    (3, 1, 1, 32, 2, 0), (-3, 1, 1, 32, -1, 0),
    (INT32_MIN, INT32_MIN, 31, 32, INT32_MAX, 1),
    (INT32_MIN, INT32_MAX, 31, 32, -INT32_MAX, 0),
])
def test_mul_requant_known(a: int, b: int, n: int, bits: int, expected: int,
                           saturations: int) -> None:
    counter = SatCounter()
    assert ops.mul_requant(counter, a, b, n, bits) == expected
    assert counter.saturations == saturations


@pytest.mark.parametrize(("num", "den", "expected"), [
    (-7, 2, -3), (7, -2, -3), (-7, -2, 3), (7, 2, 3), (0, 5, 0), (-1, 3, 0),
])
def test_div_trunc_truncates_toward_zero_not_floor(num: int, den: int, expected: int) -> None:
    assert ops.div_trunc(SatCounter(), num, den, 32) == expected  # -7 // 2 would be -4


@pytest.mark.parametrize(("num", "expected", "saturations"), [
    (5, 32767, 1), (-5, -32768, 1), (0, 0, 0),
])
def test_div_by_zero_saturates_and_counts(num: int, expected: int, saturations: int) -> None:
    counter = SatCounter()
    assert ops.div_trunc(counter, num, 0, 16) == expected
    assert (counter.saturations, counter.div_by_zero) == (saturations, 1)


def test_div_int64_min_by_minus_one_saturates() -> None:
    counter = SatCounter()
    assert ops.div_trunc(counter, INT64_MIN, -1, 32) == INT32_MAX
    assert counter.saturations == 1


@pytest.mark.parametrize("op", [ops.abs_sat, ops.neg_sat])
def test_abs_and_neg_of_int_min_saturate(op) -> None:
    counter = SatCounter()
    assert op(counter, INT32_MIN, 32) == INT32_MAX
    assert counter.saturations == 1
    assert op(counter, -32768, 16) == 32767
    assert counter.saturations == 2


def test_mac_raises_on_int64_overflow_both_ways() -> None:
    assert ops.mac(INT64_MAX - 6, 2, 3) == INT64_MAX
    assert ops.mac(INT64_MIN + 6, -2, 3) == INT64_MIN
    with pytest.raises(OverflowError, match="int64 accumulator overflow"):
        ops.mac(INT64_MAX - 5, 2, 3)
    with pytest.raises(OverflowError, match="int64 accumulator overflow"):
        ops.mac(INT64_MIN + 5, -2, 3)


def test_shl_sat_never_shifts_into_the_sign() -> None:
    counter = SatCounter()
    assert ops.shl_sat(counter, -1, 31, 32) == INT32_MIN and counter.saturations == 0
    assert ops.shl_sat(counter, 1, 31, 32) == INT32_MAX and counter.saturations == 1
    assert ops.shl_sat(counter, -1, 63, 32) == INT32_MIN and counter.saturations == 2
    assert ops.shl_sat(counter, 0, 63, 32) == 0 and counter.saturations == 2


def test_interp_hits_both_ends_and_rounds_half_up() -> None:
    assert ops.interp(-100, 300, 0, 12) == -100
    assert ops.interp(-100, 300, 4096, 12) == 300
    assert ops.interp(0, 1, 1, 1) == 1       # 0.5 -> 1
    assert ops.interp(0, -1, 1, 1) == 0      # -0.5 -> 0
    assert ops.interp(INT32_MIN, INT32_MAX, 1 << 30, 30) == INT32_MAX


def test_locate_breakpoint_clamps_at_both_ends() -> None:
    assert ops.locate_breakpoint(-5, 12, 4) == (0, 0)
    assert ops.locate_breakpoint(0, 12, 4) == (0, 0)
    assert ops.locate_breakpoint(4096 + 7, 12, 4) == (1, 7)
    assert ops.locate_breakpoint(3 * 4096, 12, 4) == (2, 4096)   # last breakpoint
    assert ops.locate_breakpoint(INT32_MAX, 12, 4) == (2, 4096)


def test_clamp_does_not_count_and_rejects_an_empty_range() -> None:
    assert [ops.clamp(x, -3, 5) for x in (-9, -3, 0, 5, 9)] == [-3, -3, 0, 5, 5]
    with pytest.raises(ValueError, match="empty range"):
        ops.clamp(0, 5, -3)


def test_counters_stop_at_counter_max_and_reset() -> None:
    counter = SatCounter()
    counter.saturations = counter.div_by_zero = COUNTER_MAX
    ops.sat(counter, 1 << 40, 32)
    ops.div_trunc(counter, 1, 0, 32)
    assert (counter.saturations, counter.div_by_zero) == (COUNTER_MAX, COUNTER_MAX)
    counter.reset()
    assert (counter.saturations, counter.div_by_zero) == (0, 0)


@pytest.mark.parametrize(("call", "message"), [
    (lambda c: ops.sat(c, 0, 0), "signed word length 0"),
    (lambda c: ops.sat(c, 0, 33), "signed word length 33"),
    (lambda c: ops.sat_unsigned(c, 0, 0), "unsigned word length 0"),
    (lambda c: ops.add_sat(c, 1, 2, 64), "signed word length 64"),
    (lambda c: ops.shr_round(1, 64), "shift count 64"),
    (lambda c: ops.shr_floor(1, -1), "shift count -1"),
    (lambda c: ops.shl_sat(c, 1, 64, 32), "shift count 64"),
    (lambda c: ops.mul_requant(c, 1, 1, 64, 32), "shift count 64"),
    (lambda c: ops.interp(0, 1, 0, 31), "fraction length 31"),
    (lambda c: ops.locate_breakpoint(0, 31, 4), "breakpoint shift 31"),
    (lambda c: ops.locate_breakpoint(0, 4, 1), "table size 1"),
])
def test_bad_static_parameters_raise_a_clear_value_error(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call(SatCounter())


# --- properties against exact rationals --------------------------------------------

@EXACT
@given(x=I64, bits=WORD)
def test_sat_counts_exactly_when_clipping(x: int, bits: int) -> None:
    counter = SatCounter()
    check_counted(ops.sat(counter, x, bits), counter, x, bits)


@EXACT
@given(x=I64, bits=WORD)
def test_sat_unsigned(x: int, bits: int) -> None:
    counter = SatCounter()
    result = ops.sat_unsigned(counter, x, bits)
    assert result == min(max(x, 0), 2 ** bits - 1)
    assert counter.saturations == int(result != x)


@EXACT
@given(x=I64, n=SHIFT)
def test_shifts_against_exact_division(x: int, n: int) -> None:
    assert ops.shr_floor(x, n) == math.floor(Fraction(x, 2 ** n))
    assert ops.shr_round(x, n) == math.floor(Fraction(x, 2 ** n) + HALF)


@EXACT
@given(x=I64, n=SHIFT, bits=WORD)
def test_shl_sat(x: int, n: int, bits: int) -> None:
    counter = SatCounter()
    check_counted(ops.shl_sat(counter, x, n, bits), counter, x * 2 ** n, bits)


@EXACT
@given(a=I32, b=I32, n=SHIFT, bits=WORD)
def test_mul_requant(a: int, b: int, n: int, bits: int) -> None:
    counter = SatCounter()
    exact = math.floor(Fraction(a * b, 2 ** n) + HALF)
    check_counted(ops.mul_requant(counter, a, b, n, bits), counter, exact, bits)


@EXACT
@given(acc=I64, a=I32, b=I32)
def test_mac_exact_or_raises(acc: int, a: int, b: int) -> None:
    exact = acc + a * b
    if -(2 ** 63) <= exact < 2 ** 63:
        assert ops.mac(acc, a, b) == exact
    else:
        with pytest.raises(OverflowError):
            ops.mac(acc, a, b)


@EXACT
@given(a=I32, b=I32, bits=WORD)
def test_add_sub_neg_abs(a: int, b: int, bits: int) -> None:
    for op, args, exact in [(ops.add_sat, (a, b), a + b), (ops.sub_sat, (a, b), a - b),
                            (ops.neg_sat, (a,), -a), (ops.abs_sat, (a,), abs(a))]:
        counter = SatCounter()
        check_counted(op(counter, *args, bits), counter, exact, bits)


@EXACT
@given(num=I64, den=st.one_of(st.integers(-9, 9), I64), bits=WORD)
def test_div_trunc(num: int, den: int, bits: int) -> None:
    counter = SatCounter()
    result = ops.div_trunc(counter, num, den, bits)
    lo, hi = word_range(bits)
    if den == 0:
        assert result == (hi if num > 0 else lo if num < 0 else 0)
        assert (counter.saturations, counter.div_by_zero) == (int(num != 0), 1)
    else:
        check_counted(result, counter, math.trunc(Fraction(num, den)), bits)
        assert counter.div_by_zero == 0


@EXACT
@given(x=I64, lo=I64, hi=I64)
def test_clamp(x: int, lo: int, hi: int) -> None:
    lo, hi = sorted((lo, hi))
    assert ops.clamp(x, lo, hi) == sorted((lo, x, hi))[1]


@EXACT
@given(y0=I32, y1=I32, data=st.data())
def test_interp(y0: int, y1: int, data: st.DataObject) -> None:
    frac_bits = data.draw(st.integers(0, 30))
    frac = data.draw(st.integers(0, 2 ** frac_bits))
    result = ops.interp(y0, y1, frac, frac_bits)
    assert result == math.floor(y0 + (y1 - y0) * Fraction(frac, 2 ** frac_bits) + HALF)
    assert min(y0, y1) <= result <= max(y0, y1)


@EXACT
@given(x=I32, shift=st.integers(0, 30), n_points=st.integers(2, 1 << 16))
def test_locate_breakpoint(x: int, shift: int, n_points: int) -> None:
    step = 2 ** shift
    clipped = min(max(x, 0), (n_points - 1) * step)
    index = min(clipped // step, n_points - 2)
    assert ops.locate_breakpoint(x, shift, n_points) == (index, clipped - index * step)


# --- the module itself -------------------------------------------------------------

def test_ops_module_has_no_float_no_true_division_and_no_imports() -> None:
    tree = ast.parse(FIXED.source_path("ops").read_text())  # the source, also of a compiled build
    for node in ast.walk(tree):
        assert not (isinstance(node, ast.Constant) and isinstance(node.value, float))
        assert not isinstance(node, (ast.Div, ast.Pow))
        assert not (isinstance(node, ast.Name) and node.id in {"float", "round", "divmod"})
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            assert isinstance(node, ast.ImportFrom) and node.module in ("__future__", "typing")
