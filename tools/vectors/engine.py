"""Generate case folders from a reference implementation; verify an implementation
against them, bit for bit, reporting the first divergence of each case."""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from tools.vectors.format import VectorCase, read_case, write_case
from tools.vectors.protocol import Executable, Implementation, label, run_case
from tools.vectors.spec import Case, Column, CycleSpec, Provenance, VectorFormatError, repeated


#: called with a case's name when the implementation has run it (a progress bar's step)
CaseDone = Callable[[str], None]


def generate(cases: Sequence[Case], implementation: Implementation | Executable,
             out_dir: Path, *, spec: CycleSpec, generator: str, generator_version: str,
             seed: int, on_case: CaseDone | None = None, compress: bool = False) -> list[Path]:
    """Runs ``implementation`` on every case (``on_case(name)`` after each) and writes the
    case folders into ``out_dir`` (data files gzip-compressed if ``compress``); returns
    their paths. All cases run before the first is written, and each folder is written
    atomically, so an error leaves no partial case behind. Same arguments, same bytes (no
    time stamps)."""
    duplicates = repeated([case.name for case in cases])
    if duplicates:
        raise VectorFormatError(f"case names {duplicates} appear more than once; each "
                                "case needs its own folder")
    provenance = Provenance(generator=generator, version=generator_version, seed=seed)
    results = []
    for case in cases:
        results.append((case, run_case(implementation, spec, case)))
        if on_case is not None:
            on_case(case.name)
    return [write_case(Path(out_dir), spec, case, outputs, provenance, compress=compress)
            for case, outputs in results]


def change(before: VectorCase | None, after: VectorCase) -> str:
    """What rewriting a case changed, in one line for review: ``new``, ``unchanged``, or the
    parts that differ (description, parameters, cycle count, and for inputs and outputs the
    first divergence and how many cycles differ)."""
    if before is None:
        return "new"
    if before.spec.inputs != after.spec.inputs or before.spec.outputs != after.spec.outputs:
        return "columns changed"
    parts = []
    if before.case.description != after.case.description:
        parts.append("description changed")
    if before.case.params != after.case.params:
        parts.append(f"parameters {before.case.params} -> {after.case.params}")
    if len(before.outputs) != len(after.outputs):
        parts.append(f"{len(before.outputs)} -> {len(after.outputs)} cycles")
    for group, columns, old, new in (("inputs", after.spec.inputs, before.case.inputs, after.case.inputs),
                                     ("outputs", after.spec.outputs, before.outputs, after.outputs)):
        divergence = first_divergence(columns, old, new)
        if divergence is not None:
            parts.append(f"{group} differ from cycle {divergence.cycle} ({divergence.signal} "
                         f"{divergence.expected_hex} -> {divergence.actual_hex}), "
                         f"{divergence.mismatched_cycles} cycles differ")
    return "; ".join(parts) or "unchanged"


@dataclass(frozen=True)
class Divergence:
    """The first output that differs in a case: the cycle, the signal (first differing
    column of that cycle), expected and actual value as fields (two's-complement hex)
    and their difference in LSB (actual - expected, signed)."""

    cycle: int
    signal: str
    expected_hex: str
    actual_hex: str
    lsb_difference: int
    other_signals: tuple[str, ...]  # further columns differing in the same cycle
    mismatched_cycles: int  # cycles with any difference


@dataclass(frozen=True)
class CaseResult:
    """The verdict on one case folder."""

    case: str
    path: Path
    cycles: int
    divergence: Divergence | None

    @property
    def passed(self) -> bool:
        return self.divergence is None


@dataclass(frozen=True)
class Report:
    """The verdicts of a verify run: ``passed`` only when every cycle of every case
    matches bit for bit."""

    implementation: str
    results: tuple[CaseResult, ...]

    @property
    def passed(self) -> bool:
        return all(result.passed for result in self.results)

    @property
    def failed(self) -> tuple[CaseResult, ...]:
        return tuple(result for result in self.results if not result.passed)

    def text(self) -> str:
        """One line per case, then the summary."""
        lines = []
        for result in self.results:
            divergence = result.divergence
            if divergence is None:
                lines.append(f"PASS {result.case} ({result.cycles} cycles)")
                continue
            others = (f" (also {', '.join(divergence.other_signals)})"
                      if divergence.other_signals else "")
            lines.append(
                f"FAIL {result.case}: cycle {divergence.cycle}, signal "
                f"{divergence.signal}{others}: expected {divergence.expected_hex}, actual "
                f"{divergence.actual_hex} ({divergence.lsb_difference:+d} LSB); "
                f"{divergence.mismatched_cycles} of {result.cycles} cycles differ")
        lines.append(f"{len(self.results)} cases against {self.implementation}: "
                     f"{len(self.results) - len(self.failed)} passed, "
                     f"{len(self.failed)} failed")
        return "\n".join(lines)


def verify(cases: Iterable[Path | VectorCase],
           implementation: Implementation | Executable, on_case: CaseDone | None = None,
           fail_fast: bool = False) -> Report:
    """Runs ``implementation`` on each case (a folder, or a case already read;
    ``on_case(name)`` after each) and compares every output column of every cycle; with
    ``fail_fast`` it stops after the first failing case (the report then holds the cases
    run so far). Raises VectorFormatError on a bad case
    folder (all are read before anything runs) and ImplementationError when the
    implementation cannot be run."""
    loaded = [case if isinstance(case, VectorCase) else read_case(case) for case in cases]
    results = []
    for vector in loaded:
        actual = run_case(implementation, vector.spec, vector.case)
        results.append(CaseResult(case=vector.case.name, path=vector.path,
                                  cycles=len(vector.outputs),
                                  divergence=first_divergence(vector.spec.outputs,
                                                              vector.outputs, actual)))
        if on_case is not None:
            on_case(vector.case.name)
        if fail_fast and not results[-1].passed:
            break
    return Report(implementation=label(implementation), results=tuple(results))


def first_divergence(columns: Sequence[Column], expected: Sequence[Sequence[int]],
                     actual: Sequence[Sequence[int]]) -> Divergence | None:
    """The first differing value of two equally long row sequences, or None."""
    mismatched = [cycle for cycle, (want, got) in enumerate(zip(expected, actual))
                  if tuple(want) != tuple(got)]
    if not mismatched:
        return None
    cycle = mismatched[0]
    differing = [index for index, (want, got)
                 in enumerate(zip(expected[cycle], actual[cycle])) if want != got]
    column = columns[differing[0]]
    want, got = expected[cycle][differing[0]], actual[cycle][differing[0]]
    return Divergence(cycle=cycle, signal=column.name, expected_hex=column.to_hex(want),
                      actual_hex=column.to_hex(got), lsb_difference=got - want,
                      other_signals=tuple(columns[index].name for index in differing[1:]),
                      mismatched_cycles=len(mismatched))
