"""Run the processor-in-the-loop tier (``tests/pil``, marker ``pil``): the C twin built for an
ARM Cortex-M4 and run under QEMU against the controller's vectors (docs/pil.md).

``tools/pil/install.sh`` installs Debian's qemu-system-arm, gcc-arm-none-eabi and
picolibc-arm-none-eabi when they are missing (as root), the M4 harness is built
(``build/m4``), then ``pytest -m pil tests/pil`` runs with ``LADDER_PIL_REQUIRED=1``, so a
missing toolchain fails the tests instead of skipping them.

Exit codes: 0 passed (or skipped outside CI, with the reason printed), 1 tests failed or
none was collected, 2 usage, 3 environment (no toolchain can be had in CI, the build failed).
"""
from __future__ import annotations

import subprocess
import sys

from tools import testtier
from tools.pil.build import INSTALLER, ToolchainError, ToolchainMissing, build_m4

TEST_DIR = "tests/pil"
INSTALL_SCRIPT = testtier.REPO_ROOT / INSTALLER
#: environment variable that makes the pil fixtures fail instead of skip
REQUIRED_ENV = "LADDER_PIL_REQUIRED"
EXIT_ENVIRONMENT = testtier.EXIT_ENVIRONMENT
NOTHING_COLLECTED_HINT = "the tier's tests live in tests/pil (marked pil by its conftest.py)"


def install() -> None:
    """Run the idempotent installer; :class:`ToolchainMissing` when it fails (its message is above)."""
    if subprocess.run(["bash", str(INSTALL_SCRIPT)], check=False).returncode != 0:
        raise ToolchainMissing(f"installing the ARM toolchain and QEMU failed ({INSTALLER}, message above)")


def run_tier(pytest_args: list[str]) -> int:
    """Install and build, then run the tier; without a toolchain: fail in CI, skip with the reason
    elsewhere; a failed build: exit 3 with the compiler's message."""
    try:
        install()
        build_m4()
    except ToolchainMissing as error:
        return testtier.unavailable_verdict("pil", REQUIRED_ENV, "no ARM toolchain or QEMU here", error)
    except ToolchainError as error:
        print(f"test-pil: error: {error}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    pytest_exit = testtier.run_pytest("pil", TEST_DIR, REQUIRED_ENV, pytest_args)
    return testtier.pytest_verdict("pil", TEST_DIR, pytest_exit, NOTHING_COLLECTED_HINT)


def main(argv: list[str] | None = None) -> int:
    return testtier.tier_main("pil", __doc__.split("\n\n")[0], run_tier, argv)
