"""The closed fixed-point operator set: the only arithmetic the fixed-point cycle uses.

Plain Python ints, no float, no numpy. Every function has a C twin of the same name with
an ``fxp_`` prefix in ``firmware_ref/c/fxp_ops.h``; both give the same integers on every
input that satisfies the preconditions below (checked by ``tests/firmware_ref/fixed``).

Conventions (docs/fixed_point.md):

- Signals are signed words of ``bits`` bits (1..32, C ``int32_t``), accumulators int64.
- Right shift is arithmetic (floor). Rounding adds half an LSB then shifts: ties go
  toward +inf (ITU mult_r, ARM SMMULR), never ties-to-even.
- Every requantization saturates to its result word; each saturation adds one to
  ``SatCounter.saturations``. ``clamp`` is a designed limit and does not count.
- An int64 accumulator overflow raises ``OverflowError`` (undefined behaviour in C; the
  C twin sets ``acc_overflow`` instead).
- Division truncates toward zero (C's ``/``). Division by zero does not raise: it
  returns the word's max (numerator > 0), min (< 0) or 0 (0 / 0) and counts
  ``SatCounter.div_by_zero``, exactly as the C twin.

Preconditions not checked per call (a check costs about 40 ns, a third of an op): the
arguments are Python ints (convert numpy integers with ``int()`` first: numpy's int64
arithmetic wraps instead of overflowing, and has no ``bit_length``, which the fast paths
use); an argument documented int32 lies in int32, an int64 one in int64. Every op's result is in
range, so a cycle written only in these ops meets them by construction; raw inputs and
coefficient tables are range-checked where they enter. Static parameters (word lengths,
shift counts) are checked by two comparisons on the fast path and a wrong one raises
``ValueError``.

Fused operators (``mac2``, ``mac3``, ``requant``, ``dot2_requant``, ``dot3_requant``,
``interp2``, ``interp_table``; the idea of ITU's L_mac and mac_r) are each defined as an
exact composition of the basic ones, named in their docstring: the same result, the same
counts, and an ``OverflowError`` or ``ValueError`` (same message) exactly when the
composition raises one, on every input that meets the preconditions. They only make one
Python call where the composition makes several.

Speed: each op computes its result with plain int arithmetic and returns it when it is
inside its word (the normal case); a result outside the word, a bad parameter or an
overflow takes the slow path, which is the defining expression itself (``sat`` counts
or raises, a fused op runs its composition). The fast test is ``x.bit_length() < bits``,
i.e. |x| < 2**(bits - 1), cheaper in CPython than two comparisons with a word's ends
(the word's minimum itself takes the slow path, which returns it). The module is written
so that mypyc compiles it to native integer operations (``Final`` constants, no dict
lookups; ``tools/native/build.py``): the compiled build computes the same integers.
"""
from __future__ import annotations

from typing import Final

INT32_MIN: Final = -(1 << 31)
INT32_MAX: Final = (1 << 31) - 1
INT64_MIN: Final = -(1 << 63)
INT64_MAX: Final = (1 << 63) - 1
COUNTER_MAX: Final = (1 << 32) - 1  # counters stop here, like the C twin's uint32_t



class SatCounter:
    """Saturation and division-by-zero counts of the ops; C twin ``fxp_counter_t``.

    Pass one explicitly to every op that can saturate. Counts stop at ``COUNTER_MAX``.
    """

    __slots__ = ("saturations", "div_by_zero")

    def __init__(self) -> None:
        self.saturations = 0
        self.div_by_zero = 0

    def reset(self) -> None:
        """Set both counts to zero."""
        self.saturations = 0
        self.div_by_zero = 0

    def __repr__(self) -> str:
        return f"SatCounter(saturations={self.saturations}, div_by_zero={self.div_by_zero})"


def _bad_parameter(what: str, value: object, allowed: str) -> ValueError:
    return ValueError(f"fixed-point op: {what} {value!r} is outside {allowed}")


def _count_saturation(st: SatCounter) -> None:
    if st.saturations < COUNTER_MAX:
        st.saturations += 1


