"""The C twin of the fixed-point cycle (firmware_ref/c/ladder_cycle.c, ladder_state_machine.c) against the
Python cycle.

The harness (firmware_ref/c/ladder_harness.c) is built with gcc, strict C99 flags, once
plain -O2 and once with -fsanitize=undefined,address, and driven over the vector line
protocol. A randomized differential test (hypothesis) feeds Python and C the same raw
input streams, within and beyond the plausible ranges, with random freshness flags and
deadman, and compares every output and state column of every cycle. Also: the
harness's columns are the target's, both build styles (one translation unit, or the
cycle linked) work, bad requests are refused, and
the benchmark mode replays the real cycle. Without gcc these tests fail, never skip.
"""
from __future__ import annotations

import random
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import firmware_ref
from firmware_ref.fixed import cycle
from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.qformats import INPUTS
from tools.vectors.controller import SPEC, ControllerCycle
from tools.vectors.engine import first_divergence
from tools.vectors.format import Case, format_row
from tools.vectors.protocol import Executable, run_case
from tools.vectors.targets import C_INCLUDE_FLAGS, STRICT_C99, makefile_flags

C_DIR = Path(firmware_ref.__file__).parent / "c"
HARNESS = C_DIR / "ladder_harness.c"
CYCLE_SOURCES = makefile_flags(C_DIR / "Makefile", "CYCLE_SOURCES")
SANITIZE = ("-O1", "-g", "-fsanitize=undefined,address", "-fno-sanitize-recover=all")
BUILDS = {"O2": ("-O2",), "sanitized": SANITIZE}
FIELDS = tuple(column.name for column in SPEC.inputs)
WORDS = {column.name: column.word_range for column in SPEC.inputs}
PLAUSIBLE = {entry.name: (entry.minimum, entry.maximum) for entry in INPUTS}


def gcc() -> str:
    path = shutil.which("gcc")
    if path is None:
        pytest.fail("gcc not found on PATH: the C twin tests need it (Debian: apt-get install gcc); "
                    "they never skip")
    return path


@pytest.fixture(scope="module", params=sorted(BUILDS))
def built(request: pytest.FixtureRequest, c_build) -> Path:
    """The harness of each build, built once per test run (tests/conftest.py)."""
    return c_build(HARNESS, BUILDS[request.param])


@pytest.fixture(scope="module")
def harness(built: Path) -> Iterator[Executable]:
    """One harness process for the module; leaving it checks exit status 0 (a sanitizer
    report at exit would fail it)."""
    with Executable([str(built)], timeout_s=30.0) as process:
        yield process


def python_and_c(harness: Executable, case: Case) -> tuple[list, list]:
    return run_case(ControllerCycle(), SPEC, case), run_case(harness, SPEC, case)


def clean_row(lever: int = 0, deadman: int = 1, angle: int = 65_000) -> tuple[int, ...]:
    return (lever, deadman, angle, 1200, -40, 53_200, 3000, 1, 1, 1, 1, 1)


# --- builds and the harness --------------------------------------------------------------

def test_the_cycle_builds_with_the_brief_flags_and_linked_separately(tmp_path: Path) -> None:
    """Each source of the cycle (CYCLE_SOURCES of the Makefile) alone with the strict flags
    (a superset of the brief's -std=c99 -Wall -Wextra -Werror -pedantic), and the harness
    as a firmware team builds it: -DLADDER_HARNESS_LINKED plus the cycle's objects."""
    compiler = gcc()
    objects = [tmp_path / Path(source).with_suffix(".o").name for source in CYCLE_SOURCES]
    for source, target in zip(CYCLE_SOURCES, objects):
        subprocess.run([compiler, *STRICT_C99, "-O2", *C_INCLUDE_FLAGS, "-c", str(C_DIR / source), "-o", str(target)],
                       check=True)
    linked = tmp_path / "linked_harness"
    subprocess.run([compiler, *STRICT_C99, "-O2", "-DLADDER_HARNESS_LINKED", *C_INCLUDE_FLAGS, str(HARNESS),
                    *map(str, objects), "-o", str(linked)], check=True)
    case = Case("linked", "power-up, a move, a fault", {"law": 2, "observer": 0},
                [clean_row(0, 0)] * 20 + [clean_row(1000)] * 200 + [clean_row(1000, angle=70_000)] * 5)
    with Executable([str(linked)]) as process:
        python, c = python_and_c(process, case)
    assert first_divergence(SPEC.outputs, python, c) is None


