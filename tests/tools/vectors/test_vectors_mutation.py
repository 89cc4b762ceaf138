"""Mutation check of the C twin (tools/vectors/mutation.py, `ladder vectors mutation`):
the committed catalogue well-formed against today's sources, a bad catalogue reported by
mutant, file and snippet, verify's fail_fast, and the runner on a handful of mutants (slow)."""
from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pytest

from tools import cli
from tools.errors import UserError
from tools.vectors import mutation
from tools.vectors.engine import generate, verify
from tools.vectors.mutation import load_catalogue, write_sources
from tools.vectors.targets import TARGETS
from vectors_support import TiesToEvenIir, require_gcc

#: the mutants that survived the vectors before issue 13's cases (its text names them)
ISSUE_SURVIVORS = ("rate_limit_sign", "accel_limit_up", "recovery_ignores_valve",
                   "standby_active_before_fault_check", "law_off_valve_clamp")
#: the sign test of the output rate limit in ladder_cycle.c
RATE_LIMIT_SIGN = "if (rate_target < 0) {"


def _catalogue(tmp_path: Path, original: str, replacement: str = "int g;", file: str = "twin.c") -> Path:
    path = tmp_path / "mutants.toml"
    path.write_text(f"[[mutant]]\nid = 'm1'\nfile = '{file}'\nclass = 'limit'\noriginal = '{original}'\n"
                    f"replacement = '{replacement}'\n")
    return path


def _sources(tmp_path: Path) -> dict[str, Path]:
    source = tmp_path / "twin.c"
    source.write_text("int f(int x) { return x > 0; }\nint g(int x) { return x > 0; }\n")
    return {"twin.c": source}


def test_the_catalogue_holds_every_class_and_each_snippet_once() -> None:
    mutants = load_catalogue()  # raises on a snippet not found or found twice
    classes = Counter(mutant.kind for mutant in mutants)
    assert len(mutants) >= 40
    assert set(classes) == set(mutation.CLASSES)
    assert {mutant.id for mutant in mutants} >= set(ISSUE_SURVIVORS)
    for mutant in mutants:
        text = (mutation.source_files()[mutant.file]).read_text()
        assert text.count(mutant.original) == 1 and mutant.replacement != mutant.original
    fxp_ops = {mutant.original for mutant in mutants if mutant.file == "fxp_ops.h"}
    for operator in ("fxp_sat", "fxp_shr_floor", "fxp_shr_round", "fxp_mul_requant", "fxp_mac", "fxp_add_sat",
                     "fxp_sub_sat", "fxp_neg_sat", "fxp_abs_sat", "fxp_div_trunc", "fxp_clamp", "fxp_interp_",
                     "fxp_locate_breakpoint", "fxp_interp2", "fxp_sat_unsigned", "fxp_shl_sat"):
        body = _body(mutation.source_files()["fxp_ops.h"].read_text(), operator)
        assert any(snippet in body for snippet in fxp_ops), f"no mutant of {operator}"


def _body(text: str, function: str) -> str:
    """The text of ``function``'s definition in fxp_ops.h, up to the next definition."""
    start = re.search(rf"FXP_INLINE [a-z0-9_]+ {re.escape(function)}\(", text)
    assert start, function
    following = text.find("FXP_INLINE", start.end())
    return text[start.start():following if following >= 0 else len(text)]


def test_an_equivalent_mutant_gives_its_reason() -> None:
    equivalent = [mutant for mutant in load_catalogue() if mutant.equivalent is not None]
    assert equivalent and all(len(mutant.equivalent or "") > 30 for mutant in equivalent)


@pytest.mark.parametrize("original, file, message", [
    ("return x < 0;", "twin.c", r"mutant 'm1': its original text is not found in twin.c: 'return x < 0;'"),
    ("return x > 0;", "twin.c", r"mutant 'm1': its original text is found 2 times in twin.c"),
    ("int f", "other.c", r"mutant 'm1': file 'other.c' is in neither"),
])
def test_a_bad_snippet_names_the_mutant_file_and_text(tmp_path: Path, original: str, file: str,
                                                       message: str) -> None:
    with pytest.raises(UserError, match=message) as raised:
        load_catalogue(_catalogue(tmp_path, original, file=file), _sources(tmp_path))
    assert raised.value.exit_code == 2


def test_a_mutant_without_a_known_class_is_refused(tmp_path: Path) -> None:
    path = _catalogue(tmp_path, "int f")
    path.write_text(path.read_text().replace("'limit'", "'limt'"))
    with pytest.raises(UserError, match="mutant 'm1': class 'limt' is not one of"):
        load_catalogue(path, _sources(tmp_path))


def test_missing_vectors_are_a_user_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["vectors", "mutation", "--vectors", str(tmp_path / "none"), "--quiet"])
    assert code == 2
    assert f"--vectors {tmp_path / 'none'}: no such folder" in capsys.readouterr().err


