"""Exact zero-order-hold steps of the plant's linear part dx/dt = A x + B [r, F_tip]:
the discretization [Ad | Bd] over a sub-step (``scipy.linalg.expm``), turned into a
step in plain float arithmetic (the state is a list of Python floats, as numpy's
per-call overhead exceeds the arithmetic of 6-8 states), cached for all plants of the
process by (A, B, sub-step length in us).
"""
from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

DISCRETIZATION_CACHE_SIZE = 512
#: x(t + dt) from (x, r, F_tip): the ZOH step of one sub-step length and modal set
ZohStep = Callable[[Sequence[float], float, float], list[float]]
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
        step = _SHARED_STEPS[key] = zoh_step(zoh_discretization(matrices, dt_us * 1e-6))
    return step


def zoh_discretization(matrices: tuple[np.ndarray, np.ndarray], dt_s: float) -> np.ndarray:
    """[Ad | Bd] of the exact zero-order-hold discretization over ``dt_s`` seconds."""
    a, b = matrices
    states, inputs = b.shape
    augmented = np.zeros((states + inputs, states + inputs))
    augmented[:states, :states] = a
    augmented[:states, states:] = b
    import scipy.linalg  # only when a plant is built: not paid by verbs that never simulate

    return scipy.linalg.expm(augmented * dt_s)[:states]


def zoh_step(matrix: np.ndarray) -> ZohStep:
    """The step x -> Ad x + Bd [r, F_tip] of ``matrix`` = [Ad | Bd] as a function of
    (state, rate, force) that returns the new state as a list: the compiled function of
    the matrix's pattern of nonzero entries (:func:`_compiled_step`) bound to its entries."""
    rows = matrix.tolist()
    pattern = tuple(tuple(entry != 0.0 for entry in row) for row in rows)
    return functools.partial(_compiled_step(pattern), tuple(entry for row in rows for entry in row if entry != 0.0))


@functools.lru_cache(maxsize=64)
def _compiled_step(pattern: tuple[tuple[bool, ...], ...]) -> Callable[..., list[float]]:
    """``step(entries, state, rate, force)`` for the nonzero ``entries`` (row by row) of a
    matrix with this pattern, as plain float arithmetic (exact zeros left out). Compiled
    once per pattern: every sub-step length and modal set of a plant shares it."""
    states = len(pattern)
    names = [*(f"x{i}" for i in range(states)), "rate", "force"]
    count = sum(map(sum, pattern))
    entries = iter(range(count))
    sums = [" + ".join(f"c{next(entries)} * {name}" for present, name in zip(row, names) if present) or "0.0"
            for row in pattern]
    source = (f"def step(c, x, rate, force):\n    {''.join(f'c{i}, ' for i in range(count))}= c\n"
              f"    {''.join(f'{name}, ' for name in names[:states])}= x\n    return [{', '.join(sums)}]\n")
    namespace: dict[str, Callable[..., list[float]]] = {}
    exec(compile(source, "<plant_emulator.plant zoh_step>", "exec"), namespace)
    return namespace["step"]
