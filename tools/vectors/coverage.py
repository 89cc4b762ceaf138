"""Branch coverage of the C twin by the controller vectors alone (docs/vectors.md,
"Branch coverage"): the committed controller vectors (or the set given), the C harness
built with gcc ``--coverage``, ``verify`` run on it, gcovr's count of the branches taken.

  ladder vectors coverage [--build-dir DIR] [--vectors DIR]      (make coverage)

Two builds are measured. "per source line" (the gated figure): -O0 with the operators of
fxp_ops.h compiled as functions, so a branch of ladder_cycle.c or ladder_state_machine.c
is a decision written on that line and an operator's branches are counted once, in
fxp_ops.h. "as built": -O2 with the operators forced inline, as ``--implementation c``
builds it; each call site then has its own copies of the operators' saturation branches
(shown, not gated). The branches that cannot be taken are listed with the reason in
unreachable_branches.toml; a listed branch that is taken, or that does not exist, is an
error. Exit codes: 0 every reachable branch taken, 1 one is not (or the list is stale,
or a vector fails), 2 bad usage or a bad list, 3 gcc, gcov or gcovr missing or failing.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from tools.errors import UserError
from tools.vectors.engine import verify
from tools.vectors.format import VectorCase, find_cases, read_case
from tools.vectors.protocol import Executable, ImplementationError
from tools.vectors.targets import C_OPS_DIR, TARGETS, build_c_harness

#: the C twin's sources whose branches are counted
COVERED_SOURCES = ("ladder_cycle.c", "ladder_state_machine.c", "fxp_ops.h")
#: the branches no vector can take, with the reason (docs/vectors.md)
UNREACHABLE_LIST = Path(__file__).with_name("unreachable_branches.toml")
#: gcc flags of the gated build: no optimisation, the operators not inlined (FXP_INLINE's
#: always_inline attribute turned into the harmless `unused`)
PER_LINE_FLAGS = ("-O0", "-Dalways_inline=unused", "--coverage")
#: gcc flags of the build as ``--implementation c`` makes it, with coverage
AS_BUILT_FLAGS = ("-O2", "--coverage")
TARGET = "controller"


@dataclass(frozen=True)
class Branch:
    """One branch outcome as gcov numbers it: ``number`` on ``line`` of ``file``."""

    file: str
    line: int
    number: int
    taken: bool


@dataclass(frozen=True)
class Unreachable:
    """A listed branch that no input can take: where, the condition the line must still
    contain (``source``), and why."""

    file: str
    line: int
    number: int
    source: str
    reason: str


def load_unreachable(path: Path = UNREACHABLE_LIST) -> list[Unreachable]:
    """The entries of the list of unreachable branches; UserError (exit 2) on a bad file."""
    try:
        entries = tomllib.loads(path.read_text()).get("branch", [])
        return [Unreachable(str(entry["file"]), int(entry["line"]), int(entry["branch"]),
                            str(entry["source"]), str(entry["reason"])) for entry in entries]
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as error:
        raise UserError(f"{path}: not a list of [[branch]] tables with file, line, branch, source "
                        f"and reason ({type(error).__name__}: {error}); fix the file") from None


def stale_entries(branches: Sequence[Branch], unreachable: Sequence[Unreachable],
                  source_dir: Path = C_OPS_DIR) -> list[str]:
    """What is wrong with the list against this measurement: an entry whose line no
    longer holds its condition, whose branch does not exist, or which was taken."""
    by_key = {(branch.file, branch.line, branch.number): branch for branch in branches}
    problems = []
    for entry in unreachable:
        where = f"{entry.file}:{entry.line} branch {entry.number}"
        lines = (source_dir / entry.file).read_text().splitlines()
        branch = by_key.get((entry.file, entry.line, entry.number))
        if entry.line > len(lines) or entry.source not in lines[entry.line - 1]:
            problems.append(f"{where}: the line no longer contains {entry.source!r}; update the entry")
        elif branch is None:
            problems.append(f"{where}: no such branch in this build; update the entry")
        elif branch.taken:
            problems.append(f"{where} is listed as unreachable but the vectors take it; remove the entry")
    return problems


def reachable_untaken(branches: Sequence[Branch], unreachable: Sequence[Unreachable]) -> list[Branch]:
    """The branches not taken that the list does not excuse."""
    listed = {(entry.file, entry.line, entry.number) for entry in unreachable}
    return [branch for branch in branches
            if not branch.taken and (branch.file, branch.line, branch.number) not in listed]


def measure(vectors: Sequence[Path | VectorCase], build_dir: Path, flags: Sequence[str]) -> list[Branch]:
    """Builds the controller harness with ``flags`` into the empty ``build_dir``, runs the
    vectors through it (the only run of that build) and returns gcovr's branches of
    COVERED_SOURCES. A failing vector raises UserError (exit 1)."""
    source = TARGETS[TARGET].c_harness
    assert source is not None
    executable = build_c_harness(source, build_dir, flags)
    with Executable([str(executable)], name=f"{source.name} {' '.join(flags)}") as harness:
        report = verify(vectors, harness)
    if not report.passed:
        raise UserError(f"the vectors fail on the coverage build ({' '.join(flags)}):\n{report.text()}",
                        exit_code=1)
    return _gcovr_branches(build_dir)


def _gcovr_branches(build_dir: Path) -> list[Branch]:
    if shutil.which("gcov") is None:
        raise ImplementationError("gcov not found on PATH (it comes with gcc; Debian: apt-get install gcc)")
    json_path = build_dir / "coverage.json"
    filters = [word for name in COVERED_SOURCES for word in ("--filter", re.escape(str(C_OPS_DIR / name)))]
    command = [sys.executable, "-m", "gcovr", "--root", str(C_OPS_DIR), "--object-directory", str(build_dir),
               *filters, "--json", str(json_path), str(build_dir)]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise ImplementationError(f"gcovr failed (exit status {result.returncode}; install it with "
                                  f"`pip install gcovr`, the test extra):\n{result.stderr.strip()}")
    return [Branch(Path(entry["file"]).name, line["line_number"], number, branch["count"] > 0)
            for entry in json.loads(json_path.read_text())["files"]
            for line in entry["lines"]
            for number, branch in enumerate(line["branches"])]


def per_file(branches: Sequence[Branch]) -> list[tuple[str, int, int]]:
    """(file, branches, taken) per covered source, then ("total", ...)."""
    rows = []
    for name in (*COVERED_SOURCES, None):
        mine = [branch for branch in branches if name is None or branch.file == name]
        rows.append((name or "total", len(mine), sum(branch.taken for branch in mine)))
    return rows


def percent(part: int, whole: int) -> str:
    """``part / whole`` as a percentage with one decimal ("-" for an empty whole)."""
    return f"{100 * part / whole:.1f} %" if whole else "-"


def report_text(title: str, branches: Sequence[Branch]) -> str:
    """The per-file table of one build."""
    lines = [title, f"  {'file':<24}{'branches':>9}{'taken':>7}{'cover':>9}"]
    lines += [f"  {name:<24}{total:>9}{taken:>7}{percent(taken, total):>9}"
              for name, total, taken in per_file(branches)]
    return "\n".join(lines)


def gated_text(branches: Sequence[Branch], unreachable: Sequence[Unreachable]) -> tuple[str, bool]:
    """The untaken branches of the gated build (each with its reason, if listed), the
    reachable figure and whether it is 100 % with the list consistent."""
    reasons = {(entry.file, entry.line, entry.number): entry.reason for entry in unreachable}
    lines = ["branches not taken (file:line branch):"]
    for branch in branches:
        if not branch.taken:
            reason = reasons.get((branch.file, branch.line, branch.number))
            lines.append(f"  {branch.file}:{branch.line} branch {branch.number}: "
                         + (f"unreachable: {reason}" if reason else "REACHABLE, NOT TAKEN"))
    gaps = reachable_untaken(branches, unreachable)
    problems = stale_entries(branches, unreachable)
    reachable = len(branches) - len(unreachable)
    lines.append(f"reachable branches taken: {reachable - len(gaps)} of {reachable} "
                 f"({percent(reachable - len(gaps), reachable)}; {len(unreachable)} listed unreachable "
                 f"in {UNREACHABLE_LIST.name})")
    lines += [f"error: {problem}" for problem in problems]
    return "\n".join(lines), not gaps and not problems


#: the folders of one measurement inside the build folder (replaced each run)
BUILD_PARTS = ("per_line", "as_built")


@contextmanager
def _build_root(build_dir: Path | None) -> Iterator[Path]:
    """``build_dir`` with fresh BUILD_PARTS (nothing else in it is touched), or a
    temporary folder."""
    if build_dir is None:
        with tempfile.TemporaryDirectory(prefix="ladder-coverage-") as temporary:
            yield Path(temporary)
        return
    try:
        build_dir.mkdir(parents=True, exist_ok=True)
        for part in BUILD_PARTS:
            if (build_dir / part).exists():
                shutil.rmtree(build_dir / part)
    except OSError as error:
        raise UserError(f"--build-dir {build_dir}: cannot create it or empty its {', '.join(BUILD_PARTS)} "
                        f"folders ({error.strerror}); give a folder you can write") from None
    yield build_dir


def run(build_dir: Path | None, vectors_dir: Path | None = None) -> int:
    """Measures both builds on the vectors of ``vectors_dir`` (default: the controller's
    committed set), prints the figures; 0 when every reachable branch is taken, else 1.
    Bad lists or vectors, failing vectors and missing tools raise UserError,
    VectorFormatError or ImplementationError (``ladder`` prints them as one line)."""
    unreachable = load_unreachable()
    vectors = [read_case(path) for path in find_cases([vectors_dir or TARGETS[TARGET].committed_set])]
    with _build_root(build_dir) as root:
        builds = {}
        for name, flags in zip(BUILD_PARTS, (PER_LINE_FLAGS, AS_BUILT_FLAGS)):
            (root / name).mkdir()
            builds[name] = measure(vectors, root / name, flags)
    print(report_text(f"as built ({' '.join(AS_BUILT_FLAGS)}, operators inlined at each call site):",
                      builds["as_built"]))
    print(report_text(f"per source line ({' '.join(PER_LINE_FLAGS)}, operators as functions):",
                      builds["per_line"]))
    text, complete = gated_text(builds["per_line"], unreachable)
    print(text)
    return 0 if complete else 1
