"""Bit-exact test vectors: generate case folders from a reference implementation, verify
an implementation against them (docs/vectors.md).

  ladder vectors generate --target iir_lowpass --implementation python --out vectors
  ladder vectors verify vectors --implementation c
  ladder vectors verify --implementation ./my_harness        # the committed sets
  ladder vectors regenerate                                  # their outputs, from their inputs
  ladder vectors coverage --build-dir build/coverage
  ladder vectors mutation --vectors DIR --build-dir build/mutation

--implementation is python (the target's Python reference), c (its C harness, built
with gcc) or the command line of any harness that speaks the line protocol.
Exit codes: 0 every vector matches, 1 a mismatch, 2 bad vector files or usage, 3 the
implementation cannot be run (not found, crashed, timed out, protocol error).
"""
from __future__ import annotations

import argparse
import contextlib
import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path

from tools import argtypes, progress
from tools.errors import UserError
from tools.vectors.engine import CaseDone, CaseResult, Report, change, generate, verify
from tools.vectors.format import VectorCase, find_cases, read_case
from tools.vectors.manifest import MANIFEST_NAME
from tools.vectors.spec import VectorFormatError
from tools.vectors.targets import TARGETS, Target, committed_sets, open_implementation
from tools.vectors.vector_set import case_folders, is_set, write_index

