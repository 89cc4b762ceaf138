"""The browser tier's machinery (runs in ``make test``, needs no browser): fail in CI and skip
elsewhere without Chromium, nothing collected is a failure, fixture users are marked ``browser``."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tools import testtier
from tools.browser import tier


@pytest.fixture
def no_browser_to_be_had(monkeypatch: pytest.MonkeyPatch) -> None:
    """The installer fails (not root) and no chromium is on PATH; neither CI nor the tier's variable is set."""

    def install() -> None:
        raise tier.BrowserUnavailable("installing chromium failed (no root)")

    monkeypatch.setattr(tier, "install", install)
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv(tier.REQUIRED_ENV, raising=False)


def test_missing_executables_are_named_with_their_packages(monkeypatch):
    monkeypatch.setattr(tier.shutil, "which", lambda name: None if name == "chromedriver" else f"/usr/bin/{name}")
    expected = r"^chromedriver not found \(Debian: apt-get install chromium-driver"
    with pytest.raises(tier.BrowserUnavailable, match=expected):
        tier.browser_paths()


def test_without_a_browser_the_tier_skips_with_its_reason_outside_ci(no_browser_to_be_had, capsys):
    assert tier.main([]) == 0
    assert "test-browser: SKIPPED (no headless Chromium here): installing chromium failed (no root)" in (
        capsys.readouterr().err
    )


def test_without_a_browser_the_tier_fails_in_one_line_in_ci(no_browser_to_be_had, monkeypatch, capsys):
    monkeypatch.setenv("CI", "true")
    assert tier.main([]) == tier.EXIT_ENVIRONMENT
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith("test-browser: FAILED: the browser tier must run here (CI=true")


def test_nothing_collected_fails_and_pytest_arguments_pass_through(monkeypatch, capsys):
    asked = []
    monkeypatch.setattr(tier, "install", lambda: None)
    monkeypatch.setattr(tier, "browser_paths", lambda: (Path("chromium"), Path("chromedriver")))
    monkeypatch.setattr(testtier, "run_pytest", lambda *args: asked.append(args) or testtier.PYTEST_NO_TESTS_COLLECTED)
    assert tier.main(["--", "-k", "no_such_test"]) == testtier.EXIT_FAILED
    assert asked == [("browser", "tests/browser", tier.REQUIRED_ENV, ["-k", "no_such_test"])]
    assert "test-browser: FAILED: pytest collected no browser test in tests/browser" in capsys.readouterr().err


CONFTEST = Path(__file__).with_name("conftest.py")


def _pytest_on_sample(tmp_path: Path, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    """Run pytest on a sample suite that uses this directory's conftest, with no chromium on PATH."""
    (tmp_path / "conftest.py").write_text(CONFTEST.read_text())
    (tmp_path / "test_sample.py").write_text("def test_page(chromium):\n    pass\n\ndef test_plain():\n    pass\n")
    environ = {key: value for key, value in os.environ.items() if key not in ("CI", tier.REQUIRED_ENV)}
    environ["PATH"] = str(tmp_path)  # neither chromium nor chromedriver here
    command = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-rs", "--rootdir", str(tmp_path), *args]
    return subprocess.run(command, cwd=tmp_path, env={**environ, **env}, capture_output=True, text=True, check=False)


def test_fixture_users_are_marked_browser_and_skip_or_fail_without_chromium(tmp_path):
    deselected = _pytest_on_sample(tmp_path, "-m", "not browser")
    assert "1 passed, 1 deselected" in deselected.stdout
    skipped = _pytest_on_sample(tmp_path, "-m", "browser")
    assert skipped.returncode == 0
    assert "SKIPPED" in skipped.stdout and "chromium and chromedriver not found" in skipped.stdout
    required = _pytest_on_sample(tmp_path, "-m", "browser", LADDER_BROWSER_REQUIRED="1")
    assert required.returncode == 1 and "the browser tier is required here" in required.stdout
