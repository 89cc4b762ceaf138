"""Example cycle for the vector machinery: a fixed-point first-order low-pass.

``state += alpha (x - state)`` with the input ``x`` in Q15 (int16), the coefficient
``alpha`` in Q15 (0..32767, a case parameter), the state in Q23 (int32, 8 guard bits)
and the output ``y`` in Q15 (int16), written only with the operators of
``firmware_ref.fixed.ops``. Its C twin is the cycle in ``tools/vectors/harness_example.c``.
The machinery's own tests and docs/vectors.md run on it: small and fast, and proof that
the machinery does not care what the cycle computes.
"""
from __future__ import annotations

import random
from collections.abc import Mapping

from firmware_ref.fixed.ops import SatCounter, mac, sat, shl_sat, shr_round, sub_sat
from firmware_ref.period import TS_US
from tools.vectors.spec import Case, Column, CycleSpec

VERSION = "1"
GUARD_BITS = 8  # state Q23 = input Q15 << 8
ALPHA_FRACTION = 15
STATE_LIMIT = 1 << 23  # the state stays in -2^23 .. 2^23 - 1 (a convex combination)
# Derived (our choice for the example): coefficients for cutoff f at Ts = 10 ms, quantized
# once, round(2^15 (1 - exp(-2 pi f Ts))).
ALPHA_1_HZ = 1996
ALPHA_10_HZ = 15287

SPEC = CycleSpec(
    parameters=(
        Column("alpha", 16, ALPHA_FRACTION, minimum=0, maximum=(1 << 15) - 1,
               description="filter coefficient, Q15 (1 - exp(-2 pi f_c Ts))"),
        Column("initial", 32, 15 + GUARD_BITS, minimum=-STATE_LIMIT, maximum=STATE_LIMIT - 1,
               description="state at reset, Q23 (1.0 = full scale)"),
    ),
    inputs=(Column("x", 16, 15, description="input sample, Q15 (1.0 = full scale)"),),
    outputs=(
        Column("y", 16, 15, description="filtered output, Q15"),
        Column("state", 32, 15 + GUARD_BITS, minimum=-STATE_LIMIT, maximum=STATE_LIMIT - 1,
               description="filter state after the cycle, Q23"),
        Column("saturations", 32, 0, signed=False,
               description="saturation count since reset (SatCounter.saturations)"),
    ),
    ts_us=TS_US,
    rounding=("error = (x << 8) - state (int32, saturating); acc = state * 2^15 + alpha * "
              "error exactly in int64 (Q38); state = shr_round(acc, 15) and "
              "y = shr_round(state, 8): add half an LSB, then arithmetic shift (ties "
              "toward +inf, never ties-to-even); every requantization saturates to its "
              "word and counts; operators of firmware_ref/fixed/ops.py and "
              "firmware_ref/c/fxp_ops.h"),
)


class IirLowpass:
    """The filter as an in-process implementation (``reset(params)``, ``step(inputs)``)."""

    def __init__(self) -> None:
        self._counter = SatCounter()
        self._alpha = 0
        self._state = 0

    def reset(self, params: Mapping[str, int]) -> None:
        """Coefficient ``alpha`` (Q15) and state ``initial`` (Q23); zero counts."""
        self._alpha = params["alpha"]
        self._state = params["initial"]
        self._counter.reset()

    def step(self, inputs: tuple[int, ...]) -> tuple[int, int, int]:
        """One cycle on (x Q15,): returns (y Q15, state Q23, saturation count)."""
        (sample,) = inputs
        st = self._counter
        error = sub_sat(st, shl_sat(st, sample, GUARD_BITS, 32), self._state, 32)
        acc = mac(mac(0, self._state, 1 << ALPHA_FRACTION), self._alpha, error)
        self._state = sat(st, shr_round(acc, ALPHA_FRACTION), 32)
        output = sat(st, shr_round(self._state, GUARD_BITS), 16)
        return output, self._state, st.saturations


def cases(seed: int) -> list[Case]:
    """The example's vector cases; the random streams come from ``random.Random(seed)``
    (MT19937 ``getrandbits``, stable across Python versions)."""
    rng = random.Random(seed)

    def noise(n: int) -> list[tuple[int]]:
        """``n`` uniform int16 samples (16 random bits read as two's complement)."""
        return [(SPEC.inputs[0].from_hex(f"{rng.getrandbits(16):04X}"),) for _ in range(n)]

    full_scale = (1 << 15) - 1
    return [
        Case("step_1hz", "1 Hz low-pass: steps 0 -> +0.5 -> -0.25 of full scale",
             {"alpha": ALPHA_1_HZ, "initial": 0},
             [(0,)] * 20 + [(16384,)] * 300 + [(-8192,)] * 300),
        Case("full_scale", "10 Hz low-pass from the largest state: output saturation, "
                           "then full-scale steps both ways",
             {"alpha": ALPHA_10_HZ, "initial": STATE_LIMIT - 1},
             [(full_scale,)] * 100 + [(-full_scale - 1,)] * 100 + [(full_scale,)] * 100),
        Case("ties", "alpha = 0.5: every odd state makes a rounding tie (ties toward +inf)",
             {"alpha": 1 << 14, "initial": 3}, [(0,)] * 8 + noise(500)),
        Case("noise_1hz", "1 Hz low-pass on seeded full-scale white noise",
             {"alpha": ALPHA_1_HZ, "initial": -12345}, noise(1000)),
        Case("alpha_zero", "alpha = 0: the state holds its initial value",
             {"alpha": 0, "initial": -STATE_LIMIT}, noise(50)),
        Case("alpha_max", "largest alpha: the output follows the input within an LSB",
             {"alpha": (1 << 15) - 1, "initial": 1}, noise(200)),
    ]
