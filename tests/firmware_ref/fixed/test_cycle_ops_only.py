"""The fixed-point cycle computes only with the operator set (firmware_ref/fixed/ops.py).

An AST walk over cycle.py and state_machine.py: no float anywhere, no true division or
power, and inside the cycle's functions no arithmetic on values except in index
expressions (``history[(head - N1) & RING_MASK]``), ``counter += 1`` and bit masks;
every call is an operator of ops.py, a function of these modules, ``range`` or the
Outputs record. The checker itself is tested on snippets that break each rule.
"""
from __future__ import annotations

import ast
import inspect
import textwrap

import pytest

from firmware_ref.fixed import cycle, ops, state_machine
from tools.native.groups import FIXED

#: the functions that run every cycle (or on its restarts), in their module
CYCLE_FUNCTIONS = {
    cycle: ("step", "schedule_coefficients", "_stale_cycles", "_restart_estimators", "_reset_reference", "_anchor"),
    state_machine: ("fault_causes", "advance"),
}
OPS = {name for name, value in vars(ops).items() if inspect.isroutine(value) and not name.startswith("_")}
ARITHMETIC = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Mod, ast.Pow, ast.LShift, ast.RShift,
              ast.MatMult)
ALLOWED_MODULES = {"__future__", "dataclasses", "typing", "firmware_ref.fixed", "firmware_ref.fixed.calibration",
                   "firmware_ref.fixed.cycle", "firmware_ref.fixed.state",
                   "firmware_ref.fixed.ops", "firmware_ref.fixed.qformats", "firmware_ref.generated"}


def module_problems(tree: ast.Module) -> list[str]:
    """Rules for the whole module: no float, no / or **, only the fixed-point imports."""
    problems = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            problems.append(f"line {node.lineno}: float constant {node.value!r}")
        if isinstance(node, (ast.Div, ast.Pow)):
            problems.append("true division or power")
        if isinstance(node, ast.Name) and node.id in {"float", "round", "divmod", "math"}:
            problems.append(f"line {node.lineno}: {node.id}")
        if isinstance(node, ast.ImportFrom) and node.module not in ALLOWED_MODULES:
            problems.append(f"line {node.lineno}: import from {node.module}")
        if isinstance(node, ast.Import):
            problems.append(f"line {node.lineno}: import {node.names[0].name}")
    return problems


def function_problems(function: ast.FunctionDef, local_functions: set[str]) -> list[str]:
    """Rules inside a cycle function (see the module doc)."""
    problems = []
    in_index: set[int] = set()
    for node in ast.walk(function):
        if isinstance(node, ast.Subscript):
            in_index.update(id(inner) for inner in ast.walk(node.slice))
    for node in ast.walk(function):
        where = f"{function.name} line {node.lineno}" if hasattr(node, "lineno") else function.name
        if isinstance(node, ast.BinOp) and isinstance(node.op, ARITHMETIC) and id(node) not in in_index:
            is_allocation = isinstance(node.op, ast.Mult) and isinstance(node.left, ast.List)
            if not is_allocation:
                problems.append(f"{where}: arithmetic {type(node.op).__name__} outside the ops")
        if isinstance(node, ast.AugAssign) and isinstance(node.op, ARITHMETIC):
            counter = isinstance(node.op, ast.Add) and isinstance(node.value, ast.Constant) and node.value.value == 1
            if not counter:
                problems.append(f"{where}: augmented {type(node.op).__name__} other than += 1")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Invert)) \
                and not isinstance(node.operand, ast.Constant):
            problems.append(f"{where}: negation outside the ops")
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else "?"
            if name not in OPS | local_functions | {"range", "Outputs"}:
                problems.append(f"{where}: call to {name}")
    return problems


def source_of(module) -> str:
    """The module's Python source (also when the compiled build is the one imported)."""
    return FIXED.source_path(module.__name__.rpartition(".")[2]).read_text()


def problems_of(module) -> list[str]:
    tree = ast.parse(source_of(module))
    local_functions = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    local_functions |= set(CYCLE_FUNCTIONS[state_machine]) if module is cycle else set()
    found = module_problems(tree)
    functions = {node.name: node for node in tree.body if isinstance(node, ast.FunctionDef)}
    for name in CYCLE_FUNCTIONS[module]:
        found += function_problems(functions[name], local_functions)
    return found


@pytest.mark.parametrize("module", [cycle, state_machine], ids=["cycle", "state_machine"])
def test_cycle_modules_compute_only_with_the_operator_set(module) -> None:
    assert problems_of(module) == []


@pytest.mark.parametrize(("snippet", "problem"), [
    ("def f(a, b):\n    return a + b", "arithmetic Add"),
    ("def f(a):\n    return a >> 3", "arithmetic RShift"),
    ("def f(a):\n    a -= 2\n    return a", "augmented Sub"),
    ("def f(a):\n    return -a", "negation"),
    ("def f(a):\n    return abs(a)", "call to abs"),
    ("def f(a):\n    return min(a, 3)", "call to min"),
])
def test_the_checker_finds_arithmetic_outside_the_ops(snippet: str, problem: str) -> None:
    function = ast.parse(textwrap.dedent(snippet)).body[0]
    found = function_problems(function, set())
    assert found and problem in found[0]


@pytest.mark.parametrize(("source", "problem"), [
    ("x = 0.5", "float constant"), ("x = 1 / 2", "true division"), ("import math", "import math"),
    ("from numpy import int64", "import from numpy"),
])
def test_the_checker_finds_floats_and_foreign_imports(source: str, problem: str) -> None:
    assert any(problem in found for found in module_problems(ast.parse(source)))


def test_index_arithmetic_and_counters_are_allowed() -> None:
    function = ast.parse("def f(h, n):\n    n += 1\n    return h[(n - 3) & 7], [0] * 4").body[0]
    assert function_problems(function, set()) == []
