"""Case folders: round trip, byte-identical regeneration, atomic writing, and every kind
of corruption refused with a message naming file, line (cycle), column and the remedy."""
from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tools.vectors import (
    Case, Column, CycleSpec, Provenance, VectorFormatError, generate, read_case, write_case,
)
from tools.vectors.format import find_cases
from tools.vectors.spec import RowError, format_row, parse_row
from tools.vectors.targets import Target
from vectors_support import edit_manifest

PROVENANCE = Provenance(generator="unit", version="0.1", seed=(1 << 63) - 1)


# --- fields and round trip ---------------------------------------------------------

@pytest.mark.parametrize(("column", "value", "field"), [
    (Column("a", 64), -(1 << 63), "8000000000000000"),
    (Column("a", 64), -1, "FFFFFFFFFFFFFFFF"),
    (Column("a", 64, signed=False), (1 << 64) - 1, "FFFFFFFFFFFFFFFF"),
    (Column("a", 24), -1, "FFFFFF"),
    (Column("a", 20), -(1 << 19), "80000"),
    (Column("a", 16), 32767, "7FFF"),
    (Column("a", 16), -32768, "8000"),
    (Column("a", 1, signed=False), 1, "1"),
    (Column("a", 1), -1, "1"),
    (Column("a", 3), -4, "4"),
    (Column("a", 5, signed=False), 31, "1F"),
])
def test_fields_are_fixed_width_twos_complement(column: Column, value: int, field: str) -> None:
    assert column.to_hex(value) == field
    assert column.from_hex(field) == value
    assert column.from_hex(field.lower()) == value


@pytest.mark.parametrize(("column", "field", "problem"), [
    (Column("a", 16), "0FFF0", "has 5 hex digits, expected 4 (int16)"),
    (Column("a", 16), "FFF", "has 3 hex digits, expected 4 (int16)"),
    (Column("a", 16), "0x1F", "is not hexadecimal"),
    (Column("a", 16), "+0FF", "is not hexadecimal"),
    (Column("a", 16), "1_FF", "is not hexadecimal"),
    (Column("a", 3), "8", "does not fit the int3 word"),
    (Column("a", 1, signed=False), "2", "does not fit the uint1 word"),
])
def test_bad_fields_are_refused(column: Column, field: str, problem: str) -> None:
    with pytest.raises(ValueError, match=re.escape(problem)):
        column.from_hex(field)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(data=st.data())
def test_a_row_parses_the_same_in_one_match_as_field_by_field(data: st.DataObject) -> None:
    """parse_row's one-match path (a canonical row) and its field-by-field path (any other
    spacing, lower case) give the same values; a top digit beyond the word is refused by both."""
    row_columns = data.draw(columns("c", 1))
    values = tuple(data.draw(st.integers(*column.word_range)) for column in row_columns)
    canonical = format_row(row_columns, values)
    spaced = "\t" + "  ".join(field.lower() for field in canonical.split(" ")) + " "
    assert parse_row(row_columns, canonical) == parse_row(row_columns, spaced) == values
    odd = [index for index, column in enumerate(row_columns) if column.word_length % 4]
    if odd:
        fields = canonical.split(" ")
        fields[odd[0]] = "F" * row_columns[odd[0]].width
        for text in (" ".join(fields), "  ".join(fields)):
            with pytest.raises(RowError, match=f"column '{row_columns[odd[0]].name}': .*does not fit"):
                parse_row(row_columns, text)


@st.composite
def columns(draw: st.DrawFn, prefix: str, min_size: int) -> tuple[Column, ...]:
    result = []
    for index in range(draw(st.integers(min_size, 4))):
        signed = draw(st.booleans())
        bits = draw(st.integers(1, 64))
        low, high = Column("c", bits, signed=signed).word_range
        bounds = sorted(draw(st.lists(st.integers(low, high), min_size=2, max_size=2)))
        result.append(Column(f"{prefix}{index}", bits, draw(st.integers(-70, 70)), signed,
                             *bounds, description=draw(st.text(max_size=8))))
    return tuple(result)


def rows(draw: st.DrawFn, spec_columns: tuple[Column, ...], n: int) -> list[tuple[int, ...]]:
    return [tuple(draw(st.integers(c.minimum, c.maximum)) for c in spec_columns)
            for _ in range(n)]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data())
