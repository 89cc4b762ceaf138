"""What the test tiers outside ``make test`` share (``make test-vcan``, ``make test-browser``,
``make test-pil``).

A tier is a pytest marker with its tests in one folder. It must run, not skip, in CI
(``CI=true``) or when its own variable (``LADDER_VCAN_REQUIRED``, ``LADDER_BROWSER_REQUIRED``,
``LADDER_PIL_REQUIRED``) is set; pytest collecting nothing (exit 5) is a failure with a
message, never a pass. Without what it needs a tier skips with the reason, or fails in CI
(:func:`unavailable_verdict`).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
PYTEST_NO_TESTS_COLLECTED = 5
EXIT_FAILED = 1
EXIT_ENVIRONMENT = 3
EXIT_INTERRUPTED = 130


def env_flag(name: str, environ: dict[str, str] | None = None) -> bool:
    """True when the environment variable is set to a true value (1, true, yes)."""
    value = (os.environ if environ is None else environ).get(name, "")
    return value.strip().lower() in {"1", "true", "yes"}


def tier_required(required_env: str, environ: dict[str, str] | None = None) -> bool:
    """True when a tier must run, not skip: in CI (CI=true) or when ``required_env`` is set."""
    return env_flag("CI", environ) or env_flag(required_env, environ)


def pytest_verdict(tier: str, test_dir: str, pytest_exit: int, hint: str) -> int:
    """The tier's exit code for pytest's: nothing collected (5) is a failure, ``hint`` says why."""
    if pytest_exit == PYTEST_NO_TESTS_COLLECTED:
        print(f"test-{tier}: FAILED: pytest collected no {tier} test in {test_dir}; {hint}", file=sys.stderr)
        return EXIT_FAILED
    return pytest_exit


def run_pytest(marker: str, test_dir: str, required_env: str, pytest_args: list[str]) -> int:
    """``pytest -m marker test_dir pytest_args`` in the repository with ``required_env=1``; its exit code."""
    env = {**os.environ, required_env: "1"}
    command = [sys.executable, "-m", "pytest", "-m", marker, "--durations=5", test_dir, *pytest_args]
    return subprocess.run(command, cwd=REPO_ROOT, env=env, check=False).returncode


def unavailable_verdict(tier: str, required_env: str, lacking: str, error: Exception) -> int:
    """The tier's exit code when what it needs cannot be had: it fails (3) where it must run,
    else it skips (0); one line on stderr says which and why (``lacking``: what is missing)."""
    if tier_required(required_env):
        print(f"test-{tier}: FAILED: the {tier} tier must run here (CI=true or {required_env}=1), but {error}",
              file=sys.stderr)  # fmt: skip
        return EXIT_ENVIRONMENT
    print(f"test-{tier}: SKIPPED ({lacking}): {error}", file=sys.stderr)
    return 0


def tier_main(tier: str, description: str, run_tier: Callable[[list[str]], int], argv: list[str] | None) -> int:
    """``python -m tools.<tier> [-- PYTEST_ARGS]``: ``run_tier(pytest_args)``'s exit code, 130 on Ctrl-C."""
    parser = argparse.ArgumentParser(prog=f"python -m tools.{tier}", description=description)
    parser.add_argument("pytest_args", nargs=argparse.REMAINDER, help="after '--': extra pytest arguments")
    pytest_args = parser.parse_args(argv).pytest_args
    try:
        return run_tier(pytest_args[1:] if pytest_args[:1] == ["--"] else pytest_args)
    except KeyboardInterrupt:
        print(f"test-{tier}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
