"""The README's examples on vcan0, run verbatim in order in a fresh folder (the vcan tier:
the ``vcan_channel`` fixture marks it ``vcan``); the others run in tests/test_readme.py."""
from __future__ import annotations

from pathlib import Path

from readme_support import example_lines, run_verbatim


def test_the_vcan_examples_run_verbatim_in_order(vcan_channel: str, tmp_path: Path) -> None:
    lines = [line for line in example_lines() if line.startswith("ladder ") and vcan_channel in line]
    assert lines
    done = run_verbatim(lines, tmp_path, timeout_s=300)
    assert done.returncode == 0, f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    assert "Traceback" not in done.stderr
    assert "ladder plant: lock-step over socketcan" in done.stdout
