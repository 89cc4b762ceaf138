"""The C compilers the tests build the twin with: whether one can build a variant here, and
what a test does when it cannot. gcc's native builds never skip (every machine that runs the
suite has gcc); the other targets (clang, gcc -m32) skip with the reason and the installer's
name, except under CI=true, where the installer has run and a missing target fails."""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import pytest

INSTALLER = "bash tools/toolchains/install.sh"
#: compiler -> the Debian package that installs it
DEBIAN_PACKAGES = {"gcc": "gcc", "clang": "clang"}


def toolchain_problem(compiler: str, flags: Sequence[str] = ()) -> str | None:
    """Why ``compiler`` with ``flags`` cannot build a program here (None: it can)."""
    if shutil.which(compiler) is None:
        return (f"{compiler} not found on PATH: install the Debian package "
                f"{DEBIAN_PACKAGES.get(compiler, compiler)} ({INSTALLER})")
    if "-m32" in flags and not _links_32_bit(compiler):
        return (f"{compiler} -m32 cannot link a 32-bit program: install the Debian package "
                f"gcc-multilib ({INSTALLER})")
    return None


def require_toolchain(compiler: str, flags: Sequence[str] = ()) -> None:
    """Fails or skips the calling test when ``compiler`` with ``flags`` cannot build here."""
    problem = toolchain_problem(compiler, flags)
    if problem is None:
        return
    if compiler == "gcc" and "-m32" not in flags:
        pytest.fail(f"{problem}; the native gcc builds never skip")
    if os.environ.get("CI") == "true":
        pytest.fail(f"{problem}; under CI=true a missing C target fails")
    pytest.skip(problem)


@functools.cache
def _links_32_bit(compiler: str) -> bool:
    with tempfile.TemporaryDirectory(prefix="ladder-m32-") as folder:
        source = Path(folder) / "probe.c"
        source.write_text("#include <stdint.h>\n#include <stdio.h>\nint main(void) { return 0; }\n")
        result = subprocess.run([compiler, "-m32", str(source), "-o", str(Path(folder) / "probe")],
                                capture_output=True, check=False)
    return result.returncode == 0
