"""Fixtures: the design tables regenerated once, copies of every generated file for tests
that write them."""
from __future__ import annotations

import types
from pathlib import Path

import pytest

from plant_emulator.params import DEFAULT_PARAMS_PATH, load_params
from tables_support import OUTPUTS
from tools.tables import design


@pytest.fixture(scope="session")
def fresh() -> types.ModuleType:
    """The design tables regenerated on this machine (default parameters)."""
    return design.build(load_params(), DEFAULT_PARAMS_PATH.name)


@pytest.fixture
def copies(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, Path]:
    """Every generated file copied into ``tmp_path`` and the pipeline pointed at the
    copies: file name -> copy."""
    made = {}
    for module, attribute in OUTPUTS:
        original: Path = getattr(module, attribute)
        copy = tmp_path / original.name
        copy.write_bytes(original.read_bytes())
        monkeypatch.setattr(module, attribute, copy)
        made[original.name] = copy
    return made