IMPLEMENTATION_HELP = ("python (the target's Python reference), c (its C harness, built "
                       "with gcc) or a harness command line, e.g. ./build/my_harness")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``generate`` and ``verify`` actions and their options."""
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    make = actions.add_parser("generate", help="write vector case folders from a reference",
                              description="Runs the implementation on the target's cases "
                                          "and writes one folder per case.")
    make.add_argument("--target", required=True, choices=sorted(TARGETS),
                      help="the cycle to make vectors for")
    make.add_argument("--implementation", required=True, metavar="python|c|EXE",
                      help=IMPLEMENTATION_HELP)
    make.add_argument("--out", required=True, type=Path, metavar="DIR",
                      help="folder for the case folders (replaced case by case)")
    make.add_argument("--seed", type=argtypes.seed, default=1, metavar="N",
                      help="seed of the random input streams (default 1)")
    make.add_argument("--generator-version", metavar="VERSION",
                      help="version written into the manifests (default: the target's)")
    make.add_argument("--case", action="append", dest="cases", metavar="NAME",
                      help="only this case (repeatable; default all)")
    make.add_argument("--set", action="store_true", dest="as_set",
                      help="write DIR as a vector set: data files gzip-compressed and an index.json "
                           "pinning every case (implied when DIR already is one); with every case "
                           "generated, a case of the target no longer in its list is removed")
    check = actions.add_parser("verify", help="check an implementation against vectors",
                               description="Runs the implementation on every case and "
                                           "reports the first divergence of each.")
    check.add_argument("paths", nargs="*", type=Path, metavar="CASE_DIR",
                       help="case folders, folders holding case folders, or vector sets "
                            f"(default: the committed sets, {_committed_text()})")
    check.add_argument("--implementation", required=True, metavar="python|c|EXE",
                       help=IMPLEMENTATION_HELP)
    again = actions.add_parser("regenerate", help="rewrite the outputs of vectors from their inputs",
                               description="Runs the reference on the recorded inputs of every case "
                                           "and rewrites the outputs (no plant, no numpy: integers "
                                           "only), printing what changed in each case for review; "
                                           "a set's index is rewritten too.")
    again.add_argument("paths", nargs="*", type=Path, metavar="CASE_DIR",
                       help=f"case folders or vector sets (default: the committed sets, {_committed_text()})")
    again.add_argument("--implementation", default="python", metavar="python|c|EXE",
                       help="the reference to run (default python, the target's Python reference)")
    measure = actions.add_parser("coverage", help="branch coverage of the C twin by the controller vectors",
                                 description="Runs the controller vectors through the C harness built "
                                             "with gcc --coverage and prints gcovr's branch figures "
                                             "(docs/vectors.md); exit 1 below 100 %% of the reachable "
                                             "branches.")
    measure.add_argument("--build-dir", type=Path, metavar="DIR",
                         help="folder for the two builds (its per_line and as_built folders are replaced; "
                              "default: a temporary folder)")
    measure.add_argument("--vectors", type=Path, metavar="DIR",
                         help="the controller vectors to measure (default: the committed set, "
                              f"{_committed_text()})")
    mutate = actions.add_parser("mutation", help="mutation check of the C twin by the controller vectors",
                                description="Applies each mutant of tools/vectors/mutants.toml alone to a copy of "
                                            "the C twin, builds it and verifies it against the controller vectors "
                                            "(docs/vectors.md); exit 1 when a mutant not listed equivalent "
                                            "survives.")
    mutate.add_argument("--vectors", type=Path, metavar="DIR", default=None,
                        help="the controller vectors (default: the committed set, "
                             f"{_committed_text()})")
    mutate.add_argument("--build-dir", type=Path, metavar="DIR",
                        help="folder for the mutants' copies and builds (one folder each, replaced; default: a "
                             "temporary folder)")
    mutate.add_argument("--mutant", action="append", dest="mutants", metavar="ID",
                        help="only this mutant (repeatable; default all)")
    progress.add_quiet_argument(mutate)
    for action in (make, check, again):
        action.add_argument("--timeout", type=argtypes.positive_seconds, default=10.0, metavar="S",
                            help="seconds a harness may take per answer (default 10)")
        progress.add_quiet_argument(action)


def main(args: argparse.Namespace) -> int:
    """Runs the action: 0 all good, 1 a mismatch. Bad vectors or usage raise
    VectorFormatError or UserError (exit 2), an implementation that cannot be run
    ImplementationError (exit 3); ``ladder`` prints them as one line."""
    if args.action == "coverage":
        from tools.vectors import coverage  # gcovr and the builds: only for this action

        return coverage.run(args.build_dir, args.vectors)
    actions = {"generate": _generate, "verify": _verify, "regenerate": _regenerate, "mutation": _mutation}
    return actions[args.action](args)


def _committed_text() -> str:
    return ", ".join(str(path.relative_to(Path.cwd())) if path.is_relative_to(Path.cwd()) else str(path)
                     for path in committed_sets())


def _generate(args: argparse.Namespace) -> int:
    target = TARGETS[args.target]
    cases = target.cases(args.seed)
    if args.cases:
        known = {case.name for case in cases}
        unknown = sorted(set(args.cases) - known)
        if unknown:
            raise UserError(f"no case {unknown} in target '{args.target}'; its cases: "
                            f"{', '.join(sorted(known))}")
        cases = [case for case in cases if case.name in args.cases]
    as_set = args.as_set or is_set(args.out)
    before = {case.name: _previous(args.out / case.name) for case in cases}
    with open_implementation(args.implementation, target, args.timeout) as implementation, \
            _case_bar(args, len(cases)) as on_case:
        written = generate(cases, implementation, args.out, spec=target.spec,
                           generator=args.target,
                           generator_version=args.generator_version or target.version,
                           seed=args.seed, on_case=on_case, compress=as_set)
    for case, path in zip(cases, written):
        print(f"wrote {path} ({len(case.inputs)} cycles): {change(before[case.name], read_case(path))}")
    if as_set:
        if not args.cases:
            _remove_stale(args.out, args.target, {case.name for case in cases})
        print(f"wrote {write_index(args.out)}")
    return 0


def _previous(folder: Path) -> VectorCase | None:
    """The case as it was before it is rewritten (None when new or not readable)."""
    try:
        return read_case(folder) if (folder / MANIFEST_NAME).is_file() else None
    except VectorFormatError:
        return None


def _remove_stale(folder: Path, generator: str, current: set[str]) -> None:
    """Removes the set's cases of ``generator`` that are no longer among its cases."""
    for path in case_folders(folder):
        if path.name not in current and read_case(path).provenance.generator == generator:
            shutil.rmtree(path)
            print(f"removed {path} (no longer a case of target '{generator}')")


