"""The controller's bit-exact test vectors (target ``controller``, tools/vectors/controller.py).

Through the ``ladder vectors`` command: generating twice gives identical files; the
Python reference and the C twin (gcc -O2, -O0, -O1, -O3, -Os and -fsanitize=undefined,address; gcc -m32
-O2 and -O0; clang -O2, -O0 and -O3) pass every output of every cycle of every case (exit 0); a C build whose shr_round calls in
the cycle round ties toward -inf instead of +inf fails (exit 1), each failing case reported with its first
divergence (cycle, signal, expected/actual hex, LSB difference) as the vector files hold
it. The case list is the one documented in docs/c_twin.md, and each case exercises what
it says: laws and observers, modes and every fault transition, at-limit values without
a fault, end stops, schedule breakpoints, saturation.
"""
from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

import firmware_ref
import tools.cli
from firmware_ref.fixed import state_machine as sm
from firmware_ref.generated.fixed_schedule import ANGLE_WINDOW, LENGTH_AXIS, LOAD_AXIS
from tools.vectors.controller import BLOCK_CYCLES, LEAD_CYCLES, SPEC
from tools.vectors.engine import verify
from tools.vectors.protocol import Executable

C_DIR = Path(firmware_ref.__file__).parent / "c"
DOC = Path(__file__).resolve().parents[3] / "docs" / "c_twin.md"
SANITIZE = ("-O1", "-g", "-fsanitize=undefined,address", "-fno-sanitize-recover=all")
#: rounds ties toward -inf in every fxp_shr_round call of the cycle (not inside fxp_ops.h)
PERTURBATION = """#define _POSIX_C_SOURCE 199309L /* first: the harness's own define comes after -include */
#include "fxp_ops.h"
static inline int64_t ties_down_shr_round(int64_t x, int n)
{
    return n == 0 ? x : -fxp_shr_round(-x, n);
}
#define fxp_shr_round ties_down_shr_round
"""
FAIL_LINE = re.compile(r"FAIL (?P<case>\S+): cycle (?P<cycle>\d+), signal (?P<signal>\w+)(?: \(also [^)]*\))?: "
                       r"expected (?P<expected>[0-9A-F]+), actual (?P<actual>[0-9A-F]+) \((?P<lsb>[+-]\d+) LSB\); "
                       r"(?P<differ>\d+) of (?P<cycles>\d+) cycles differ")


def ladder(*args: object) -> tuple[int, str, str]:
    """``ladder vectors ARGS`` in process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = tools.cli.main(["vectors", *map(str, args)])
    assert "Traceback" not in err.getvalue()
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def vectors(controller_vectors: Path) -> Path:
    """The controller's committed vector set (tests/conftest.py)."""
    return controller_vectors


@pytest.fixture(scope="module")
def outputs(controller_cases) -> dict[str, tuple[dict[str, list[int]], dict[str, list[int]]]]:
    """case -> (output columns, input columns), values per cycle."""
    table = {}
    for name, vector in controller_cases.items():
        table[name] = tuple({column.name: [row[index] for row in rows] for index, column in enumerate(columns)}
                                   for columns, rows in ((SPEC.outputs, vector.outputs),
                                                         (SPEC.inputs, vector.case.inputs)))
    return table


@pytest.mark.parametrize("implementation", ["python", "c"])
def test_the_reference_and_the_c_twin_pass_every_vector(vectors: Path, controller_cases, implementation: str) -> None:
    code, text, err = ladder("verify", vectors, "--implementation", implementation)
    assert code == 0, text + err
    assert text.count("PASS ") == len(controller_cases) and "FAIL" not in text


#: (compiler, flags) of the firmware team's builds besides gcc -O2 (above): the optimization
#: levels, sanitized, 32-bit x86 (gcc-multilib) and clang (docs/c_twin.md, "Targets")
BUILDS = {"sanitized": ("gcc", SANITIZE), "O0": ("gcc", ("-O0",)), "O1": ("gcc", ("-O1",)),
          "O3": ("gcc", ("-O3",)), "Os": ("gcc", ("-Os",)),
          "m32-O2": ("gcc", ("-m32", "-O2")), "m32-O0": ("gcc", ("-m32", "-O0")),
          "clang-O2": ("clang", ("-O2",)), "clang-O0": ("clang", ("-O0",)), "clang-O3": ("clang", ("-O3",))}
ELF_CLASS = {1: "32-bit", 2: "64-bit"}  # e_ident[EI_CLASS], byte 4 of an ELF file


@pytest.mark.parametrize(("compiler", "flags"), BUILDS.values(), ids=BUILDS.keys())
def test_the_c_twin_passes_every_vector_on_every_build(controller_cases, c_build, compiler: str,
                                                       flags: tuple[str, ...]) -> None:
    """No result may depend on the optimizer, the word size or the compiler (undefined
    behaviour would show here first; the sanitized build names it). Verified with the engine
    of `ladder vectors verify` (tools.vectors.engine.verify) on the cases read once; the command
    itself is tested above."""
    harness = c_build(C_DIR / "ladder_harness.c", flags, compiler)
    assert ELF_CLASS[harness.read_bytes()[4]] == ("32-bit" if "-m32" in flags else "64-bit")
    with Executable([str(harness)], name=f"{compiler} {' '.join(flags)}") as process:
        report = verify(controller_cases.values(), process)
    assert report.passed and len(report.results) == len(controller_cases), report.text()


