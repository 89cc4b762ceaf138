"""Python reference vs C twin: every operator on edge-case and random vectors.

The C vector runner (firmware_ref/c/test_ops.c around fxp_ops.h) is compiled with gcc
(the strict C99 flags) plain -O2, with -fsanitize=undefined,address and portable, and fed
one op a line through a pipe; its output must equal the Python reference's, counters included.
"""
from __future__ import annotations

import functools
import inspect
import itertools
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import firmware_ref
from firmware_ref.fixed import ops
from firmware_ref.fixed.ops import COUNTER_MAX, INT32_MAX, INT32_MIN, INT64_MAX, INT64_MIN
from tools.vectors.targets import makefile_flags

C_DIR = Path(firmware_ref.__file__).parent / "c"
BUILDS = {
    "O2": ["-O2"],
    "sanitized": list(makefile_flags(C_DIR / "Makefile", "SANITIZE")),
    "portable": ["-O2", "-DFXP_PORTABLE"],  # plain C99 comparisons instead of the overflow builtins
}
OP_NAMES = ["sat", "sat_unsigned", "shr_floor", "shr_round", "shl_sat", "mul_requant",
            "mac", "add_sat", "sub_sat", "neg_sat", "abs_sat", "div_trunc", "clamp",
            "interp", "locate_breakpoint",
            "mac2", "mac3", "requant", "dot2_requant", "dot3_requant", "interp2", "interp_table"]
#: the runner takes interp_table's table last, after its length: x origin shift n t0 .. t(n-1)
MAX_TABLE = 32  # test_ops.c
#: calls a batch (Runner.call_many): their answers, at most 4 int64 results and 3 counters of
#: about 20 characters each, stay below the 64 KiB of a Linux pipe
BATCH_LINES = 256

I32_EDGES = [INT32_MIN, INT32_MIN + 1, -(1 << 30), -65536, -32769, -32768, -3, -2, -1,
             0, 1, 2, 3, 32767, 32768, 65535, 1 << 30, INT32_MAX - 1, INT32_MAX]
I64_EDGES = I32_EDGES + [INT64_MIN, INT64_MIN + 1, -(1 << 62), -(1 << 32), 1 << 32,
                         1 << 62, INT64_MAX - 1, INT64_MAX]
SHIFTS = [0, 1, 2, 15, 16, 31, 32, 62, 63]
BITS = [1, 2, 8, 16, 24, 31, 32]
FRAC_BITS = [0, 1, 8, 15, 30]


