/*
 * fxp_ops.h - the closed fixed-point operator set, C twin of firmware_ref/fixed/ops.py.
 *
 * Each fxp_<name> gives the same integers as the Python <name> on every input that
 * meets the preconditions below (tests/fixed/test_ops_c_twin.py compares them on
 * vectors). C99, no floats, no undefined behaviour, no implementation-defined
 * behaviour: right shifts of negative values are written as floor explicitly, left
 * shifts only touch non-negative values, every product fits its int64_t.
 *
 * Conventions (docs/fixed_point.md):
 *  - signals are signed words of `bits` bits (1..32) held in int32_t; accumulators
 *    int64_t;
 *  - right shift is floor; rounding adds half an LSB then shifts (ties toward +inf);
 *  - every requantization saturates to its result word and counts one saturation in
 *    the caller's fxp_counter_t (the counter is always passed explicitly);
 *  - an int64 accumulator overflow in fxp_mac counts acc_overflow and returns the
 *    saturated int64 (the Python reference raises OverflowError there);
 *  - division truncates toward zero; division by zero counts div_by_zero and
 *    saturates the infinite quotient (max, min, or 0 for 0 / 0).
 *
 * Preconditions (the Python reference raises ValueError on the first two): word
 * length `bits` 1..32; shift counts 0..63 (interp's frac_bits and the breakpoint
 * shift 0..30); clamp needs lo <= hi; interp needs 0 <= frac <= 2^frac_bits;
 * locate_breakpoint needs n_points >= 2.
 *
 * Fused operators (fxp_mac2, fxp_mac3, fxp_requant, fxp_dot2_requant,
 * fxp_dot3_requant, fxp_interp2, fxp_interp_table) are written as the composition
 * they are defined by, so they give the same integers and counts by construction.
 *
 * Every operator function is FXP_INLINE: static inline, and forced inline under gcc
 * and clang, so that a plain -O2 build inlines them even into a large caller. Their
 * exceptional paths (a saturation, an overflow, a division by zero or by -1) are marked
 * FXP_UNLIKELY, so that gcc and clang lay them out of the straight-line code. fxp_mac and
 * fxp_sat on a 32-bit word test with __builtin_add_overflow where the compiler has it (an
 * add or a sign extension, then one branch), with comparisons elsewhere or when
 * FXP_PORTABLE is defined before this header: the same results either way.
 */
#ifndef FXP_OPS_H
#define FXP_OPS_H

#include <stdint.h>

#ifdef __GNUC__
#define FXP_INLINE static inline __attribute__((always_inline))
#define FXP_UNLIKELY(condition) __builtin_expect(!!(condition), 0)
#else
#define FXP_INLINE static inline
#define FXP_UNLIKELY(condition) (condition)
#endif

/* overflow tests of fxp_mac and fxp_sat: __builtin_add_overflow (gcc >= 5, clang), unless FXP_PORTABLE */
#ifndef FXP_PORTABLE
#if defined(__has_builtin)
#if __has_builtin(__builtin_add_overflow)
#define FXP_ADD_OVERFLOW_BUILTIN
#endif
#elif defined(__GNUC__) && __GNUC__ >= 5
#define FXP_ADD_OVERFLOW_BUILTIN
#endif
#endif

/* Saturation and error counts; each count stops at UINT32_MAX. Python: SatCounter. */
typedef struct {
    uint32_t saturations;  /* results clipped to their word */
    uint32_t div_by_zero;  /* fxp_div_trunc calls with den == 0 */
    uint32_t acc_overflow; /* fxp_mac sums outside int64 (Python raises instead) */
} fxp_counter_t;

/* Table position from fxp_locate_breakpoint: entry index and fraction Q shift. */
typedef struct {
    int32_t index;
    int32_t frac;
} fxp_breakpoint_t;

FXP_INLINE void fxp_count_(uint32_t *count)
{
    if (*count < UINT32_MAX) {
        ++*count;
    }
}

/* x fits int32_t (with the builtin: one sign extension and one comparison). */
FXP_INLINE int fxp_fits_int32_(int64_t x)
{
#ifdef FXP_ADD_OVERFLOW_BUILTIN
    int32_t narrow;
    return !__builtin_add_overflow(x, 0, &narrow);
#else
    return x >= INT32_MIN && x <= INT32_MAX;
#endif
}