def test_round_trip(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    spec = CycleSpec(inputs=data.draw(columns("in", 1)), outputs=data.draw(columns("out", 1)),
                     parameters=data.draw(columns("p", 0)),
                     ts_us=data.draw(st.integers(1, 1 << 40)), rounding=data.draw(st.text()))
    n = data.draw(st.integers(0, 20))
    params = {c.name: data.draw(st.integers(c.minimum, c.maximum)) for c in spec.parameters}
    case = Case("round_trip", data.draw(st.text()), params, rows(data.draw, spec.inputs, n))
    outputs = rows(data.draw, spec.outputs, n)
    folder = write_case(tmp_path_factory.mktemp("rt"), spec, case, outputs, PROVENANCE)
    vector = read_case(folder)
    assert vector.spec == spec
    assert vector.case.params == params and vector.case.description == case.description
    assert list(vector.case.inputs) == case.inputs and list(vector.outputs) == outputs
    assert vector.provenance == PROVENANCE
    widths = [c.width for c in spec.outputs]
    for line in (folder / "outputs.hex").read_text().splitlines()[1:]:
        assert [len(field) for field in line.split(" ")] == widths


def test_manifest_records_spec_hashes_and_int64_as_strings(iir_vectors: list[Path]) -> None:
    folder = iir_vectors[0]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["schema"] == "ladder-vectors" and manifest["schema_version"] == 1
    assert manifest["ts_us"] == 10_000 and manifest["case"] == folder.name
    assert manifest["generator"] == {"name": "iir_lowpass", "version": "1"}
    assert manifest["seed"] == "1"
    assert "ties toward +inf" in manifest["rounding"]
    state = manifest["outputs"]["columns"][1]
    assert state == {"name": "state", "signed": True, "word_length": 32, "fraction_length": 23,
                     "range": ["-8388608", "8388607"],
                     "description": "filter state after the cycle, Q23"}
    assert set(manifest["parameters"]["values"]) == {"alpha", "initial"}
    for group in ("inputs", "outputs"):
        data = (folder / manifest[group]["file"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == manifest[group]["sha256"]
        assert data.count(b"\n") == manifest["cycles"] + 1
    assert (folder / "outputs.hex").read_text().startswith("# y state saturations\n")


# --- deterministic, atomic writing -------------------------------------------------

def tree_bytes(folder: Path) -> dict[str, bytes]:
    return {str(path.relative_to(folder)): path.read_bytes()
            for path in sorted(folder.rglob("*")) if path.is_file()}


def test_regeneration_is_byte_identical(iir: Target, iir_vectors: list[Path],
                                        tmp_path: Path) -> None:
    again = generate(iir.cases(1), iir.python(), tmp_path, spec=iir.spec,
                     generator="iir_lowpass", generator_version=iir.version, seed=1)
    assert tree_bytes(tmp_path) == tree_bytes(iir_vectors[0].parent)
    # regenerating over the existing folders replaces them and leaves nothing else
    generate(iir.cases(1), iir.python(), tmp_path, spec=iir.spec,
             generator="iir_lowpass", generator_version=iir.version, seed=1)
    assert tree_bytes(tmp_path) == tree_bytes(iir_vectors[0].parent)
    assert sorted(os.listdir(tmp_path)) == sorted(path.name for path in again)
    other_seed = generate(iir.cases(2), iir.python(), tmp_path / "seed2", spec=iir.spec,
                          generator="iir_lowpass", generator_version=iir.version, seed=2)
    assert (other_seed[3] / "inputs.hex").read_bytes() != (again[3] / "inputs.hex").read_bytes()


SMALL = CycleSpec(inputs=(Column("x", 8),), outputs=(Column("y", 8, minimum=-10, maximum=10),))


def test_bad_value_writes_nothing(tmp_path: Path) -> None:
    case = Case("c1", "", {}, [(1,), (2,)])
    with pytest.raises(VectorFormatError, match=r"case 'c1', outputs, cycle 1, column 'y': "
                       r"value 11 \(0x0B\) is outside the declared range -10..10"):
        write_case(tmp_path, SMALL, case, [(1,), (11,)], PROVENANCE)
    assert os.listdir(tmp_path) == []


def test_failed_rewrite_keeps_the_previous_case(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    folder = write_case(tmp_path, SMALL, Case("c1", "old", {}, [(1,)]), [(1,)], PROVENANCE)
    before = tree_bytes(folder)
    real_write = Path.write_bytes

    def disk_full_on_outputs(path: Path, data: bytes) -> int:
        if path.name == "outputs.hex":
            raise OSError(28, "No space left on device")
        return real_write(path, data)

    monkeypatch.setattr(Path, "write_bytes", disk_full_on_outputs)
    with pytest.raises(VectorFormatError, match=r"c1: cannot be written \(No space left on "
                       r"device\); check the output folder"):
        write_case(tmp_path, SMALL, Case("c1", "new", {}, [(2,)]), [(2,)], PROVENANCE)
    assert os.listdir(tmp_path) == ["c1"] and tree_bytes(folder) == before


@pytest.mark.parametrize(("case", "outputs", "problem"), [
    (Case("../escape", "", {}, [(1,)]), [(1,)], "the name must be letters"),
    (Case("c", "", {"gain": 1}, [(1,)]), [(1,)], "parameters ['gain'] do not match"),
    (Case("c", "", {}, [(1,), (2,)]), [(1,)], "1 output rows for 2 input rows"),
    (Case("c", "", {}, [(1, 2)]), [(1,)], "inputs, cycle 0: 2 values, expected 1 (x)"),
    (Case("c", "", {}, [(1,)]), [(1.5,)], "column 'y': 1.5 is not an integer"),
])
def test_bad_cases_are_refused(tmp_path: Path, case: Case, outputs: list, problem: str) -> None:
    with pytest.raises(VectorFormatError, match=re.escape(problem)):
        write_case(tmp_path, SMALL, case, outputs, PROVENANCE)
    assert os.listdir(tmp_path) == []


def test_unwritable_output_folder(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(VectorFormatError, match=r"file: cannot be created \(File exists\)"):
        write_case(tmp_path / "file", SMALL, Case("c1", "", {}, [(1,)]), [(1,)], PROVENANCE)


def test_a_foreign_folder_is_not_replaced(tmp_path: Path) -> None:
    (tmp_path / "c1").mkdir()
    (tmp_path / "c1" / "notes.txt").write_text("mine")
    with pytest.raises(VectorFormatError, match="exists and is not a vector case"):
        write_case(tmp_path, SMALL, Case("c1", "", {}, [(1,)]), [(1,)], PROVENANCE)
    assert (tmp_path / "c1" / "notes.txt").read_text() == "mine"


# --- corruption: each kind refused with its own message ----------------------------

def edit_lines(file_name: str, edit: Callable[[list[str]], list[str]]) -> Callable[[Path], None]:
    """``corrupt(folder)``: the lines (with their ends) of the folder's ``file_name`` changed by ``edit``."""
    def corrupt(folder: Path) -> None:
        path = folder / file_name
        path.write_text("".join(edit(path.read_text().splitlines(keepends=True))))
    return corrupt


def replace_field(file_name: str, line_no: int, column: int, field: str) -> Callable[[Path], None]:
    """``corrupt(folder)``: field ``column`` of line ``line_no`` of ``file_name`` set to ``field``."""
    def edit(lines: list[str]) -> list[str]:
        fields = lines[line_no - 1].split()
        fields[column] = field
        lines[line_no - 1] = " ".join(fields) + "\n"
        return lines
    return edit_lines(file_name, edit)


def truncate_last_row(folder: Path) -> None:
    path = folder / "outputs.hex"
    data = path.read_bytes()
    path.write_bytes(data[:-12])  # the last row ends inside its second field


# (corruption of the 'step_1hz' case: 620 cycles, columns x | y state saturations)
#: (file, line, column, new field, the problem named after "FILE: line N (cycle N - 2): ")
FIELD_CORRUPTIONS = [
    ("outputs.hex", 5, 2, "0 0", r"4 fields, expected 3 \(y state saturations\); regenerate"),
    ("outputs.hex", 7, 0, "00000", r"column 'y': field '00000' has 5 hex digits, expected 4 \(int16\); regenerate"),
    ("inputs.hex", 9, 0, "00G0", r"column 'x': field '00G0' is not hexadecimal"),
    ("outputs.hex", 4, 1, "00800000",
     r"column 'state': value 8388608 \(0x00800000\) is outside the declared range -8388608\.\.8388607"),
    ("inputs.hex", 3, 0, "00\u00e9", r"byte 0xC3 is not ASCII"),
]
CORRUPTIONS = {
    "hash mismatch": (replace_field("inputs.hex", 30, 0, "4001"),
                      r"inputs\.hex: SHA-256 [0-9a-f]{64} differs from the manifest's; the "
                      r"file was changed after generation; regenerate"),
    "truncated row": (truncate_last_row,
                      r"outputs\.hex: line 621 \(cycle 619\): truncated row: 2 fields, "
                      r"expected 3 \(y state saturations\), and no line end"),
    "missing rows": (edit_lines("outputs.hex", lambda lines: lines[:-5]),
                     r"outputs\.hex: 615 rows, the manifest says 620 cycles \(file "
                     r"truncated or extended\); regenerate"),
    "CR LF": (edit_lines("inputs.hex", lambda ls: [l.replace("\n", "\r\n") for l in ls]),
              r"inputs\.hex: line 2 \(cycle 0\): Windows line end \(CR LF\)"),
    "header": (edit_lines("outputs.hex", lambda ls: ["# y s saturations\n"] + ls[1:]),
               r"outputs\.hex: line 1 \(header\): header '# y s saturations', expected "
               r"'# y state saturations'"),
    "unknown schema version": (edit_manifest(lambda m: m.update(schema_version=2)),
                               r"manifest\.json: schema version 2 is not supported \(this "
                               r"tool reads version 1\); regenerate"),
    "missing data file": (lambda f: (f / "outputs.hex").unlink(),
                          r"outputs\.hex: missing \(listed in manifest\.json\); regenerate"),
    "missing manifest": (lambda f: (f / "manifest.json").unlink(),
                         r"manifest\.json: missing; not a vector case folder"),
    "manifest not JSON": (lambda f: (f / "manifest.json").write_text("{\n  oops"),
                          r"manifest\.json: line 2: not valid JSON"),
    "missing key": (edit_manifest(lambda m: m.pop("cycles")),
                    r"manifest\.json: key 'cycles': missing; regenerate"),
    "wrong type": (edit_manifest(lambda m: m["outputs"]["columns"][0].update(word_length="16")),
                   r"key 'outputs\.columns\[0\]\.word_length': expected a JSON integer, "
                   r"found '16'"),
    "int64 as number": (edit_manifest(lambda m: m.update(seed=1)),
                        r"key 'seed': expected a JSON string, found 1"),
    "parameter out of range": (edit_manifest(lambda m: m["parameters"]["values"]
                                             .update(alpha="40000")),
                               r"key 'parameters\.values\.alpha': value 40000 is "
                               r"outside the declared range 0\.\.32767"),
    "bad column": (edit_manifest(lambda m: m["inputs"]["columns"][0].update(word_length=65)),
                   r"key 'inputs\.columns\[0\]': column 'x': word length 65 is outside "
                   r"1\.\.64 bits"),
    "path in file name": (edit_manifest(lambda m: m["inputs"].update(file="../x.hex")),
                          r"key 'inputs\.file': '\.\./x\.hex' is not a plain file name"),
}


def assert_refused(folder: Path, message: str) -> None:
    """Reading ``folder`` fails with a message matching ``message`` that names the folder."""
    with pytest.raises(VectorFormatError, match=message) as raised:
        read_case(folder)
    assert str(folder) in str(raised.value)


@pytest.mark.parametrize("kind", sorted(CORRUPTIONS))
def test_corruption_is_refused(kind: str, case_copy: Callable[[str], Path]) -> None:
    folder = case_copy("step_1hz")
    corrupt, message = CORRUPTIONS[kind]
    corrupt(folder)
    assert_refused(folder, message)


@pytest.mark.parametrize(("file_name", "line_no", "column", "field", "problem"), FIELD_CORRUPTIONS)
def test_a_bad_field_is_refused_naming_its_line_and_cycle(file_name: str, line_no: int, column: int, field: str,
                                                           problem: str, case_copy: Callable[[str], Path]) -> None:
    folder = case_copy("step_1hz")
    replace_field(file_name, line_no, column, field)(folder)
    assert_refused(folder, re.escape(f"{file_name}: line {line_no} (cycle {line_no - 2}): ") + problem)


def test_find_cases(iir_vectors: list[Path], tmp_path: Path) -> None:
    parent = iir_vectors[0].parent
    assert find_cases([parent]) == sorted(iir_vectors)
    assert find_cases([iir_vectors[2], iir_vectors[0]]) == [iir_vectors[2], iir_vectors[0]]
    with pytest.raises(VectorFormatError, match="no vector case here"):
        find_cases([tmp_path])
    with pytest.raises(VectorFormatError, match="no such folder"):
        find_cases([tmp_path / "absent"])