def test_an_unknown_mutant_id_is_a_user_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["vectors", "mutation", "--mutant", "no_such_mutant", "--quiet"]) == 2
    assert "--mutant no_such_mutant: no such mutant in the catalogue" in capsys.readouterr().err


def test_a_copy_carries_exactly_the_one_change(tmp_path: Path) -> None:
    sources = _sources(tmp_path)
    (mutant,) = load_catalogue(_catalogue(tmp_path, "int f(int x) { return x > 0; }", "int f(int x) { return 1; }"),
                               sources)
    copy = tmp_path / "copy"
    copy.mkdir()
    write_sources(copy, mutant, sources)
    assert (copy / "twin.c").read_text() == ("int f(int x) { return 1; }\n"
                                             "int g(int x) { return x > 0; }\n")


@pytest.fixture(scope="module")
def controller_vectors(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two controller cases from the Python reference (seed 1)."""
    target = TARGETS["controller"]
    folder = tmp_path_factory.mktemp("controller")
    cases = [case for case in target.cases(1) if case.name in ("rate_limit", "fault_jump")]
    generate(cases, target.python(), folder, spec=target.spec, generator="controller",
             generator_version=target.version, seed=1)
    return folder


@pytest.mark.slow
def test_the_runner_kills_a_mutant_and_keeps_an_equivalent_one(
        controller_vectors: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    require_gcc()
    code = cli.main(["vectors", "mutation", "--vectors", str(controller_vectors), "--build-dir", str(tmp_path),
                     "--quiet", "--mutant", "rate_limit_sign", "--mutant", "breakpoint_at_origin"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert re.search(r"^rate_limit_sign +limit +killed +rate_limit cycle \d+ ", printed, re.MULTILINE)
    assert re.search(r"^breakpoint_at_origin +breakpoint +equivalent ", printed, re.MULTILINE)
    assert "mutation score: 1 killed of 1 (100.0 %); 2 mutants, 1 listed equivalent" in printed


@pytest.mark.slow
def test_a_survivor_fails_the_check(controller_vectors: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    """A change the vectors cannot see (a comment), not listed equivalent: exit 1."""
    require_gcc()
    catalogue = _catalogue(tmp_path, RATE_LIMIT_SIGN, RATE_LIMIT_SIGN + " /* */", "ladder_cycle.c")
    assert mutation.run(controller_vectors, tmp_path / "build", None, catalogue=catalogue) == 1
    assert re.search(r"^m1 +limit +SURVIVED +all 2 cases pass", capsys.readouterr().out, re.MULTILINE)


@pytest.mark.slow
def test_an_unmutated_copy_that_fails_stops_the_check(controller_vectors: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The sources themselves broken (the limited valve's sign, outside every snippet): no
    mutant is judged, exit 3."""
    require_gcc()
    sources = mutation.source_files()
    broken = tmp_path / "ladder_cycle.c"
    negated = "valve_target = fxp_neg_sat(st, valve_target, 32);"
    text = sources["ladder_cycle.c"].read_text()
    assert negated in text
    broken.write_text(text.replace(negated, "valve_target = fxp_sat(st, valve_target, 32);"))
    monkeypatch.setattr(mutation, "source_files", lambda: {**sources, "ladder_cycle.c": broken})
    with pytest.raises(UserError, match=r"the unmutated C twin fails the vectors \(") as raised:
        mutation.run(controller_vectors, tmp_path / "build", ["rate_limit_sign"])
    assert raised.value.exit_code == 3


@pytest.mark.slow
def test_a_stillborn_mutant_is_a_catalogue_error(controller_vectors: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    require_gcc()
    catalogue = _catalogue(tmp_path, RATE_LIMIT_SIGN, "if (rate_target < ) {", "ladder_cycle.c")
    with pytest.raises(UserError, match="mutants m1 do not compile") as raised:
        mutation.run(controller_vectors, tmp_path / "build", None, catalogue=catalogue)
    assert raised.value.exit_code == 2
    assert re.search(r"^m1 +limit +STILLBORN +.*error:", capsys.readouterr().out, re.MULTILINE)


def test_fail_fast_stops_at_the_first_failing_case(iir_vectors: list[Path]) -> None:
    """verify's fail_fast (the mutation runner's): the cases up to the first failing one,
    the same verdicts as a full run on those."""
    full = verify(iir_vectors, TiesToEvenIir())
    first_failing = next(index for index, result in enumerate(full.results) if not result.passed)
    assert first_failing < len(full.results) - 1, "the ties-to-even double must fail before the last case"
    fast = verify(iir_vectors, TiesToEvenIir(), fail_fast=True)
    assert fast.results == full.results[:first_failing + 1]
