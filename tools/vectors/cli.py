"""Bit-exact test vectors: generate case folders from a reference implementation, verify
an implementation against them (docs/vectors.md).

  ladder vectors generate --target iir_lowpass --implementation python --out vectors
  ladder vectors verify vectors --implementation c
  ladder vectors verify vectors --implementation ./my_harness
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
from collections.abc import Iterator
from pathlib import Path

from tools import argtypes, progress
from tools.errors import UserError
from tools.vectors.engine import CaseDone, CaseResult, Report, generate, verify
from tools.vectors.format import VectorCase, find_cases, read_case
from tools.vectors.targets import TARGETS, Target, open_implementation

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
    check = actions.add_parser("verify", help="check an implementation against vectors",
                               description="Runs the implementation on every case and "
                                           "reports the first divergence of each.")
    check.add_argument("paths", nargs="+", type=Path, metavar="CASE_DIR",
                       help="case folders, or folders holding case folders")
    check.add_argument("--implementation", required=True, metavar="python|c|EXE",
                       help=IMPLEMENTATION_HELP)
    measure = actions.add_parser("coverage", help="branch coverage of the C twin by the controller vectors",
                                 description="Generates the controller vectors, runs them through the C "
                                             "harness built with gcc --coverage and prints gcovr's branch "
                                             "figures (docs/vectors.md); exit 1 below 100 %% of the "
                                             "reachable branches.")
    measure.add_argument("--build-dir", type=Path, metavar="DIR",
                         help="folder for the vectors and the two builds (its vectors, per_line and as_built "
                              "folders are replaced; default: a temporary folder)")
    measure.add_argument("--seed", type=argtypes.seed, default=1, metavar="N",
                         help="seed of the cases' plant noise (default 1)")
    mutate = actions.add_parser("mutation", help="mutation check of the C twin by the controller vectors",
                                description="Applies each mutant of tools/vectors/mutants.toml alone to a copy of "
                                            "the C twin, builds it and verifies it against the controller vectors "
                                            "(docs/vectors.md); exit 1 when a mutant not listed equivalent "
                                            "survives.")
    mutate.add_argument("--vectors", type=Path, metavar="DIR", default=None,
                        help="folder of the controller's case folders (default: the committed reference set, "
                             "firmware_ref/vectors/controller)")
    mutate.add_argument("--build-dir", type=Path, metavar="DIR",
                        help="folder for the mutants' copies and builds (one folder each, replaced; default: a "
                             "temporary folder)")
    mutate.add_argument("--mutant", action="append", dest="mutants", metavar="ID",
                        help="only this mutant (repeatable; default all)")
    progress.add_quiet_argument(mutate)
    for action in (make, check):
        action.add_argument("--timeout", type=argtypes.positive_seconds, default=10.0, metavar="S",
                            help="seconds a harness may take per answer (default 10)")
        progress.add_quiet_argument(action)


def main(args: argparse.Namespace) -> int:
    """Runs the action: 0 all good, 1 a mismatch. Bad vectors or usage raise
    VectorFormatError or UserError (exit 2), an implementation that cannot be run
    ImplementationError (exit 3); ``ladder`` prints them as one line."""
    if args.action == "coverage":
        from tools.vectors import coverage  # gcovr and the builds: only for this action

        return coverage.run(args.build_dir, args.seed)
    if args.action == "mutation":
        return _mutation(args)
    return _generate(args) if args.action == "generate" else _verify(args)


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
    with open_implementation(args.implementation, target, args.timeout) as implementation, \
            _case_bar(args, len(cases)) as on_case:
        written = generate(cases, implementation, args.out, spec=target.spec,
                           generator=args.target,
                           generator_version=args.generator_version or target.version,
                           seed=args.seed, on_case=on_case)
    for case, path in zip(cases, written):
        print(f"wrote {path} ({len(case.inputs)} cycles)")
    return 0


def _verify(args: argparse.Namespace) -> int:
    vectors = [read_case(path) for path in find_cases(args.paths)]
    groups: dict[str, list[VectorCase]] = {}
    for vector in vectors:  # python and c are chosen per case, by its generator
        key = vector.provenance.generator if args.implementation in ("python", "c") else ""
        groups.setdefault(key, []).append(vector)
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


def _target_of(generator: str, vectors: list[VectorCase]) -> Target:
    """The registered target that made these cases; their spec must still be its spec."""
    target = TARGETS.get(generator)
    if target is None:
        raise UserError(f"{vectors[0].path}: made by generator '{generator}', which is not a "
                        f"registered target ({', '.join(sorted(TARGETS))}); verify it with "
                        "--implementation EXE")
    for vector in vectors:
        if vector.spec != target.spec:
            raise UserError(f"{vector.path}: its columns, parameters, Ts or rounding differ "
                            f"from target '{generator}' (case version "
                            f"{vector.provenance.version}, target version {target.version});"
                            " regenerate the vectors")
    return target