def sat(st: SatCounter, x: int, bits: int) -> int:
    """``x`` (int64) saturated to a signed word of ``bits`` bits (1..32)."""
    if not 0 < bits <= 32:
        raise _bad_parameter("signed word length", bits, "1..32 bits")
    if x.bit_length() < bits:
        return x
    hi = (1 << (bits - 1)) - 1
    if x > hi:
        _count_saturation(st)
        return hi
    if x < -hi - 1:
        _count_saturation(st)
        return -hi - 1
    return x


def sat_unsigned(st: SatCounter, x: int, bits: int) -> int:
    """``x`` (int64) saturated to an unsigned word of ``bits`` bits (1..32)."""
    if not 0 < bits <= 32:
        raise _bad_parameter("unsigned word length", bits, "1..32 bits")
    hi = (1 << bits) - 1
    if x > hi:
        _count_saturation(st)
        return hi
    if x < 0:
        _count_saturation(st)
        return 0
    return x


def shr_floor(x: int, n: int) -> int:
    """floor(x / 2**n) for int64 ``x``, ``n`` in 0..63 (arithmetic right shift)."""
    if 0 <= n < 64:
        return x >> n
    raise _bad_parameter("shift count", n, "0..63")


def shr_round(x: int, n: int) -> int:
    """floor(x / 2**n + 1/2) for int64 ``x``, ``n`` in 0..63: nearest, ties toward +inf."""
    if 0 <= n < 64:
        return (x + ((1 << n) >> 1)) >> n
    raise _bad_parameter("shift count", n, "0..63")


def shl_sat(st: SatCounter, x: int, n: int, bits: int) -> int:
    """x * 2**n for int64 ``x``, ``n`` in 0..63, saturated to a signed ``bits``-bit word."""
    if 0 <= n < 64:
        return sat(st, x << n, bits)
    raise _bad_parameter("shift count", n, "0..63")


def mul_requant(st: SatCounter, a: int, b: int, n: int, bits: int) -> int:
    """shr_round(a * b, n) saturated to a signed ``bits``-bit word; ``a``, ``b`` int32.

    Q formats: Q fa times Q fb with ``n`` = fa + fb - fr gives Q fr.
    """
    if 0 <= n < 64 and 0 < bits <= 32:
        result = (a * b + ((1 << n) >> 1)) >> n
        if result.bit_length() < bits:
            return result
    return sat(st, shr_round(a * b, n), bits)  # saturates, or raises for a bad parameter


def mac(acc: int, a: int, b: int) -> int:
    """acc + a * b for an int64 ``acc`` and int32 ``a``, ``b``; raises OverflowError
    when the sum leaves int64 (undefined behaviour in C)."""
    result = acc + a * b
    if result.bit_length() < 64 or result == INT64_MIN:
        return result
    raise OverflowError(
        f"int64 accumulator overflow: {acc} + {a} * {b} = {result} is outside int64; "
        "shift the operands further right or scale the coefficients down"
    )


def add_sat(st: SatCounter, a: int, b: int, bits: int) -> int:
    """a + b (int32 each) saturated to a signed ``bits``-bit word."""
    result = a + b
    if 0 < bits <= 32 and result.bit_length() < bits:
        return result
    return sat(st, result, bits)


def sub_sat(st: SatCounter, a: int, b: int, bits: int) -> int:
    """a - b (int32 each) saturated to a signed ``bits``-bit word."""
    result = a - b
    if 0 < bits <= 32 and result.bit_length() < bits:
        return result
    return sat(st, result, bits)


def neg_sat(st: SatCounter, a: int, bits: int) -> int:
    """-a (int32) saturated to a signed ``bits``-bit word: -INT32_MIN gives INT32_MAX."""
    return sat(st, -a, bits)


def abs_sat(st: SatCounter, a: int, bits: int) -> int:
    """|a| (int32) saturated to a signed ``bits``-bit word: |INT32_MIN| gives INT32_MAX."""
    return sat(st, -a if a < 0 else a, bits)


