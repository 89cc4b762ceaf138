"""Run the browser test tier (``tests/browser``, marker ``browser``) under headless Chromium.

``tools/browser/install.sh`` installs Debian's chromium and chromium-driver when they are
missing (as root), then ``pytest -m browser tests/browser`` runs with
``LADDER_BROWSER_REQUIRED=1``, so a browser that does not start fails the tests.

Exit codes: 0 passed (or skipped outside CI, with the reason printed), 1 tests failed or
none was collected, 2 usage, 3 environment (no Chromium can be had in CI).
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from tools import testtier
from tools.errors import UserError

TEST_DIR = "tests/browser"
INSTALL_SCRIPT = testtier.REPO_ROOT / "tools" / "browser" / "install.sh"
#: environment variable that makes the browser fixtures fail instead of skip
REQUIRED_ENV = "LADDER_BROWSER_REQUIRED"
EXIT_ENVIRONMENT = testtier.EXIT_ENVIRONMENT
#: executable -> the Debian package that has it
EXECUTABLES = {"chromium": "chromium", "chromedriver": "chromium-driver"}
NOTHING_COLLECTED_HINT = (
    "a tier test must use the chromium fixture (tests/browser/conftest.py) or be marked @pytest.mark.browser"
)


class BrowserUnavailable(UserError):
    """No headless Chromium can be had here (not installed, cannot be installed, does not start)."""

    def __init__(self, message: str) -> None:
        super().__init__(message, exit_code=EXIT_ENVIRONMENT)


def browser_paths() -> tuple[Path, Path]:
    """The chromium and chromedriver executables on PATH; :class:`BrowserUnavailable` names what is missing."""
    found = {name: path for name in EXECUTABLES if (path := shutil.which(name))}
    missing = [name for name in EXECUTABLES if name not in found]
    if missing:
        packages = " ".join(EXECUTABLES[name] for name in missing)
        raise BrowserUnavailable(
            f"{' and '.join(missing)} not found (Debian: apt-get install {packages}; make browser-deps)"
        )
    return Path(found["chromium"]), Path(found["chromedriver"])


def install() -> None:
    """Run the idempotent installer; :class:`BrowserUnavailable` when it fails (its message is above)."""
    if subprocess.run(["bash", str(INSTALL_SCRIPT)], check=False).returncode != 0:
        script = INSTALL_SCRIPT.relative_to(testtier.REPO_ROOT)
        raise BrowserUnavailable(f"installing chromium failed ({script}, message above)")


def run_tier(pytest_args: list[str]) -> int:
    """Install, then run the tier; without a browser: fail in CI, skip with the reason elsewhere."""
    try:
        install()
        browser_paths()
    except BrowserUnavailable as error:
        return testtier.unavailable_verdict("browser", REQUIRED_ENV, "no headless Chromium here", error)
    pytest_exit = testtier.run_pytest("browser", TEST_DIR, REQUIRED_ENV, pytest_args)
    return testtier.pytest_verdict("browser", TEST_DIR, pytest_exit, NOTHING_COLLECTED_HINT)


def main(argv: list[str] | None = None) -> int:
    return testtier.tier_main("browser", __doc__.split("\n\n")[0], run_tier, argv)