def _regenerate(args: argparse.Namespace) -> int:
    paths = args.paths or committed_sets()
    vectors = [read_case(path) for path in find_cases(paths)]
    rewritten = []
    with _case_bar(args, len(vectors)) as on_case:
        for generator, group in _by_generator(vectors).items():
            target = _target_of(generator, group, inputs_only=True)
            with open_implementation(args.implementation, target, args.timeout) as implementation:
                for vector in group:
                    path, = generate([vector.case], implementation, vector.path.parent, spec=target.spec,
                                     generator=generator, generator_version=target.version,
                                     seed=vector.provenance.seed, compress=vector.compressed)
                    rewritten.append((vector, path))
                    on_case(vector.case.name)
    for vector, path in rewritten:
        print(f"wrote {path} ({len(vector.outputs)} cycles): {change(vector, read_case(path))}")
    for folder in sorted({Path(path) for path in paths if is_set(Path(path))}):
        print(f"wrote {write_index(folder)}")
    return 0


def _verify(args: argparse.Namespace) -> int:
    vectors = [read_case(path) for path in find_cases(args.paths or committed_sets())]
    # python and c are chosen per case, by its generator
    groups = _by_generator(vectors) if args.implementation in ("python", "c") else {"": vectors}
    results: dict[Path, CaseResult] = {}
    labels = []
    with _case_bar(args, len(vectors)) as on_case:
        for generator, group in groups.items():
            target = _target_of(generator, group) if generator else None
            with open_implementation(args.implementation, target, args.timeout) as implementation:
                report = verify(group, implementation, on_case)
            results.update((result.path, result) for result in report.results)
            labels.append(report.implementation)
    report = Report(implementation=" and ".join(labels),
                    results=tuple(results[vector.path] for vector in vectors))
    print(report.text())
    return 0 if report.passed else 1


def _mutation(args: argparse.Namespace) -> int:
    from tools.vectors import mutation  # the catalogue and the builds: only for this action

    total = len(args.mutants) if args.mutants else len(mutation.load_catalogue())
    with progress.bar(total=total + 1, desc="ladder vectors mutation", unit="mutant",
                      quiet=progress.is_quiet(args)) as shown:
        def done(mutant_id: str) -> None:
            shown.set_postfix_str(mutant_id, refresh=False)
            shown.update(1)

        return mutation.run(args.vectors or mutation.DEFAULT_VECTORS, args.build_dir, args.mutants, done)


@contextlib.contextmanager
def _case_bar(args: argparse.Namespace, cases: int) -> Iterator[CaseDone]:
    """The ``on_case`` step of a bar of ``cases`` cases on stderr ("case 3/12", the case
    just run after it); see ``tools.progress``."""
    with progress.bar(total=cases, desc=f"ladder vectors {args.action}", unit="case",
                      quiet=progress.is_quiet(args)) as shown:
        def done(name: str) -> None:
            shown.set_postfix_str(name, refresh=False)
            shown.update(1)

        yield done


def _by_generator(vectors: Sequence[VectorCase]) -> dict[str, list[VectorCase]]:
    groups: dict[str, list[VectorCase]] = {}
    for vector in vectors:
        groups.setdefault(vector.provenance.generator, []).append(vector)
    return groups


def _target_of(generator: str, vectors: list[VectorCase], inputs_only: bool = False) -> Target:
    """The registered target that made these cases; their spec must still be its spec
    (``inputs_only``: their inputs and parameters, to rewrite the outputs)."""
    target = TARGETS.get(generator)
    if target is None:
        raise UserError(f"{vectors[0].path}: made by generator '{generator}', which is not a "
                        f"registered target ({', '.join(sorted(TARGETS))}); verify it with "
                        "--implementation EXE")
    for vector in vectors:
        if inputs_only:
            if (vector.spec.inputs, vector.spec.parameters) != (target.spec.inputs, target.spec.parameters):
                raise UserError(f"{vector.path}: its input or parameter columns differ from target "
                                f"'{generator}' (version {target.version}); its inputs cannot be replayed: "
                                f"record the case again with 'ladder vectors generate --target {generator} "
                                f"--case {vector.case.name} --set --out {vector.path.parent}'")
        elif vector.spec != target.spec:
            raise UserError(f"{vector.path}: its columns, parameters, Ts or rounding differ "
                            f"from target '{generator}' (case version "
                            f"{vector.provenance.version}, target version {target.version});"
                            " regenerate the vectors")
    return target
