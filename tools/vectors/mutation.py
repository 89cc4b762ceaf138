"""Mutation check of the C twin by the controller vectors alone (docs/vectors.md,
"Mutation check"): each mutant of the catalogue (mutants.toml) is one source change,
applied alone to a copy of firmware_ref/c and the generated ladder_tables.h, built with
gcc and verified against the vectors; the vectors must fail on it.

  ladder vectors mutation [--vectors DIR] [--build-dir DIR] [--mutant ID ...]   (make mutation)

The unmutated copy is built and verified first: it must pass (else exit 3). A mutant the
vectors fail on is killed (by the first failing case, cycle and signal; verify stops
there); a harness that crashes or times out on it kills it too (said so). A mutant listed
``equivalent`` (no input tells it apart, the reason is in the catalogue) must survive: if
a vector kills it, the catalogue is wrong. The score is killed / (mutants - equivalent).
Exit codes: 0 every non-equivalent mutant killed, 1 one survives or an "equivalent" one
is killed, 2 a bad catalogue (a snippet not found or found twice, a mutant that does not
compile) or bad vectors, 3 gcc missing or the unmutated build failing the vectors.
"""
from __future__ import annotations

import shutil
import tempfile
import time
import tomllib
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from tools.errors import UserError
from tools.tables.files import GENERATED_DIR
from tools.vectors.engine import verify
from tools.vectors.format import VectorCase, find_cases, read_case
from tools.vectors.protocol import Executable, ImplementationError
from tools.vectors.targets import C_OPS_DIR, TARGETS, build_c_harness

#: the catalogue of mutants
CATALOGUE = Path(__file__).with_name("mutants.toml")
#: the committed reference vectors of the controller (the default of --vectors)
DEFAULT_VECTORS = TARGETS["controller"].committed_set
#: the folders whose files a mutant may change (a mutant's ``file`` is a name in one of them)
SOURCE_DIRS = (C_OPS_DIR, GENERATED_DIR)
#: the kinds of fault a mutant stands for
CLASSES = ("operator rounding", "operator saturation", "operator arithmetic", "table entry", "breakpoint",
           "limit", "transition", "fault bit", "ring index", "input latch", "schedule", "output stage")
#: gcc flags of a mutant's build: -O0 builds in 0.4 s against 0.8 s at -O2, and the
#: harness's speed does not matter (verify's time is the line protocol's); the C twin has
#: no undefined behaviour, so the optimisation level does not change its integers
MUTANT_FLAGS = ("-O0",)
#: seconds a mutant's harness may take per answer before it counts as hung (killed)
ANSWER_TIMEOUT_S = 10.0
TARGET = "controller"


@dataclass(frozen=True)
class Mutant:
    """One source change: in ``file``, ``original`` (occurring exactly once) becomes
    ``replacement``; ``equivalent`` is the reason no input can tell it apart, if any."""

    id: str
    file: str  # a name in SOURCE_DIRS
    kind: str  # its class, one of CLASSES
    original: str
    replacement: str
    equivalent: str | None = None


@dataclass(frozen=True)
class Outcome:
    """What the vectors did to a mutant: ``killed`` and by what (``detail``); a
    ``stillborn`` mutant did not compile (``detail``: gcc's first error)."""

    mutant: Mutant
    killed: bool
    detail: str
    stillborn: bool = False

    @property
    def verdict(self) -> str:
        """killed, equivalent, or (an error) SURVIVED, STILLBORN, KILLED BUT LISTED EQUIVALENT."""
        if self.stillborn:
            return "STILLBORN"
        if self.mutant.equivalent is not None:
            return "KILLED BUT LISTED EQUIVALENT" if self.killed else "equivalent"
        return "killed" if self.killed else "SURVIVED"

    @property
    def ok(self) -> bool:
        """Killed, or equivalent and not killed."""
        return not self.stillborn and self.killed != (self.mutant.equivalent is not None)


def source_files() -> dict[str, Path]:
    """File name -> path of every C source and header a mutant may change."""
    return {path.name: path for folder in SOURCE_DIRS for path in sorted(folder.iterdir())
            if path.suffix in (".c", ".h")}


def load_catalogue(path: Path = CATALOGUE, sources: dict[str, Path] | None = None) -> list[Mutant]:
    """The mutants of ``path``, each checked against the sources: UserError (exit 2),
    naming the mutant, file and snippet, on a bad entry."""
    sources = source_files() if sources is None else sources
    try:
        entries = tomllib.loads(path.read_text()).get("mutant", [])
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise UserError(f"{path}: cannot be read as TOML ({error}); fix the file") from None
    mutants: list[Mutant] = []
    for number, entry in enumerate(entries, start=1):
        mutant = _mutant(path, number, entry)
        if any(known.id == mutant.id for known in mutants):
            raise UserError(f"{path}: mutant '{mutant.id}' appears more than once; give each its own id")
        _check_snippet(path, mutant, sources)
        mutants.append(mutant)
    if not mutants:
        raise UserError(f"{path}: no [[mutant]] table; the catalogue is empty")
    return mutants