/* x saturated to a signed word of `bits` bits (1..32). */
FXP_INLINE int32_t fxp_sat(fxp_counter_t *st, int64_t x, int bits)
{
    const uint64_t half_range = UINT64_C(1) << (bits - 1); /* 2^(bits-1) */
    /* -2^(bits-1) <= x < 2^(bits-1): one wrapping unsigned comparison, or the int32_t test */
    if (!FXP_UNLIKELY(bits == 32 ? !fxp_fits_int32_(x) : (uint64_t)x + half_range >= 2u * half_range)) {
        return (int32_t)x;
    }
    fxp_count_(&st->saturations);
    return x < 0 ? (int32_t)-(int64_t)half_range : (int32_t)(half_range - 1u);
}

/* x saturated to an unsigned word of `bits` bits (1..32). */
FXP_INLINE uint32_t fxp_sat_unsigned(fxp_counter_t *st, int64_t x, int bits)
{
    const int64_t hi = (int64_t)((UINT64_C(1) << bits) - 1u);
    if (FXP_UNLIKELY(x > hi)) {
        fxp_count_(&st->saturations);
        return (uint32_t)hi;
    }
    if (FXP_UNLIKELY(x < 0)) {
        fxp_count_(&st->saturations);
        return 0u;
    }
    return (uint32_t)x;
}

/* floor(x / 2^n), n 0..63, on any compiler (no reliance on arithmetic >>). */
FXP_INLINE int64_t fxp_shr_floor(int64_t x, int n)
{
    return x >= 0 ? x >> n : -1 - ((-1 - x) >> n);
}

/* floor(x / 2^n + 1/2), n 0..63: nearest, ties toward +inf. Computed as
 * floor((floor(x / 2^(n-1)) + 1) / 2), so x + 2^(n-1) is never formed and cannot
 * overflow (n = 1 adds bit 0 of x to the floor instead). */
FXP_INLINE int64_t fxp_shr_round(int64_t x, int n)
{
    if (n == 0) {
        return x;
    }
    if (n == 1) {
        return fxp_shr_floor(x, 1) + (int64_t)((uint64_t)x & 1u);
    }
    return fxp_shr_floor(fxp_shr_floor(x, n - 1) + 1, 1);
}

/* x * 2^n, n 0..63, saturated to a signed `bits`-bit word. */
FXP_INLINE int32_t fxp_shl_sat(fxp_counter_t *st, int64_t x, int n, int bits)
{
    const int64_t half_range = (int64_t)(UINT64_C(1) << (bits - 1)); /* 2^(bits-1) */
    if (FXP_UNLIKELY(x > (half_range - 1) >> n)) {
        return fxp_sat(st, INT64_MAX, bits);
    }
    if (FXP_UNLIKELY(x < -(half_range >> n))) {
        return fxp_sat(st, INT64_MIN, bits);
    }
    return (int32_t)(x >= 0 ? x << n : -((-x) << n)); /* fits: no negative shifted */
}

/* shr_round(a * b, n) saturated to a signed `bits`-bit word: Qfa * Qfb with
 * n = fa + fb - fr gives Qfr. */
FXP_INLINE int32_t fxp_mul_requant(fxp_counter_t *st, int32_t a, int32_t b, int n,
                                      int bits)
{
    /* shr_round(x, n) = shr_floor(x + 2^(n-1), n) for n <= 62: |a b| <= 2^62, so the sum fits */
    const int64_t product = (int64_t)a * b;
    return fxp_sat(st, n <= 62 ? fxp_shr_floor(product + (int64_t)((UINT64_C(1) << n) >> 1), n)
                               : fxp_shr_round(product, n), bits);
}

/* acc + a * b in int64; an overflow (tested, never formed) is counted in acc_overflow
 * and gives INT64_MAX (product > 0) or INT64_MIN (product < 0). */