def test_a_perturbed_c_build_fails_at_its_first_divergence(vectors: Path, controller_cases, tmp_path: Path,
                                                            c_build) -> None:
    perturbation = tmp_path / "ties_down.h"
    perturbation.write_text(PERTURBATION, encoding="ascii")
    harness = c_build(C_DIR / "ladder_harness.c", ("-O2", "-include", str(perturbation)))
    code, text, _ = ladder("verify", vectors, "--implementation", harness)
    assert code == 1
    failures = [FAIL_LINE.fullmatch(line) for line in text.splitlines() if line.startswith("FAIL")]
    assert failures and all(failures), text
    columns = {column.name: column for column in SPEC.outputs}
    for failure in failures:
        vector = controller_cases[failure["case"]]
        column = columns[failure["signal"]]
        expected = vector.outputs[int(failure["cycle"])][SPEC.outputs.index(column)]
        assert failure["expected"] == column.to_hex(expected)
        assert int(failure["lsb"]) == column.from_hex(failure["actual"]) - expected != 0
        assert failure["cycles"] == str(len(vector.outputs))
    assert text.splitlines()[-1].endswith(f"{len(controller_cases) - len(failures)} passed, "
                                          f"{len(failures)} failed")


def test_the_documented_case_list_is_the_committed_one(controller_cases) -> None:
    documented = re.findall(r"^\| `([\w.-]+)` \|", DOC.read_text(encoding="utf-8"), re.M)
    assert sorted(documented) == sorted(controller_cases)
    cycles = [len(vector.outputs) for vector in controller_cases.values()]
    assert max(cycles) <= 3000 and sum(cycles) <= 24_000


def test_the_cases_cover_every_mode_transition_and_fault_bit(outputs) -> None:
    transitions, causes = set(), 0
    for out, _ in outputs.values():
        modes = out["mode"]
        transitions |= {(before, after) for before, after in zip(modes, modes[1:]) if before != after}
        causes |= _union(out["causes"])
    assert transitions >= {(sm.INIT, sm.STANDBY), (sm.STANDBY, sm.ACTIVE), (sm.ACTIVE, sm.STANDBY),
                           (sm.ACTIVE, sm.FAULT), (sm.STANDBY, sm.FAULT), (sm.FAULT, sm.STANDBY)}
    assert causes == sum(sm.FAULT_BITS.values())
    stale, _ = outputs["fault_stale"]
    assert any(c and m == sm.INIT for c, m in zip(stale["causes"], stale["mode"]))  # causes in INIT
    assert max(bin(code).count("1") for code in stale["fault_code"]) >= 2  # a second cause joins in FAULT


def test_the_cases_cover_both_observers_and_all_laws(controller_cases) -> None:
    params = {tuple(vector.case.params.values()) for vector in controller_cases.values()}
    assert {law for law, _ in params} == {0, 1, 2} and {observer for _, observer in params} == {0, 1}


@pytest.mark.parametrize("case", ["fault_stale", "fault_range", "fault_jump"])
def test_values_at_their_limits_give_no_fault_and_one_beyond_does(outputs, case: str) -> None:
    """Each episode: the at-limit (or held-stale) values act at +10, the faults from +30."""
    out, _ = outputs[case]
    episodes = (len(out["mode"]) - LEAD_CYCLES) // BLOCK_CYCLES
    for episode in range(episodes):
        start = LEAD_CYCLES + episode * BLOCK_CYCLES
        block = out["causes"][start:start + BLOCK_CYCLES]
        first = next(k for k, cause in enumerate(block) if cause)
        assert 25 <= first <= 33, (episode, first)
        assert sm.FAULT in out["mode"][start:start + BLOCK_CYCLES]
        assert out["mode"][start + BLOCK_CYCLES - 1] == sm.STANDBY  # recovered before the next episode


def test_the_end_stop_cases_reach_the_window_edges(outputs) -> None:
    upper, _ = outputs["end_stop_upper"]
    lower, _ = outputs["end_stop_lower"]
    off, off_inputs = outputs["end_stop_upper_law_off"]
    assert any(c == hi != 0 for c, hi in zip(upper["committed"], upper["committed_hi"]))
    assert any(c == lo != 0 for c, lo in zip(lower["committed"], lower["committed_lo"]))
    assert max(angle << 8 for angle in off_inputs["angle"]) >= ANGLE_WINDOW[1]


def test_the_move_cases_use_full_lever_both_ways_and_release_the_deadman(outputs) -> None:
    out, inputs = outputs["full_lever_both_ways"]
    active = [lever for lever, mode in zip(inputs["lever"], out["mode"]) if mode == sm.ACTIVE]
    assert 1000 in active and -1000 in active
    out, inputs = outputs["deadman_release"]
    releases = [k for k in range(1, len(out["mode"]))
                if out["mode"][k - 1] == sm.ACTIVE and out["mode"][k] == sm.STANDBY]
    assert releases and inputs["lever"][releases[0]] == 1000 and out["valve"][releases[0]] != 0


@pytest.mark.parametrize("case", ["schedule_grid_mimo", "schedule_grid_paper"])
def test_the_schedule_cases_visit_every_breakpoint(outputs, case: str) -> None:
    out, _ = outputs[case]
    origin, shift, points = LENGTH_AXIS
    lengths = set(out["length"])
    for node in (origin + (index << shift) for index in range(points)):
        assert {node - 1, node, node + 1} <= lengths
    load_origin, load_shift, load_points = LOAD_AXIS
    assert {load_origin + (index << load_shift) for index in range(load_points)} <= set(out["load"])
    assert 0 < sum(out["schedule_clamped"]) < len(out["schedule_clamped"])
    assert not _union(out["causes"])  # the walk stays inside the jump limits


def test_the_saturation_case_saturates(outputs) -> None:
    out, _ = outputs["saturation"]
    assert sum(out["saturated"]) >= 10 and out["saturations"][-1] >= 10


def _union(values: list[int]) -> int:
    union = 0
    for value in values:
        union |= value
    return union
