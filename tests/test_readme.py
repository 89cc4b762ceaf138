"""The README's examples, as a newcomer types them: the `ladder` lines of its shell blocks
run verbatim, in order, in a fresh folder (no out/ yet); the `make` targets it names exist.

The run of every example takes about 25 s (`ladder run` is most of it), so it is marked
``slow`` (still part of `make test`); the examples on vcan0 run in the vcan tier
(tests/vcan/test_readme_over_vcan.py).
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from readme_support import ROOT, example_lines, run_verbatim


def test_the_readme_has_examples_of_both_kinds() -> None:
    lines = example_lines()
    assert any(line.startswith("make ") for line in lines) and any(line.startswith("ladder ") for line in lines)


def test_examples_are_found_in_shell_blocks_only() -> None:
    text = "intro `ladder run`\n```sh\nladder hil   # comment\n. .venv/bin/activate\nmake test\n```\n" \
           "```text\nladder not-a-command\n```\n"
    assert example_lines(text) == ["ladder hil   # comment", "make test"]


def test_every_make_target_the_readme_names_exists() -> None:
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    targets = set(re.findall(r"^([A-Za-z][\w-]*):", makefile, re.MULTILINE))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`make ([\w-]+)`", readme)) | {line.split()[1] for line in example_lines()
                                                           if line.startswith("make ")}
    assert named and named <= targets, sorted(named - targets)


@pytest.mark.slow
def test_the_ladder_examples_run_verbatim_in_order(tmp_path: Path) -> None:
    lines = [line for line in example_lines() if line.startswith("ladder ") and "vcan0" not in line]
    assert lines
    done = run_verbatim(lines, tmp_path, timeout_s=600)
    assert done.returncode == 0, f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    assert "Traceback" not in done.stderr
    assert (tmp_path / "out" / "hil.log").stat().st_size > 0  # `--trace out/hil.log` made out/