FXP_INLINE int64_t fxp_mac(fxp_counter_t *st, int64_t acc, int32_t a, int32_t b)
{
    const int64_t product = (int64_t)a * b;
#ifdef FXP_ADD_OVERFLOW_BUILTIN
    int64_t sum;
    if (!FXP_UNLIKELY(__builtin_add_overflow(acc, product, &sum))) {
        return sum;
    }
#else
    if (!FXP_UNLIKELY(product > 0 ? acc > INT64_MAX - product : acc < INT64_MIN - product)) {
        return acc + product;
    }
#endif
    fxp_count_(&st->acc_overflow);
    return product > 0 ? INT64_MAX : INT64_MIN;
}

/* a + b saturated to a signed `bits`-bit word. */
FXP_INLINE int32_t fxp_add_sat(fxp_counter_t *st, int32_t a, int32_t b, int bits)
{
    return fxp_sat(st, (int64_t)a + b, bits);
}

/* a - b saturated to a signed `bits`-bit word. */
FXP_INLINE int32_t fxp_sub_sat(fxp_counter_t *st, int32_t a, int32_t b, int bits)
{
    return fxp_sat(st, (int64_t)a - b, bits);
}

/* -a saturated to a signed `bits`-bit word (-INT32_MIN gives INT32_MAX). */
FXP_INLINE int32_t fxp_neg_sat(fxp_counter_t *st, int32_t a, int bits)
{
    return fxp_sat(st, -(int64_t)a, bits);
}

/* |a| saturated to a signed `bits`-bit word (|INT32_MIN| gives INT32_MAX). */
FXP_INLINE int32_t fxp_abs_sat(fxp_counter_t *st, int32_t a, int bits)
{
    return fxp_sat(st, a < 0 ? -(int64_t)a : (int64_t)a, bits);
}

/* num / den truncated toward zero, saturated to a signed `bits`-bit word.
 * den == 0: counts div_by_zero, then saturates +inf / -inf (counted) or gives 0. */
FXP_INLINE int32_t fxp_div_trunc(fxp_counter_t *st, int64_t num, int64_t den, int bits)
{
    if (FXP_UNLIKELY(den == 0)) {
        fxp_count_(&st->div_by_zero);
        return fxp_sat(st, num > 0 ? INT64_MAX : num < 0 ? INT64_MIN : 0, bits);
    }
    if (FXP_UNLIKELY(den == -1)) { /* INT64_MIN / -1 overflows int64 */
        return fxp_sat(st, num == INT64_MIN ? INT64_MAX : -num, bits);
    }
    return fxp_sat(st, num / den, bits);
}

/* x limited to [lo, hi], lo <= hi. A designed limit: not counted. */
FXP_INLINE int64_t fxp_clamp(int64_t x, int64_t lo, int64_t hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}

/* fxp_interp in int64, for fxp_interp2: its int32 results are operands of the next
 * one without a narrowing and widening between (y0, y1 in int32). */
FXP_INLINE int64_t fxp_interp_(int64_t y0, int64_t y1, int32_t frac, int frac_bits)
{
    /* shr_round(x, n) = shr_floor(x + 2^(n-1), n) here: |x| <= 2^32 * 2^30, so the sum fits */
    const int64_t half = (int64_t)((UINT64_C(1) << frac_bits) >> 1);
    return y0 + fxp_shr_floor((y1 - y0) * frac + half, frac_bits);
}

/* y0 + shr_round((y1 - y0) * frac, frac_bits) in int64; frac 0..2^frac_bits (unsigned
 * Q frac_bits), frac_bits 0..30. Lies between y0 and y1: never saturates. */
FXP_INLINE int32_t fxp_interp(int32_t y0, int32_t y1, int32_t frac, int frac_bits)
{
    return (int32_t)fxp_interp_(y0, y1, frac, frac_bits);
}

/* Position of x on breakpoints 0, 2^shift, 2 * 2^shift, ... (n_points of them):
 * index = x >> shift, frac = x & (2^shift - 1), clamped at both ends (x <= 0 gives
 * {0, 0}; at or past the last breakpoint {n_points - 2, 2^shift}). shift 0..30. */
FXP_INLINE fxp_breakpoint_t fxp_locate_breakpoint(int32_t x, int shift, int32_t n_points)
{
    fxp_breakpoint_t bp = {0, 0};
    if (x <= 0) {
        return bp;
    }
    bp.index = x >> shift;
    if (bp.index >= n_points - 1) {
        bp.index = n_points - 2;
        bp.frac = (int32_t)1 << shift;
    } else {
        bp.frac = x & (((int32_t)1 << shift) - 1);
    }
    return bp;
}