class Runner:
    """The compiled runner as a persistent process: one line in, one line out."""

    def __init__(self, executable: Path) -> None:
        self.process = subprocess.Popen([str(executable)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True, bufsize=1)

    def call_many(self, lines: list[str]) -> list[str]:
        """The answers to ``lines``, sent as one write (at most BATCH_LINES lines: their answers
        fit in the pipe, so the runner never blocks on its output while we still write)."""
        assert len(lines) <= BATCH_LINES
        self.process.stdin.write("".join(line + "\n" for line in lines))
        self.process.stdin.flush()
        answers = []
        for line in lines:
            answer = self.process.stdout.readline()
            if not answer:
                self.process.wait(timeout=10)
                pytest.fail(f"C runner died on {line!r} (or a line before it in its batch): "
                            f"{self.process.stderr.read()}")
            answers.append(answer.strip())
        return answers

    def close(self) -> str:
        """Ends the process; returns its stderr (must be empty)."""
        self.process.stdin.close()
        self.process.wait(timeout=10)
        stderr = self.process.stderr.read()
        self.process.stdout.close()
        self.process.stderr.close()
        return stderr


@functools.cache
def _takes_counter(op: str) -> bool:
    """Whether ops.<op> takes the saturation counter first (inspected once per op: 60 us a call)."""
    return next(iter(inspect.signature(getattr(ops, op)).parameters)) == "st"


class Mirror:
    """The Python reference producing the runner's expected output line by line."""

    def __init__(self) -> None:
        self.counter = ops.SatCounter()
        self.acc_overflow = 0

    def expected(self, op: str, args: tuple[int, ...]) -> str:
        if op == "set_counter":
            self.counter.saturations, self.counter.div_by_zero, self.acc_overflow = args
            results: list[int] = []
        elif op in ("mac", "mac2", "mac3"):
            results = [self._mac_chain(args)]
        elif op in ("dot2_requant", "dot3_requant") and not self._in_int64(0, args[:-2]):
            # the C twin counts the overflow, saturates the int64 and requantizes that
            acc = self._mac_chain((0, *args[:-2]))
            results = [ops.requant(self.counter, acc, *args[-2:])]
        elif op == "interp_table":
            x, origin, shift, _, *table = args
            results = [ops.interp_table(self.counter, tuple(table), x, origin, shift)]
        else:
            function = getattr(ops, op)
            if _takes_counter(op):
                result = function(self.counter, *args)
            else:
                result = function(*args)
            results = list(result) if isinstance(result, tuple) else [result]
        counts = [self.counter.saturations, self.counter.div_by_zero, self.acc_overflow]
        return " ".join(str(value) for value in results + counts)

    @staticmethod
    def _in_int64(acc: int, factors: tuple[int, ...]) -> bool:
        """Every partial sum of the MAC chain acc + a0 b0 + a1 b1 + ... is an int64."""
        for a, b in zip(factors[::2], factors[1::2]):
            acc += a * b
            if not INT64_MIN <= acc <= INT64_MAX:
                return False
        return True

    def _mac_chain(self, args: tuple[int, ...]) -> int:
        """mac, mac2 or mac3 on (acc, a0, b0, ...): the Python result, or what the C twin
        gives where Python raises (acc_overflow counted, the int64 saturated, the chain
        going on from there)."""
        acc = args[0]
        for a, b in zip(args[1::2], args[2::2]):
            try:
                acc = ops.mac(acc, a, b)
            except OverflowError:
                self.acc_overflow = min(self.acc_overflow + 1, COUNTER_MAX)
                acc = INT64_MAX if a * b > 0 else INT64_MIN
        return acc


def compare(runner: Runner, calls: list[tuple[str, tuple[int, ...]]]) -> None:
    """Every call through both implementations, starting from zero counters; the C runner's
    answers are read a batch at a time (one pipe round trip per batch, not per call)."""
    mirror = Mirror()
    calls = [("set_counter", (0, 0, 0)), *calls]
    for start in range(0, len(calls), BATCH_LINES):
        batch = calls[start:start + BATCH_LINES]
        lines = [" ".join([op, *map(str, args)]) for op, args in batch]
        for line, answer, (op, args) in zip(lines, runner.call_many(lines), batch):
            assert answer == mirror.expected(op, args), f"on `{line}`"


@pytest.fixture(scope="module", params=sorted(BUILDS))
def runner(request: pytest.FixtureRequest, c_build) -> Iterator[Runner]:
    """The runner of each build (built once per test run, tests/conftest.py) as one process."""
    executable = c_build(C_DIR / "test_ops.c", BUILDS[request.param])
    process = Runner(executable)
    yield process
    stderr = process.close()
    assert process.process.returncode == 0 and stderr == "", stderr


# --- edge cases --------------------------------------------------------------------

def ties(n: int) -> list[int]:
    """Values exactly halfway between two multiples of 2**n, both signs."""
    if n == 0:
        return []
    half = 1 << (n - 1)
    candidates = [k * (1 << n) + half for k in (-3, -2, -1, 0, 1, 2)]
    return [x for x in candidates if INT64_MIN <= x <= INT64_MAX]


def edge_calls() -> list[tuple[str, tuple[int, ...]]]:
    calls: list[tuple[str, tuple[int, ...]]] = []
    product = itertools.product
    calls += [("sat", (x, b)) for x, b in product(I64_EDGES, BITS)]
    calls += [("sat_unsigned", (x, b)) for x, b in product(I64_EDGES, BITS)]
    for n in SHIFTS:
        for x in I64_EDGES + ties(n):
            calls += [("shr_floor", (x, n)), ("shr_round", (x, n))]
    calls += [("shl_sat", (x, n, b)) for x, n, b in product(I64_EDGES, SHIFTS, BITS)]
    calls += [("mul_requant", (a, b, n, bits))
              for a, b, n, bits in product(I32_EDGES, I32_EDGES, SHIFTS, (16, 32))]
    # products that land exactly on a tie: 3 * 2**(n-1) * 1 and its negative
    calls += [("mul_requant", (s * 3, 1 << (n - 1), n, 32))
              for s, n in product((1, -1), range(1, 31))]
    accumulators = [0, 1, -1, INT64_MAX, INT64_MIN, INT64_MAX - (1 << 62),
                    INT64_MIN + (1 << 62), INT64_MAX - (1 << 61), INT64_MIN + (1 << 61)]
    calls += [("mac", (acc, a, b))
              for acc, a, b in product(accumulators, I32_EDGES, I32_EDGES)]
    for op in ("add_sat", "sub_sat"):
        calls += [(op, (a, b, bits)) for a, b, bits in product(I32_EDGES, I32_EDGES, BITS)]
    for op in ("neg_sat", "abs_sat"):
        calls += [(op, (a, bits)) for a, bits in product(I32_EDGES, BITS)]
    calls += [("div_trunc", (num, den, bits))
              for num, den, bits in product(I64_EDGES, I64_EDGES + [7, -7], (16, 32))]
    limits = [INT64_MIN, -100, -1, 0, 5, 100, INT64_MAX]
    calls += [("clamp", (x, lo, hi)) for x, lo, hi in product(I64_EDGES, limits, limits)
              if lo <= hi]
    for y0, y1, frac_bits in product(I32_EDGES, I32_EDGES, FRAC_BITS):
        one = 1 << frac_bits
        for frac in sorted({0, 1, one >> 1, one - 1, one}):
            calls.append(("interp", (y0, y1, frac, frac_bits)))
    for shift, n_points in product((0, 1, 12, 30), (2, 3, 17)):
        step = 1 << shift
        xs = I32_EDGES + [step * k + d for k in (0, 1, n_points - 2, n_points - 1)
                          for d in (-1, 0, 1)]
        calls += [("locate_breakpoint", (x, shift, n_points)) for x in xs
                  if INT32_MIN <= x <= INT32_MAX]
    return calls + fused_edge_calls()


def fused_edge_calls() -> list[tuple[str, tuple[int, ...]]]:
    """The fused operators at the ends of their words: int64 overflow in every partial
    sum, saturation both ways, ties, the interpolations' corners and table ends."""
    calls: list[tuple[str, tuple[int, ...]]] = []
    product = itertools.product
    extremes = [INT32_MIN, -1, 0, 1, INT32_MAX]
    accumulators = [0, -1, INT64_MAX, INT64_MIN, INT64_MAX - (1 << 62), INT64_MIN + (1 << 62)]
    calls += [("mac2", (acc, *factors)) for acc, factors in product(accumulators, product(extremes, repeat=4))]
    ends = [INT32_MIN, 0, INT32_MAX]
    calls += [("mac3", (acc, *factors)) for acc, factors in product(accumulators, product(ends, repeat=6))]
    for n in SHIFTS:
        calls += [("requant", (x, n, bits)) for x, bits in product(I64_EDGES + ties(n), BITS)]
    for factors in product(extremes, repeat=4):
        calls += [("dot2_requant", (*factors, n, bits)) for n, bits in product((0, 1, 31, 62, 63), (16, 32))]
    for factors in product(ends, repeat=6):
        calls += [("dot3_requant", (*factors, n, 32)) for n in (0, 31, 63)]
    corners = [INT32_MIN, -1, 7, INT32_MAX]
    for y, (bits_i, bits_j) in product(product(corners, repeat=4), ((0, 0), (1, 30), (11, 10), (30, 1))):
        for frac_i, frac_j in product(sorted({0, 1, (1 << bits_i) >> 1, 1 << bits_i}),
                                      sorted({0, (1 << bits_j) >> 1, (1 << bits_j) - 1, 1 << bits_j})):
            calls.append(("interp2", (*y, frac_i, bits_i, frac_j, bits_j)))
    tables = [(INT32_MIN, INT32_MAX), (INT32_MAX, INT32_MIN, 0), tuple(range(-16, 16))]
    for table, shift, origin in product(tables, (0, 1, 12, 30), (INT32_MIN, -4096, 0, INT32_MAX)):
        step = 1 << shift
        xs = I32_EDGES + [origin + step * k + d for k in (0, 1, len(table) - 2, len(table) - 1)
                          for d in (-1, 0, 1)]
        calls += [("interp_table", (x, origin, shift, len(table), *table)) for x in xs
                  if INT32_MIN <= x <= INT32_MAX]
    return calls


def test_edge_cases_match(runner: Runner) -> None:
    calls = edge_calls()
    assert len(calls) > 20_000
    compare(runner, calls)


def test_counters_stop_at_uint32_max(runner: Runner) -> None:
    near_max = COUNTER_MAX - 1
    compare(runner, [("set_counter", (near_max, near_max, near_max)),
                     ("sat", (1 << 40, 32)), ("sat", (1 << 40, 32)),
                     ("div_trunc", (0, 0, 32)), ("div_trunc", (0, 0, 32)),
                     ("mac", (INT64_MAX, 1, 1)), ("mac", (INT64_MIN, -1, 1))])


# --- random cases ------------------------------------------------------------------

def mixed(lo: int, hi: int, edges: list[int]) -> st.SearchStrategy[int]:
    return st.one_of(st.sampled_from([e for e in edges if lo <= e <= hi]),
                     st.integers(lo, hi))


I32 = mixed(INT32_MIN, INT32_MAX, I32_EDGES)
I64 = mixed(INT64_MIN, INT64_MAX, I64_EDGES)
SHIFT = st.integers(0, 63)
WORD = st.integers(1, 32)


@st.composite
def interp_args(draw: st.DrawFn) -> tuple[int, ...]:
    frac_bits = draw(st.integers(0, 30))
    return draw(I32), draw(I32), draw(st.integers(0, 1 << frac_bits)), frac_bits


@st.composite
def clamp_args(draw: st.DrawFn) -> tuple[int, ...]:
    lo, hi = sorted((draw(I64), draw(I64)))
    return draw(I64), lo, hi


def call(op: str, args: st.SearchStrategy[tuple[int, ...]]) -> st.SearchStrategy:
    return st.tuples(st.just(op), args)


@st.composite
def interp2_args(draw: st.DrawFn) -> tuple[int, ...]:
    bits_i, bits_j = draw(st.integers(0, 30)), draw(st.integers(0, 30))
    return (draw(I32), draw(I32), draw(I32), draw(I32), draw(st.integers(0, 1 << bits_i)), bits_i,
            draw(st.integers(0, 1 << bits_j)), bits_j)


@st.composite
def interp_table_args(draw: st.DrawFn) -> tuple[int, ...]:
    table = draw(st.lists(I32, min_size=2, max_size=MAX_TABLE))
    return draw(I32), draw(I32), draw(st.integers(0, 30)), len(table), *table


OP_CALLS = st.one_of(
    call("sat", st.tuples(I64, WORD)),
    call("sat_unsigned", st.tuples(I64, WORD)),
    call("shr_floor", st.tuples(I64, SHIFT)),
    call("shr_round", st.tuples(I64, SHIFT)),
    call("shl_sat", st.tuples(I64, SHIFT, WORD)),
    call("mul_requant", st.tuples(I32, I32, SHIFT, WORD)),
    call("mac", st.tuples(I64, I32, I32)),
    call("add_sat", st.tuples(I32, I32, WORD)),
    call("sub_sat", st.tuples(I32, I32, WORD)),
    call("neg_sat", st.tuples(I32, WORD)),
    call("abs_sat", st.tuples(I32, WORD)),
    call("div_trunc", st.tuples(I64, st.one_of(st.just(0), st.integers(-100, 100), I64), WORD)),
    call("clamp", clamp_args()),
    call("interp", interp_args()),
    call("locate_breakpoint", st.tuples(I32, st.integers(0, 30), st.integers(2, 1 << 16))),
    call("mac2", st.tuples(I64, I32, I32, I32, I32)),
    call("mac3", st.tuples(I64, I32, I32, I32, I32, I32, I32)),
    call("requant", st.tuples(I64, SHIFT, WORD)),
    call("dot2_requant", st.tuples(I32, I32, I32, I32, SHIFT, WORD)),
    call("dot3_requant", st.tuples(I32, I32, I32, I32, I32, I32, SHIFT, WORD)),
    call("interp2", interp2_args()),
    call("interp_table", interp_table_args()),
)


def test_every_op_is_exercised() -> None:
    covered = {name for name, _ in edge_calls()}
    public = {name for name, value in vars(ops).items()
              if inspect.isroutine(value) and not name.startswith("_")}
    assert covered == set(OP_NAMES) == public


@settings(max_examples=400, derandomize=True, deadline=None)
@given(calls=st.lists(OP_CALLS, min_size=1, max_size=25))
def test_random_cases_match(runner: Runner, calls: list[tuple[str, tuple[int, ...]]]) -> None:
    compare(runner, calls)


def test_missing_gcc_fails_loudly(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, c_build) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(pytest.fail.Exception, match="gcc not found on PATH.*never skip"):
        c_build(C_DIR / "test_ops.c", BUILDS["O2"])


def test_header_has_no_floating_point() -> None:
    header = (C_DIR / "fxp_ops.h").read_text()
    code = re.sub(r"/\*.*?\*/", "", header, flags=re.DOTALL)
    for forbidden in ("float", "double", "math.h"):
        assert forbidden not in code
