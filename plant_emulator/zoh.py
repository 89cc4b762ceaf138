"""Exact zero-order-hold steps of the plant's linear part dx/dt = A x + B [r, F_tip]:
the discretization [Ad | Bd] over a sub-step (``scipy.linalg.expm``), turned into a
step in plain float arithmetic (the state is a list of Python floats, as numpy's
per-call overhead exceeds the arithmetic of 6-8 states), cached for all plants of the
process by (A, B, sub-step length in us).
"""
from __future__ import annotations

import numpy as np

DISCRETIZATION_CACHE_SIZE = 512
#: ZOH steps of all plants by (A, B, sub-step length in us), at most DISCRETIZATION_CACHE_SIZE:
#: a plant built again (the same run repeated, uncontrolled then controlled) finds its steps
_SHARED_STEPS: dict[tuple[bytes, bytes, int], ZohStep] = {}


def shared_zoh_step(matrices: tuple[np.ndarray, np.ndarray], dt_us: int) -> ZohStep:
    """The ZOH step of ``matrices`` = (A, B) over ``dt_us`` microseconds, from the shared
    cache or computed (a function of the matrices alone, so every plant may share it)."""
    a, b = matrices
    key = (a.tobytes(), b.tobytes(), dt_us)
    step = _SHARED_STEPS.get(key)
    if step is None:
        if len(_SHARED_STEPS) >= DISCRETIZATION_CACHE_SIZE:
            _SHARED_STEPS.clear()
        step = _SHARED_STEPS[key] = ZohStep(zoh_discretization(matrices, dt_us * 1e-6).tolist())
    return step


def zoh_discretization(matrices: tuple[np.ndarray, np.ndarray], dt_s: float) -> np.ndarray:
    """[Ad | Bd] of the exact zero-order-hold discretization over ``dt_s`` seconds."""
    a, b = matrices
    states, inputs = b.shape
    augmented = np.zeros((states + inputs, states + inputs))
    augmented[:states, :states] = a
    augmented[:states, states:] = b
    import scipy.linalg  # type: ignore[import-untyped]  # only when a plant is built: not paid by verbs that never simulate

    return scipy.linalg.expm(augmented * dt_s)[:states]


class ZohStep:
    """The step x -> Ad x + Bd [r, F_tip] of ``matrix`` = [Ad | Bd] (a list of rows of
    floats): ``step(state, rate, force)`` returns the new state as a list.

    Each row is summed over its nonzero entries only (exact zeros left out), left to
    right from the first: ``c0 * x0 + c1 * x1 + ...`` in that order, so the result is the
    same to the bit whichever build runs (mypyc compiles it to C doubles, the same IEEE
    operations in the same order); a row without a nonzero entry gives 0.0.
    """

    def __init__(self, matrix: list[list[float]]) -> None:
        self._columns: list[int] = []  # of the nonzero entries, row by row: state 0.., then rate, force
        self._entries: list[float] = []
        self._ends: list[int] = []  # per row: one past its last entry in _columns/_entries
        for row in matrix:
            for column, entry in enumerate(row):
                if entry != 0.0:
                    self._columns.append(column)
                    self._entries.append(entry)
            self._ends.append(len(self._entries))

    def __call__(self, state: list[float], rate: float, force: float) -> list[float]:
        operands = [*state, rate, force]
        columns, entries = self._columns, self._entries
        result: list[float] = []
        first = 0
        for end in self._ends:
            if first == end:
                result.append(0.0)
                continue
            total = entries[first] * operands[columns[first]]
            for index in range(first + 1, end):
                total = total + entries[index] * operands[columns[index]]
            result.append(total)
            first = end
        return result