def test_the_harness_columns_are_the_targets() -> None:
    source = HARNESS.read_text(encoding="ascii")

    coefficients = re.search(r"#define COEFFICIENTS\(C, X\)(.*?)\n\n", source, re.S).group(1)
    bits, sign = re.search(r"#define SCHED_COLUMN\(X, name, NAME\) X\(sched_##name, (\d+), ([01]),", source).groups()
    sched_columns = " ".join(f"X(sched_{name}, {bits}, {sign}, _)"
                             for name in re.findall(r"C\(X, (\w+), \w+\)", coefficients))
    band_words = re.search(r"#define BAND_STATE_COLUMNS\(X, name\)(.*?)\n\n", source, re.S).group(1)

    def band_columns(match: re.Match[str]) -> str:  # as BAND_STATE_COLUMNS expands it
        return re.sub(r"X\(name##(_\d+)", lambda word: f"X({match.group(1)}{word.group(1)}", band_words)

    def table(macro: str) -> list[tuple[str, int, bool]]:
        body = re.search(rf"#define {macro}\(X\)(.*?)\n\n", source, re.S).group(1)
        body = body.replace("COEFFICIENTS(SCHED_COLUMN, X)", sched_columns)  # as SCHED_COLUMN expands it
        body = re.sub(r"BAND_STATE_COLUMNS\(X, (\w+)\)", band_columns, body)
        return [(name, int(bits), sign == "1") for name, bits, sign in re.findall(r"X\((\w+), (\d+), ([01]),", body)]

    for macro, columns in (("PARAM_COLUMNS", SPEC.parameters), ("INPUT_COLUMNS", SPEC.inputs),
                           ("OUTPUT_COLUMNS", SPEC.outputs)):
        assert table(macro) == [(column.name, column.word_length, column.signed) for column in columns], macro


@pytest.mark.parametrize(("request_line", "problem"), [
    ("RESET bad law=3 observer=0", "law 3 or observer 0 is unknown"),
    ("RESET bad law=2", "parameter 'observer' missing"),
    ("RESET bad law=2 observer=2", "'2' is not a decimal value of its 1-bit word"),
    ("0000 0 00000 000000 0000 0000 0000 1 1 1 1 1", "before RESET"),
])
def test_the_harness_refuses_bad_requests(built: Path, request_line: str, problem: str) -> None:
    result = subprocess.run([str(built)], input=request_line + "\n", capture_output=True, text=True,
                            timeout=30, check=False)
    assert result.returncode == 2 and result.stdout.startswith("ERROR line 1: ") and problem in result.stdout


def test_the_bench_mode_replays_the_cycle(built: Path) -> None:
    """Two replays of a stream: the checksum is twice the sum of the Python valve words."""
    rows = [clean_row(0, 0)] * 20 + [clean_row(1000)] * 300 + [clean_row(-1000)] * 300
    text = "# " + " ".join(FIELDS) + "\n" + "".join(format_row(SPEC.inputs, row) + "\n" for row in rows)
    result = subprocess.run([str(built), "--bench", "2", "2", "0"], input=text, capture_output=True, text=True,
                            timeout=60, check=True)
    speeds, checksum = result.stdout.splitlines()
    assert len(speeds.split()) == 3 and all(float(value) > 0 for value in speeds.split()[1:])
    state, valves = cycle.initial_state(), 0
    for row in rows:
        state, outputs = cycle.step(state, cycle.make_inputs(*row))
        valves += outputs.valve
    assert valves != 0 and checksum == f"checksum {2 * valves}"


# --- Python and C on the same streams ----------------------------------------------------

def test_a_case_with_every_mode_matches(harness: Executable) -> None:
    rows = ([clean_row(0, 0)] * 20 + [clean_row(1000)] * 150 + [clean_row(0)] * 80
            + [clean_row(0, angle=66_000)] + [clean_row(0, 0)] * 120 + [clean_row(-700)] * 100)
    for law in (0, 1, 2):
        for observer in (0, 1):
            python, c = python_and_c(harness, Case("modes", "", {"law": law, "observer": observer}, rows))
            assert {row[1] for row in python} == {0, 1, 2, 3}
            assert first_divergence(SPEC.outputs, python, c) is None, (law, observer)


