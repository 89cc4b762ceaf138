"""Branch coverage of the C twin by the controller vectors (tools/vectors/coverage.py):
the list of unreachable branches checked against a measurement, and the measurement
itself (every reachable branch taken, `ladder vectors coverage`, `make coverage`)."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from tools import cli
from tools.errors import UserError
from tools.vectors import coverage
from tools.vectors.coverage import Branch, Unreachable, load_unreachable, reachable_untaken, stale_entries
from vectors_support import require_gcc


def _source(tmp_path: Path) -> Path:
    (tmp_path / "twin.c").write_text("int f(int x)\n{\n    return x > 0 ? 1 : 0;\n}\n")
    return tmp_path


def _entry(line: int = 3, number: int = 1, source: str = "x > 0") -> Unreachable:
    return Unreachable("twin.c", line, number, source, "a reason")


def test_an_untaken_branch_is_a_gap_unless_listed() -> None:
    branches = [Branch("twin.c", 3, 0, True), Branch("twin.c", 3, 1, False)]
    assert reachable_untaken(branches, []) == [branches[1]]
    assert reachable_untaken(branches, [_entry()]) == []
    assert reachable_untaken(branches, [_entry(number=0)]) == [branches[1]]


def test_the_list_matches_its_measurement(tmp_path: Path) -> None:
    branches = [Branch("twin.c", 3, 0, True), Branch("twin.c", 3, 1, False)]
    assert stale_entries(branches, [_entry()], _source(tmp_path)) == []


@pytest.mark.parametrize("entry, problem", [
    (_entry(number=0), "the vectors take it"),
    (_entry(number=2), "no such branch"),
    (_entry(source="x < 0"), "no longer contains 'x < 0'"),
    (_entry(line=9), "no longer contains"),
])
def test_a_stale_entry_is_reported(tmp_path: Path, entry: Unreachable, problem: str) -> None:
    branches = [Branch("twin.c", 3, 0, True), Branch("twin.c", 3, 1, False)]
    (reported,) = stale_entries(branches, [entry], _source(tmp_path))
    assert reported.startswith(f"twin.c:{entry.line} branch {entry.number}") and problem in reported


def test_a_bad_list_is_a_user_error(tmp_path: Path) -> None:
    path = tmp_path / "list.toml"
    path.write_text('[[branch]]\nfile = "twin.c"\nline = "three"\n')
    with pytest.raises(UserError, match="list.toml: not a list of") as raised:
        load_unreachable(path)
    assert raised.value.exit_code == 2


def test_the_committed_list_names_lines_that_hold_their_condition() -> None:
    entries = load_unreachable()
    assert entries, "the list of unreachable branches is empty"
    for entry in entries:
        line = (coverage.C_OPS_DIR / entry.file).read_text().splitlines()[entry.line - 1]
        assert entry.source in line, f"{entry.file}:{entry.line} no longer holds {entry.source!r}"
        assert entry.file in coverage.COVERED_SOURCES and entry.reason


@pytest.mark.slow
def test_the_vectors_take_every_reachable_branch(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The whole measurement on the committed set (about 30 s): both builds, exit 0 and every
    reachable branch taken."""
    require_gcc()
    if importlib.util.find_spec("gcovr") is None:
        pytest.fail("gcovr is not installed: pip install gcovr (the test extra); this test never skips")
    assert cli.main(["vectors", "coverage", "--build-dir", str(tmp_path / "coverage")]) == 0
    printed = capsys.readouterr().out
    taken, reachable = map(int, re.search(r"reachable branches taken: (\d+) of (\d+)", printed).groups())
    assert taken == reachable > 0
    assert "REACHABLE, NOT TAKEN" not in printed and "error:" not in printed
    listed = len(load_unreachable())
    total = int(re.search(r"per source line.*\n.*\n(?:.*\n){3}\s+total\s+(\d+)", printed).group(1))
    assert total == reachable + listed