def div_trunc(st: SatCounter, num: int, den: int, bits: int) -> int:
    """num / den (int64 each) truncated toward zero, saturated to a signed ``bits``-bit
    word. den == 0 counts ``div_by_zero`` and saturates the infinite quotient: max for
    num > 0 (one saturation), min for num < 0 (one saturation), 0 for 0 / 0."""
    if den == 0:
        if st.div_by_zero < COUNTER_MAX:
            st.div_by_zero += 1
        return sat(st, INT64_MAX if num > 0 else INT64_MIN if num < 0 else 0, bits)
    quotient = num // den  # floor: one above it toward zero when negative and inexact
    if quotient < 0 and quotient * den != num:
        quotient += 1
    if 0 < bits <= 32 and quotient.bit_length() < bits:
        return quotient
    return sat(st, quotient, bits)


def clamp(x: int, lo: int, hi: int) -> int:
    """``x`` limited to [lo, hi] (int64 each, lo <= hi). A designed limit, not counted."""
    if x < lo:
        if lo > hi:
            raise ValueError(f"clamp: empty range, lo {lo} > hi {hi}")
        return lo
    if x > hi:
        if lo > hi:
            raise ValueError(f"clamp: empty range, lo {lo} > hi {hi}")
        return hi
    return x


def interp(y0: int, y1: int, frac: int, frac_bits: int) -> int:
    """y0 + shr_round((y1 - y0) * frac, frac_bits): linear interpolation in int64.

    ``y0``, ``y1`` int32; ``frac`` in 0..2**frac_bits (unsigned Q frac_bits, 1.0 gives
    y1); ``frac_bits`` in 0..30. The result lies between y0 and y1: never saturates.
    """
    if 0 <= frac_bits <= 30:
        return y0 + (((y1 - y0) * frac + ((1 << frac_bits) >> 1)) >> frac_bits)  # shr_round, inlined for speed
    raise _bad_parameter("fraction length", frac_bits, "0..30 bits")


def locate_breakpoint(x: int, shift: int, n_points: int) -> tuple[int, int]:
    """(index, frac) of int32 ``x`` >= 0 on breakpoints 0, 2**shift, 2*2**shift, ...

    index = x >> shift, frac = x & (2**shift - 1) (Q shift, for ``interp``), clamped at
    both ends: x <= 0 gives (0, 0); x at or past the last breakpoint gives
    (n_points - 2, 2**shift), so that interp returns the last table entry.
    ``shift`` in 0..30, ``n_points`` >= 2.
    """
    if not 0 <= shift <= 30:
        raise _bad_parameter("breakpoint shift", shift, "0..30")
    one = 1 << shift
    if n_points < 2:
        raise _bad_parameter("table size", n_points, "2 or more points")
    if x <= 0:
        return 0, 0
    index = x >> shift
    if index >= n_points - 1:
        return n_points - 2, one
    return index, x & (one - 1)


# --- fused operators: exact compositions of the ones above --------------------------------

def mac2(acc: int, a0: int, b0: int, a1: int, b1: int) -> int:
    """``mac(mac(acc, a0, b0), a1, b1)``: acc + a0 b0 + a1 b1 in int64 (``acc`` int64,
    the factors int32); raises OverflowError when a partial sum leaves int64."""
    first = acc + a0 * b0
    result = first + a1 * b1
    if first.bit_length() < 64 and result.bit_length() < 64:
        return result
    return mac(mac(acc, a0, b0), a1, b1)  # raises, naming the partial sum


def mac3(acc: int, a0: int, b0: int, a1: int, b1: int, a2: int, b2: int) -> int:
    """``mac(mac(mac(acc, a0, b0), a1, b1), a2, b2)`` in int64 (``acc`` int64, the factors
    int32); raises OverflowError when a partial sum leaves int64."""
    first = acc + a0 * b0
    second = first + a1 * b1
    result = second + a2 * b2
    if first.bit_length() < 64 and second.bit_length() < 64 and result.bit_length() < 64:
        return result
    return mac(mac(mac(acc, a0, b0), a1, b1), a2, b2)  # raises, naming the partial sum


