"""Fixtures: closed-loop runs cached per scenario."""
from __future__ import annotations

import functools
from collections.abc import Callable

import pytest

from tools.core.loop import RunResult, simulate
from tools.core.scenario import Scenario


@pytest.fixture(scope="session")
def run() -> Callable[[Scenario], RunResult]:
    """simulate(scenario), computed once per scenario and test session."""
    return functools.lru_cache(maxsize=None)(simulate)