def _mutant(path: Path, number: int, entry: object) -> Mutant:
    keys = ("id", "file", "class", "original", "replacement")
    if not isinstance(entry, dict) or not all(isinstance(entry.get(key), str) for key in keys):
        raise UserError(f"{path}: mutant number {number} needs the strings {', '.join(keys)} "
                        "(and optionally equivalent); fix the entry")
    unknown = sorted(set(entry) - {*keys, "equivalent"})
    where = f"{path}: mutant '{entry['id']}'"
    if unknown:
        raise UserError(f"{where}: unknown keys {unknown}; the keys are {', '.join(keys)}, equivalent")
    if entry["class"] not in CLASSES:
        raise UserError(f"{where}: class {entry['class']!r} is not one of {', '.join(CLASSES)}")
    equivalent = entry.get("equivalent")
    if equivalent is not None and (not isinstance(equivalent, str) or not equivalent.strip()):
        raise UserError(f"{where}: equivalent must be the reason, a non-empty string")
    if entry["original"] == entry["replacement"] or not entry["original"]:
        raise UserError(f"{where}: original is empty or equal to its replacement; it changes nothing")
    return Mutant(entry["id"], entry["file"], entry["class"], entry["original"], entry["replacement"],
                  equivalent)


def _check_snippet(path: Path, mutant: Mutant, sources: dict[str, Path]) -> None:
    where = f"{path}: mutant '{mutant.id}'"
    if mutant.file not in sources:
        raise UserError(f"{where}: file {mutant.file!r} is in neither firmware_ref/c nor firmware_ref/generated "
                        f"({', '.join(sources)})")
    count = sources[mutant.file].read_text().count(mutant.original)
    if count != 1:
        found = "not found" if count == 0 else f"found {count} times"
        raise UserError(f"{where}: its original text is {found} in {mutant.file}: {mutant.original!r}; "
                        "re-anchor it (a short snippet that occurs exactly once)")


def write_sources(folder: Path, mutant: Mutant | None, sources: dict[str, Path]) -> Path:
    """Copies every source into ``folder`` (flat: the harness's quoted includes find the
    copies first), applies ``mutant`` (None: unmutated) and returns the harness source."""
    for name, path in sources.items():
        text = path.read_text()
        if mutant is not None and name == mutant.file:
            text = text.replace(mutant.original, mutant.replacement, 1)
        (folder / name).write_text(text)
    return folder / "ladder_harness.c"


def read_vectors(folder: Path) -> list[VectorCase]:
    """The controller's vector cases under ``folder``; UserError when there are none or
    another target made them."""
    if not folder.is_dir():
        raise UserError(f"--vectors {folder}: no such folder; give the controller's vectors (the committed "
                        "reference set, or one written by `ladder vectors generate --target controller "
                        "--implementation python --out DIR`)")
    try:
        vectors = [read_case(path) for path in find_cases([folder])]
    except OSError as error:
        raise UserError(f"--vectors {folder}: cannot be read ({error}); generate the vectors with `ladder "
                        "vectors generate --target controller --implementation python --out DIR`") from None
    spec = TARGETS[TARGET].spec
    for vector in vectors:
        if vector.provenance.generator != TARGET or vector.spec != spec:
            raise UserError(f"{vector.path}: not a case of the current controller target (generator "
                            f"'{vector.provenance.generator}', version {vector.provenance.version}); "
                            "give the controller's vectors, regenerated if the spec changed")
    return vectors


def kill_detail(folder: Path, mutant: Mutant | None, sources: dict[str, Path],
                vectors: Sequence[VectorCase]) -> str | None:
    """Writes one copy into the emptied ``folder`` (``mutant`` None: unmutated), builds it
    (MUTANT_FLAGS) and verifies it, stopping at the first failing case: what failed (case,
    cycle, signal, or the harness's failure), or None when every case passes. gcc's
    failure raises ImplementationError."""
    executable = build_c_harness(write_sources(_fresh(folder), mutant, sources), folder, MUTANT_FLAGS)
    try:
        with Executable([str(executable)], timeout_s=ANSWER_TIMEOUT_S,
                        name="unmutated" if mutant is None else mutant.id) as harness:
            report = verify(vectors, harness, fail_fast=True)
    except ImplementationError as error:  # crashed, hung or broke the protocol: the vectors caught it
        return f"harness failed: {str(error).splitlines()[0]}"
    if report.passed:
        return None
    (failed,) = report.failed
    divergence = failed.divergence
    assert divergence is not None
    return f"{failed.case} cycle {divergence.cycle} {divergence.signal} ({divergence.lsb_difference:+d} LSB)"