def requant(st: SatCounter, x: int, n: int, bits: int) -> int:
    """``sat(st, shr_round(x, n), bits)``: int64 ``x`` rounded (ties toward +inf) from Q f
    to Q f-n, ``n`` in 0..63, saturated to a signed ``bits``-bit word (counted)."""
    if 0 <= n < 64 and 0 < bits <= 32:
        result = (x + ((1 << n) >> 1)) >> n
        if result.bit_length() < bits:
            return result
    return sat(st, shr_round(x, n), bits)  # saturates, or raises for a bad parameter


def dot2_requant(st: SatCounter, a0: int, b0: int, a1: int, b1: int, n: int, bits: int) -> int:
    """``requant(st, mac2(0, a0, b0, a1, b1), n, bits)``: two int32 products summed in
    int64, rounded by ``n`` bits, saturated to a signed ``bits``-bit word (one MAC chain,
    one rounding: a row of a 2x2 matrix times a vector)."""
    acc = a0 * b0 + a1 * b1  # the first partial sum, one int32 product, is always in int64
    if acc.bit_length() < 64 and 0 <= n < 64 and 0 < bits <= 32:
        result = (acc + ((1 << n) >> 1)) >> n
        if result.bit_length() < bits:
            return result
    return requant(st, mac2(0, a0, b0, a1, b1), n, bits)  # saturates or raises


def dot3_requant(st: SatCounter, a0: int, b0: int, a1: int, b1: int, a2: int, b2: int, n: int, bits: int) -> int:
    """``requant(st, mac3(0, a0, b0, a1, b1, a2, b2), n, bits)``: three int32 products
    summed in int64, rounded by ``n`` bits, saturated to a signed ``bits``-bit word."""
    second = a0 * b0 + a1 * b1  # the first partial sum, one int32 product, is always in int64
    acc = second + a2 * b2
    if second.bit_length() < 64 and acc.bit_length() < 64 and 0 <= n < 64 and 0 < bits <= 32:
        result = (acc + ((1 << n) >> 1)) >> n
        if result.bit_length() < bits:
            return result
    return requant(st, mac3(0, a0, b0, a1, b1, a2, b2), n, bits)  # saturates or raises


def interp2(y00: int, y01: int, y10: int, y11: int, frac_i: int, bits_i: int, frac_j: int, bits_j: int) -> int:
    """Bilinear interpolation ``interp(interp(y00, y01, frac_j, bits_j),
    interp(y10, y11, frac_j, bits_j), frac_i, bits_i)``: ``y_ij`` int32 at the corners
    (i along the outer axis, j along the inner one), fractions as for ``interp``
    (0..2**bits, ``bits`` 0..30). Each of the three steps rounds; never saturates."""
    if not (0 <= bits_i <= 30 and 0 <= bits_j <= 30):
        return interp(interp(y00, y01, frac_j, bits_j), interp(y10, y11, frac_j, bits_j), frac_i, bits_i)  # raises
    half_i, half_j = (1 << bits_i) >> 1, (1 << bits_j) >> 1
    low = y00 + (((y01 - y00) * frac_j + half_j) >> bits_j)
    return low + ((((y10 + (((y11 - y10) * frac_j + half_j) >> bits_j)) - low) * frac_i + half_i) >> bits_i)


def interp_table(st: SatCounter, table: tuple[int, ...], x: int, origin: int, shift: int) -> int:
    """``interp(table[i], table[i + 1], frac, shift)`` at ``(i, frac) =
    locate_breakpoint(sub_sat(st, x, origin, 32), shift, len(table))``: int32 ``table``
    values on the breakpoints ``origin + k 2**shift`` (int32 ``x`` and ``origin``,
    ``shift`` 0..30, 2 or more entries), interpolated linearly, held at both ends."""
    offset = x - origin
    n_points = len(table)
    last = n_points - 1
    if offset.bit_length() < 32 and last > 0 and 0 <= shift <= 30:  # sub_sat does not saturate
        if offset <= 0:
            return table[0]
        index = offset >> shift
        if index >= last:
            return table[last]
        low = table[index]
        return low + (((table[index + 1] - low) * (offset & ((1 << shift) - 1)) + ((1 << shift) >> 1)) >> shift)
    index, frac = locate_breakpoint(sub_sat(st, x, origin, 32), shift, n_points)  # saturates or raises
    return interp(table[index], table[index + 1], frac, shift)
