"""Fixtures of the processor-in-the-loop tier (docs/pil.md): the Cortex-M4 builds, the
controller vectors.

Every test in this folder is marked ``pil`` automatically, so ``make test`` (-m "... and not
pil") leaves it out and ``make test-pil`` runs it: adding a test file here is all it takes.
Without the ARM toolchain or QEMU such a test skips, with the reason; under ``make test-pil``
or in CI (``LADDER_PIL_REQUIRED=1`` or ``CI=true``) it fails instead.
"""
from __future__ import annotations

import shlex
from collections.abc import Callable
from pathlib import Path

import pytest

from tools import testtier
from tools.bench.m4 import DEFAULT_VECTORS
from tools.pil.build import M4Build, ToolchainMissing, build_m4, qemu_command
from tools.pil.tier import REQUIRED_ENV

PIL_DIR = Path(__file__).parent


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if PIL_DIR in item.path.parents:
            item.add_marker(pytest.mark.pil)


@pytest.fixture(scope="session")
def m4_build() -> Callable[[str], M4Build]:
    """``m4_build(level)``: the M4 harness built at ``-level`` (once per level and session)."""
    built: dict[str, M4Build] = {}

    def build(level: str = "-O2") -> M4Build:
        if level not in built:
            try:
                built[level] = build_m4(level)
            except ToolchainMissing as error:
                if testtier.tier_required(REQUIRED_ENV):
                    pytest.fail(f"{error} (the pil tier is required here: run it with 'make test-pil')",
                                pytrace=False)  # fmt: skip
                pytest.skip(f"{error}; the pil tier needs it ('make test-pil' installs it as root)")
        return built[level]

    return build


@pytest.fixture(scope="session")
def qemu_implementation() -> Callable[[Path], str]:
    """``qemu_implementation(elf)``: the ``--implementation`` command line that runs ``elf`` under QEMU."""
    return lambda elf: shlex.join(qemu_command(elf))


@pytest.fixture(scope="session")
def controller_vectors() -> Path:
    """The committed reference set (firmware_ref/vectors/controller)."""
    return DEFAULT_VECTORS