/* --- fused operators: each is the composition it is defined by ----------------------- */

/* fxp_mac(fxp_mac(acc, a0, b0), a1, b1). */
FXP_INLINE int64_t fxp_mac2(fxp_counter_t *st, int64_t acc, int32_t a0, int32_t b0, int32_t a1, int32_t b1)
{
    return fxp_mac(st, fxp_mac(st, acc, a0, b0), a1, b1);
}

/* fxp_mac(fxp_mac(fxp_mac(acc, a0, b0), a1, b1), a2, b2). */
FXP_INLINE int64_t fxp_mac3(fxp_counter_t *st, int64_t acc, int32_t a0, int32_t b0, int32_t a1, int32_t b1,
                            int32_t a2, int32_t b2)
{
    return fxp_mac(st, fxp_mac2(st, acc, a0, b0, a1, b1), a2, b2);
}

/* The three requantizing forms are macros that expand to their composition where they
 * are used, so they are that composition even for a build that redefines a basic
 * operator after this header (tests/fixed/test_vectors_controller.py perturbs
 * fxp_shr_round that way). Types are those of the functions they call; `st` is
 * evaluated more than once: pass a plain pointer. */

/* int32_t fxp_requant(fxp_counter_t *st, int64_t x, int n, int bits):
 * fxp_sat(fxp_shr_round(x, n), bits): round by n bits (ties toward +inf), saturate. */
#define fxp_requant(st, x, n, bits) fxp_sat((st), fxp_shr_round((x), (n)), (bits))

/* int32_t fxp_dot2_requant(fxp_counter_t *st, int32_t a0, b0, a1, b1, int n, int bits):
 * fxp_requant(fxp_mac2(0, a0, b0, a1, b1), n, bits): a0 b0 + a1 b1, one rounding. */
#define fxp_dot2_requant(st, a0, b0, a1, b1, n, bits) \
    fxp_requant((st), fxp_mac2((st), 0, (a0), (b0), (a1), (b1)), (n), (bits))

/* int32_t fxp_dot3_requant(fxp_counter_t *st, int32_t a0, b0, a1, b1, a2, b2, int n, int bits):
 * fxp_requant(fxp_mac3(0, a0, b0, a1, b1, a2, b2), n, bits): a0 b0 + a1 b1 + a2 b2, one rounding. */
#define fxp_dot3_requant(st, a0, b0, a1, b1, a2, b2, n, bits) \
    fxp_requant((st), fxp_mac3((st), 0, (a0), (b0), (a1), (b1), (a2), (b2)), (n), (bits))

/* Bilinear interpolation: fxp_interp(fxp_interp(y00, y01, frac_j, bits_j),
 * fxp_interp(y10, y11, frac_j, bits_j), frac_i, bits_i); y_ij at the corners, i along the
 * outer axis, j along the inner one. */
FXP_INLINE int32_t fxp_interp2(int32_t y00, int32_t y01, int32_t y10, int32_t y11, int32_t frac_i, int bits_i,
                               int32_t frac_j, int bits_j)
{
    return (int32_t)fxp_interp_(fxp_interp_(y00, y01, frac_j, bits_j), fxp_interp_(y10, y11, frac_j, bits_j),
                                frac_i, bits_i);
}

/* Table lookup: fxp_interp(table[i], table[i + 1], frac, shift) at {i, frac} =
 * fxp_locate_breakpoint(fxp_sub_sat(x, origin, 32), shift, n_points): n_points >= 2 values
 * on the breakpoints origin + k 2^shift, shift 0..30, held at both ends. */
FXP_INLINE int32_t fxp_interp_table(fxp_counter_t *st, const int32_t *table, int32_t n_points, int32_t x,
                                    int32_t origin, int shift)
{
    const fxp_breakpoint_t bp = fxp_locate_breakpoint(fxp_sub_sat(st, x, origin, 32), shift, n_points);
    return fxp_interp(table[bp.index], table[bp.index + 1], bp.frac, shift);
}

#endif /* FXP_OPS_H */
