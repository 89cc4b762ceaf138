"""Fixtures of the vector-machinery tests: the example's vectors, built C harnesses."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tools.vectors import generate
from tools.vectors.targets import TARGETS, Target

SANITIZE = ("-O1", "-g", "-fsanitize=undefined,address", "-fno-sanitize-recover=all")


@pytest.fixture(scope="session")
def iir() -> Target:
    return TARGETS["iir_lowpass"]


@pytest.fixture(scope="session")
def iir_vectors(iir: Target, tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """All example cases, generated once by the Python reference (seed 1); read-only."""
    return generate(iir.cases(1), iir.python(), tmp_path_factory.mktemp("iir"), spec=iir.spec,
                    generator="iir_lowpass", generator_version=iir.version, seed=1)


@pytest.fixture
def case_copy(iir_vectors: list[Path], tmp_path: Path):
    """A writable copy of one generated case folder, by case name."""
    def copy(name: str) -> Path:
        (source,) = [path for path in iir_vectors if path.name == name]
        return Path(shutil.copytree(source, tmp_path / name))
    return copy


@pytest.fixture(scope="session", params=["O2", "sanitized"])
def c_harness(request: pytest.FixtureRequest, iir: Target, c_build) -> Path:
    """harness_example.c built with the strict C99 flags, plain -O2 and sanitized, once per test run."""
    return c_build(iir.c_harness, ("-O2",) if request.param == "O2" else SANITIZE)