def _stream(seed: int, law: int, segments: list[tuple[str, int, int, int]]) -> list[tuple[int, ...]]:
    """Raw input rows: 15 clean cycles (INIT -> ACTIVE), then each segment ``(kind,
    cycles, lever, deadman)``: clean (plausible, all fresh), stale (each frame not fresh
    with probability 1/4 per cycle: mostly held, sometimes a fault), beyond (now and then
    a field just beyond its plausible range or anywhere in its word) or chaos (every
    field and flag random); deadman 2 = random per cycle."""
    rng = random.Random(seed)
    angle, length, load = rng.randint(-12_000, 75_000), rng.randint(10_000, 56_000), rng.randint(0, 5000)
    rows = []
    for kind, cycles, lever, deadman in [("clean", 15, 0, 1), *segments]:
        for _ in range(cycles):
            angle = max(-15_000, min(78_000, angle + rng.randint(-30, 30) + lever // 40))
            length = max(10_000, min(56_000, length + rng.choice((0, 0, 0, 1, -1, 120, -120))))
            values = {"lever": lever, "deadman": rng.randint(0, 1) if deadman == 2 else deadman, "angle": angle,
                      "strain": rng.randint(-20_000, 20_000), "gyro": rng.randint(-3000, 3000), "length": length,
                      "load": load, **{name: 1 for name in FIELDS[7:]}}
            if kind == "stale":
                values.update({name: 0 for name in FIELDS[7:] if rng.random() < 0.25})
            elif kind == "beyond" and rng.random() < 0.3:
                name = rng.choice(FIELDS[:7])
                low, high = WORDS[name]
                beyond = (PLAUSIBLE[name][0] - 1, PLAUSIBLE[name][1] + 1, rng.randint(low, high))
                values[name] = max(low, min(high, rng.choice(beyond)))
            elif kind == "chaos":
                values = {name: rng.randint(*WORDS[name]) for name in FIELDS}
            rows.append(tuple(values[name] for name in FIELDS))
    return rows


#: clean segments weighted up, so that the streams spend time in ACTIVE and recover from FAULT
SEGMENTS = st.lists(st.tuples(st.sampled_from(["clean", "clean", "clean", "stale", "beyond", "chaos"]),
                              st.integers(1, 200),
                              st.one_of(st.sampled_from([0, 1000, -1000]), st.integers(-1000, 1000)),
                              st.sampled_from([0, 1, 1, 2])), min_size=1, max_size=8)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), law=st.integers(0, 2), observer=st.integers(0, 1), segments=SEGMENTS)
def test_random_streams_match_every_output_of_every_cycle(harness: Executable, seed: int, law: int, observer: int,
                                                          segments: list[tuple[str, int, int, int]]) -> None:
    case = Case("random", "", {"law": law, "observer": observer}, _stream(seed, law, segments))
    python, c = python_and_c(harness, case)
    assert first_divergence(SPEC.outputs, python, c) is None


def test_law_off_lever_at_the_end_of_its_word_matches_and_keeps_its_direction(harness: Executable) -> None:
    """Law off, ACTIVE, a lever of 32767 latched for one cycle (its range fault acts from
    the next): the command is clipped to full scale before it is scaled, so every operand
    stays in int32 and C gives Python's valve; the valve ramps up, as the lever asks (an
    unclipped command once left int32 there and reversed the C valve)."""
    rows = [clean_row(0, 0, 70_000)] * 20 + [clean_row(0, 1, 70_000)] * 5 + [clean_row(32_767, 1, 70_000)] \
        + [clean_row(0, 1, 70_000)] * 5
    python, c = python_and_c(harness, Case("law_off_lever", "", {"law": cycle.LAW_OFF, "observer": 0}, rows))
    assert first_divergence(SPEC.outputs, python, c) is None
    valve = [row[0] for row in python]
    assert python[24][1] == sm.ACTIVE and valve[24] == 0 and valve[25] > 0