def run_mutant(folder: Path, mutant: Mutant, sources: dict[str, Path],
               vectors: Sequence[VectorCase]) -> Outcome:
    """The outcome of one mutant, built and verified in ``folder`` (replaced)."""
    try:
        detail = kill_detail(folder, mutant, sources, vectors)
    except ImplementationError as error:  # gcc rejects the mutant
        errors = [line for line in str(error).splitlines() if "error:" in line]
        return Outcome(mutant, False, (errors or ["gcc failed"])[0].strip(), stillborn=True)
    return Outcome(mutant, detail is not None, detail or f"all {len(vectors)} cases pass")


def _fresh(folder: Path) -> Path:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    return folder


def select(mutants: Sequence[Mutant], ids: Sequence[str] | None) -> list[Mutant]:
    """The mutants named by ``ids`` (None: all); UserError on an unknown id."""
    if not ids:
        return list(mutants)
    known = {mutant.id for mutant in mutants}
    unknown = [name for name in ids if name not in known]
    if unknown:
        raise UserError(f"--mutant {', '.join(unknown)}: no such mutant in the catalogue; "
                        f"its ids: {', '.join(sorted(known))}")
    return [mutant for mutant in mutants if mutant.id in ids]


def table(outcomes: Sequence[Outcome]) -> str:
    """One line per mutant: id, class, verdict, what killed it (or why it survived)."""
    width = max(len(outcome.mutant.id) for outcome in outcomes)
    verdict_width = max(len("verdict"), *(len(outcome.verdict) for outcome in outcomes))
    lines = [f"{'mutant':<{width}}  {'class':<20} {'verdict':<{verdict_width}} killed by (case cycle signal) / reason"]
    for outcome in outcomes:
        detail = outcome.mutant.equivalent if outcome.verdict == "equivalent" else outcome.detail
        lines.append(f"{outcome.mutant.id:<{width}}  {outcome.mutant.kind:<20} {outcome.verdict:<{verdict_width}} "
                     f"{detail}")
    return "\n".join(lines)


def score_line(outcomes: Sequence[Outcome], elapsed_s: float) -> str:
    """The score killed / (mutants - equivalent), and the counts."""
    equivalent = sum(outcome.mutant.equivalent is not None for outcome in outcomes)
    killed = sum(outcome.killed and outcome.mutant.equivalent is None for outcome in outcomes)
    gated = len(outcomes) - equivalent
    percent = f"{100 * killed / gated:.1f} %" if gated else "-"
    return (f"mutation score: {killed} killed of {gated} ({percent}); {len(outcomes)} mutants, {equivalent} "
            f"listed equivalent; {elapsed_s:.0f} s")


def _build_root(build_dir: Path | None, stack: ExitStack) -> Path:
    """``build_dir`` (created; each mutant's folder in it is replaced), or a temporary
    folder that ``stack`` removes."""
    if build_dir is None:
        return Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="ladder-mutation-")))
    try:
        build_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"--build-dir {build_dir}: cannot create it ({error.strerror}); give a folder "
                        "you can write") from None
    return build_dir


def run(vectors_dir: Path, build_dir: Path | None, ids: Sequence[str] | None,
        on_mutant: Callable[[str], None] | None = None, catalogue: Path = CATALOGUE) -> int:
    """Runs the check and prints the table and the score; 0 when every non-equivalent
    mutant is killed and no equivalent one is, else 1. ``on_mutant(id)`` after each build
    (a progress bar's step); ``catalogue``: the TOML file of mutants. Bad catalogues and
    vectors, and stillborn mutants (after the table), raise UserError (exit 2), a failing
    unmutated build ImplementationError or UserError with exit 3."""
    started = time.perf_counter()
    sources = source_files()
    mutants = select(load_catalogue(catalogue, sources), ids)
    vectors = read_vectors(vectors_dir)
    outcomes = []
    with ExitStack() as stack:
        root = _build_root(build_dir, stack)
        failure = kill_detail(root / "unmutated", None, sources, vectors)
        if failure is not None:
            raise UserError(f"the unmutated C twin fails the vectors ({failure}): the vectors or the build "
                            "are wrong, no mutant can be judged", exit_code=3)
        if on_mutant is not None:
            on_mutant("unmutated")
        for mutant in mutants:
            outcomes.append(run_mutant(root / mutant.id, mutant, sources, vectors))
            if on_mutant is not None:
                on_mutant(mutant.id)
    print(table(outcomes))
    print(score_line(outcomes, time.perf_counter() - started))
    stillborn = [outcome.mutant.id for outcome in outcomes if outcome.stillborn]
    if stillborn:
        raise UserError(f"{catalogue}: mutants {', '.join(stillborn)} do not compile (stillborn, gcc's error "
                        "in the table); fix their replacements")
    return 0 if all(outcome.ok for outcome in outcomes) else 1
