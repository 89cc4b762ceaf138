"""Vector case folders: column specification, hex rows, manifest; atomic write, validated read.

A case folder (docs/vectors.md, schema version 1) holds ``manifest.json`` and two data
files, ``inputs.hex`` and ``outputs.hex``: a header line ``# name name ...`` and then one
row per control cycle, one fixed-width two's-complement hex field per column, width
``ceil(word_length / 4)`` digits, separated by one space, LF line ends. Row k (line
k + 2) is cycle k; the output row holds what the implementation returns for cycle k's
inputs (outputs and internal states).

Every read problem raises :class:`VectorFormatError` naming the file, line (cycle) and
column, what was expected and what to do.
"""
from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from can_io.files import OutputError, staged_folder
from firmware_ref.fixed.qformats import word_range
from firmware_ref.period import TS_US

SCHEMA = "ladder-vectors"
SCHEMA_VERSION = 1
MANIFEST_NAME = "manifest.json"
INPUTS_NAME = "inputs.hex"
OUTPUTS_NAME = "outputs.hex"
REGENERATE = ("regenerate the case with 'ladder vectors generate' "
              "or restore the folder from version control")

_COLUMN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_CASE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_DECIMAL = re.compile(r"-?[0-9]+")
_HEX_DIGITS = frozenset("0123456789abcdefABCDEF")


class VectorFormatError(ValueError):
    """A vector case that cannot be read or written; the message says which file, line
    (cycle) and column, what was expected, and what to do. The ``ladder`` command prints
    ``user_message`` and exits with ``exit_code`` 2."""

    exit_code = 2

    @property
    def user_message(self) -> str:
        return str(self)


class RowError(ValueError):
    """A hex row that does not match its columns; ``column`` names the bad field's
    column (None: the whole row). Callers add the file or protocol position."""

    def __init__(self, problem: str, column: str | None = None) -> None:
        super().__init__(f"column '{column}': {problem}" if column else problem)
        self.column = column


@dataclass(frozen=True)
class Column:
    """One integer signal of a row: a raw two's-complement word of ``word_length`` bits
    (1..64, signed or unsigned), physical value ``raw * 2**-fraction_length`` (Q format).

    ``minimum`` and ``maximum`` are the declared raw range (default: the whole word); a
    file value outside it is refused. ``description`` says what the signal is and its unit.
    """

    name: str
    word_length: int
    fraction_length: int = 0
    signed: bool = True
    minimum: int | None = None
    maximum: int | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _COLUMN_NAME.fullmatch(self.name):
            raise ValueError(f"column name {self.name!r} is not an identifier "
                             "(letters, digits, underscore; not starting with a digit)")
        if (not isinstance(self.word_length, int) or isinstance(self.word_length, bool)
                or not 1 <= self.word_length <= 64):
            raise ValueError(f"column '{self.name}': word length {self.word_length!r} "
                             "is outside 1..64 bits")
        if not isinstance(self.fraction_length, int) or isinstance(self.fraction_length, bool):
            raise ValueError(f"column '{self.name}': fraction length "
                             f"{self.fraction_length!r} is not an integer")
        low, high = self.word_range
        minimum = low if self.minimum is None else self.minimum
        maximum = high if self.maximum is None else self.maximum
        if not low <= minimum <= maximum <= high:
            raise ValueError(f"column '{self.name}': range {minimum}..{maximum} is empty or "
                             f"outside the {self.type_name} word ({low}..{high})")
        object.__setattr__(self, "minimum", minimum)
        object.__setattr__(self, "maximum", maximum)

    @property
    def word_range(self) -> tuple[int, int]:
        """Smallest and largest value of the word (not the declared range)."""
        return word_range(self.signed, self.word_length)

    @property
    def width(self) -> int:
        """Hex digits of a field: ceil(word_length / 4)."""
        return (self.word_length + 3) // 4

    @property
    def type_name(self) -> str:
        """``int16``, ``uint32``, ``int24`` ...: signedness and word length."""
        return f"{'' if self.signed else 'u'}int{self.word_length}"

    def to_hex(self, value: int) -> str:
        """``value`` as a field: two's complement, ``width`` upper-case hex digits."""
        return f"{value & ((1 << self.word_length) - 1):0{self.width}X}"

    def from_hex(self, field: str) -> int:
        """The value of one field; raises :class:`RowError` if it is not exactly
        ``width`` hex digits or does not fit the word."""
        if not _HEX_DIGITS.issuperset(field):
            raise RowError(f"field '{field}' is not hexadecimal (digits 0-9, A-F only)",
                           self.name)
        if len(field) != self.width:
            raise RowError(f"field '{field}' has {len(field)} hex digits, expected "
                           f"{self.width} ({self.type_name})", self.name)
        raw = int(field, 16)
        if raw >> self.word_length:
            raise RowError(f"field '{field}' does not fit the {self.type_name} word",
                           self.name)
        if self.signed and raw >> (self.word_length - 1):
            return raw - (1 << self.word_length)
        return raw

    def range_problem(self, value: int) -> str | None:
        """Why ``value`` is outside the declared range, or None when it is inside."""
        if self.minimum <= value <= self.maximum:  # type: ignore[operator]
            return None
        hex_text = f" (0x{self.to_hex(value)})" if self.fits(value) else ""
        return (f"value {value}{hex_text} is outside the declared range "
                f"{self.minimum}..{self.maximum}")

    def fits(self, value: int) -> bool:
        """True when ``value`` is representable in the word."""
        low, high = self.word_range
        return low <= value <= high


@dataclass(frozen=True)
class CycleSpec:
    """What a cycle under test exchanges: parameters given at reset, inputs and outputs
    (outputs include the internal states to compare) per cycle of ``ts_us`` microseconds,
    and the rounding rules in words."""

    inputs: tuple[Column, ...]
    outputs: tuple[Column, ...]
    parameters: tuple[Column, ...] = ()
    ts_us: int = TS_US
    rounding: str = ""

    def __post_init__(self) -> None:
        for group in ("inputs", "outputs", "parameters"):
            names = [column.name for column in getattr(self, group)]
            duplicates = sorted({name for name in names if names.count(name) > 1})
            if duplicates:
                raise ValueError(f"{group}: column names {duplicates} appear more than once")
        if not self.inputs or not self.outputs:
            raise ValueError("a cycle needs at least one input and one output column")
        if not isinstance(self.ts_us, int) or self.ts_us <= 0:
            raise ValueError(f"cycle time {self.ts_us!r} us is not a positive integer")


@dataclass(frozen=True)
class Case:
    """One vector case before it has expected outputs: name (folder name), description,
    parameter values (raw integers) and the input rows, one per cycle."""

    name: str
    description: str
    params: Mapping[str, int]
    inputs: Sequence[tuple[int, ...]]


@dataclass(frozen=True)
class Provenance:
    """Who produced a case's expected outputs: generator name and version, and the seed
    its input streams were drawn from."""

    generator: str
    version: str
    seed: int


@dataclass(frozen=True)
class VectorCase:
    """A case folder as read and validated: spec, case (params, inputs), expected output
    rows and provenance."""

    path: Path
    spec: CycleSpec
    case: Case
    outputs: tuple[tuple[int, ...], ...]
    provenance: Provenance


def format_row(columns: Sequence[Column], values: Sequence[int]) -> str:
    """One row of fields, no line end."""
    return " ".join(column.to_hex(value) for column, value in zip(columns, values))


def parse_row(columns: Sequence[Column], text: str) -> tuple[int, ...]:
    """The values of one row (fields separated by spaces or tabs); raises
    :class:`RowError` on a wrong field count or a bad field. Ranges are not checked."""
    fields = text.split()
    if len(fields) != len(columns):
        raise RowError(f"{len(fields)} fields, expected {len(columns)} "
                       f"({' '.join(column.name for column in columns)})")
    return tuple(column.from_hex(field) for column, field in zip(columns, fields))


def range_error(columns: Sequence[Column], values: Sequence[int]) -> RowError | None:
    """The first value outside its column's declared range, as a RowError, or None."""
    for column, value in zip(columns, values):
        problem = column.range_problem(value)
        if problem:
            return RowError(problem, column.name)
    return None


# --- writing ---------------------------------------------------------------------

def write_case(out_dir: Path, spec: CycleSpec, case: Case,
               outputs: Sequence[Sequence[int]], provenance: Provenance) -> Path:
    """Writes the folder ``out_dir/case.name`` atomically (temporary folder, then
    rename; a previous version of the case is replaced) and returns its path.

    Everything is checked before a byte is written: case name, parameters, every input
    and output value against its column. The bytes depend only on the arguments.
    """
    folder = Path(out_dir) / case.name
    inputs_text, outputs_text, manifest_text = _render(spec, case, outputs, provenance)
    if folder.exists() and not (folder / MANIFEST_NAME).is_file():
        raise VectorFormatError(f"{folder}: exists and is not a vector case (no "
                                f"{MANIFEST_NAME}); remove it or choose another output folder")
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise VectorFormatError(f"{folder.parent}: cannot be created ({error.strerror}); "
                                "choose another output folder") from None
    try:
        with staged_folder(folder) as staging:
            (staging / INPUTS_NAME).write_bytes(inputs_text)
            (staging / OUTPUTS_NAME).write_bytes(outputs_text)
            (staging / MANIFEST_NAME).write_bytes(manifest_text)
    except (OSError, OutputError) as error:
        reason = error.strerror if isinstance(error, OSError) else error.reason
        raise VectorFormatError(f"{folder}: cannot be written ({reason}); check the "
                                "output folder and the free space") from None
    return folder


def _render(spec: CycleSpec, case: Case, outputs: Sequence[Sequence[int]],
            provenance: Provenance) -> tuple[bytes, bytes, bytes]:
    """The three files' bytes, after checking every value."""
    where = f"case '{case.name}'"
    if not isinstance(case.name, str) or not _CASE_NAME.fullmatch(case.name):
        raise VectorFormatError(f"{where}: the name must be letters, digits, '_', '.' or "
                                "'-', not starting with '.', '_' or '-' (it names the folder)")
    if not isinstance(case.description, str):
        raise VectorFormatError(f"{where}: the description {case.description!r} is not text")
    _check_params(spec.parameters, case.params, where)
    if len(outputs) != len(case.inputs):
        raise VectorFormatError(f"{where}: {len(outputs)} output rows for "
                                f"{len(case.inputs)} input rows; one output row per cycle")
    inputs_text = _render_rows(spec.inputs, case.inputs, f"{where}, inputs")
    outputs_text = _render_rows(spec.outputs, outputs, f"{where}, outputs")
    manifest = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "case": case.name,
        "description": case.description,
        "ts_us": spec.ts_us,
        "generator": {"name": provenance.generator, "version": provenance.version},
        "seed": str(provenance.seed),
        "rounding": spec.rounding,
        "cycles": len(case.inputs),
        "parameters": {
            "columns": [_column_json(column) for column in spec.parameters],
            "values": {column.name: str(case.params[column.name])
                       for column in spec.parameters},
        },
        "inputs": _file_json(INPUTS_NAME, inputs_text, spec.inputs),
        "outputs": _file_json(OUTPUTS_NAME, outputs_text, spec.outputs),
    }
    manifest_text = (json.dumps(manifest, indent=2, ensure_ascii=True) + "\n").encode("ascii")
    return inputs_text, outputs_text, manifest_text


def _check_params(columns: Sequence[Column], params: Mapping[str, int], where: str) -> None:
    names = [column.name for column in columns]
    if sorted(params) != sorted(names):
        raise VectorFormatError(f"{where}: parameters {sorted(params)} do not match the "
                                f"declared ones {sorted(names)}")
    for column in columns:
        value = params[column.name]
        if not isinstance(value, int) or isinstance(value, bool):
            raise VectorFormatError(f"{where}, parameter '{column.name}': {value!r} is not "
                                    "an integer")
        problem = column.range_problem(value)
        if problem:
            raise VectorFormatError(f"{where}, parameter '{column.name}': {problem}")


def _render_rows(columns: Sequence[Column], rows: Sequence[Sequence[int]], where: str) -> bytes:
    lines = ["# " + " ".join(column.name for column in columns)]
    for cycle, row in enumerate(rows):
        if len(row) != len(columns):
            raise VectorFormatError(f"{where}, cycle {cycle}: {len(row)} values, expected "
                                    f"{len(columns)} ({' '.join(c.name for c in columns)})")
        for column, value in zip(columns, row):
            if not isinstance(value, int) or isinstance(value, bool):
                raise VectorFormatError(f"{where}, cycle {cycle}, column '{column.name}': "
                                        f"{value!r} is not an integer")
        error = range_error(columns, row)
        if error:
            raise VectorFormatError(f"{where}, cycle {cycle}, {error}; widen the "
                                    "column's declared range or fix the implementation")
        lines.append(format_row(columns, row))
    return ("\n".join(lines) + "\n").encode("ascii")


def _column_json(column: Column) -> dict[str, Any]:
    return {
        "name": column.name,
        "signed": column.signed,
        "word_length": column.word_length,
        "fraction_length": column.fraction_length,
        "range": [str(column.minimum), str(column.maximum)],
        "description": column.description,
    }


def _file_json(name: str, data: bytes, columns: Sequence[Column]) -> dict[str, Any]:
    return {"file": name, "sha256": hashlib.sha256(data).hexdigest(),
            "columns": [_column_json(column) for column in columns]}


# --- reading ---------------------------------------------------------------------

def find_cases(paths: Sequence[Path]) -> list[Path]:
    """Case folders named by ``paths``: a folder with a manifest is a case, any other
    folder stands for its sub-folders that are cases (sorted by name)."""
    found: list[Path] = []
    for path in map(Path, paths):
        if (path / MANIFEST_NAME).is_file():
            found.append(path)
            continue
        if not path.is_dir():
            raise VectorFormatError(f"{path}: no such folder; give a case folder (with "
                                    f"{MANIFEST_NAME}) or a folder of case folders")
        try:
            cases = sorted(child for child in path.iterdir()
                           if (child / MANIFEST_NAME).is_file())
        except OSError as error:
            raise VectorFormatError(f"{path}: cannot be listed ({error.strerror})") from None
        if not cases:
            raise VectorFormatError(f"{path}: no vector case here ({MANIFEST_NAME} neither "
                                    "in it nor in its sub-folders); generate the vectors first")
        found.extend(cases)
    return found


def read_case(folder: Path) -> VectorCase:
    """Reads and validates one case folder (manifest, both data files, their hashes)."""
    folder = Path(folder)
    manifest = _Manifest.load(folder / MANIFEST_NAME)
    manifest.check_schema()
    try:
        spec = CycleSpec(inputs=manifest.columns("inputs.columns"),
                         outputs=manifest.columns("outputs.columns"),
                         parameters=manifest.columns("parameters.columns"),
                         ts_us=manifest.integer("ts_us", low=1),
                         rounding=manifest.text("rounding"))
    except VectorFormatError:
        raise
    except ValueError as error:  # duplicate or missing columns
        raise manifest.error("columns", str(error)) from None
    name = manifest.text("case")
    if not _CASE_NAME.fullmatch(name):
        raise manifest.error("case", f"case name {name!r} is not a valid folder name")
    cycles = manifest.integer("cycles", low=0)
    params = {column.name: manifest.decimal(f"parameters.values.{column.name}")
              for column in spec.parameters}
    extra = sorted(set(manifest.get("parameters.values", dict)) - set(params))
    if extra:
        raise manifest.error("parameters.values", f"values for undeclared parameters {extra}")
    for column in spec.parameters:
        problem = column.range_problem(params[column.name])
        if problem:
            raise manifest.error(f"parameters.values.{column.name}", problem)
    inputs = _read_rows(folder, manifest, "inputs", spec.inputs, cycles)
    outputs = _read_rows(folder, manifest, "outputs", spec.outputs, cycles)
    provenance = Provenance(generator=manifest.text("generator.name"),
                            version=manifest.text("generator.version"),
                            seed=manifest.decimal("seed"))
    case = Case(name=name, description=manifest.text("description"), params=params,
                inputs=inputs)
    return VectorCase(path=folder, spec=spec, case=case, outputs=outputs,
                      provenance=provenance)


def _read_rows(folder: Path, manifest: _Manifest, group: str, columns: tuple[Column, ...],
               cycles: int) -> tuple[tuple[int, ...], ...]:
    file_name = manifest.text(f"{group}.file")
    if Path(file_name).name != file_name or file_name in ("", ".", ".."):
        raise manifest.error(f"{group}.file", f"{file_name!r} is not a plain file name")
    path = folder / file_name
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise VectorFormatError(f"{path}: missing (listed in {MANIFEST_NAME}); "
                                f"{REGENERATE}") from None
    except OSError as error:
        raise VectorFormatError(f"{path}: cannot be read ({error.strerror})") from None

    def fail(line_no: int, problem: str) -> VectorFormatError:
        cycle = f" (cycle {line_no - 2})" if line_no >= 2 else " (header)"
        return VectorFormatError(f"{path}: line {line_no}{cycle}: {problem}; {REGENERATE}")

    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as error:
        raise fail(data[:error.start].count(b"\n") + 1,
                   f"byte 0x{data[error.start]:02X} is not ASCII") from None
    lines = text.split("\n")
    complete = lines[-1] == ""  # the file ends with a line end
    if complete:
        lines.pop()
    if not lines:
        raise fail(1, "empty file, expected the header line")
    header = "# " + " ".join(column.name for column in columns)
    if lines[0].rstrip("\r") != header:
        raise fail(1, f"header {lines[0]!r}, expected {header!r} (the manifest's columns)")
    rows = []
    for line_no, line in enumerate(lines[1:], start=2):
        if line.endswith("\r"):
            raise fail(line_no, "Windows line end (CR LF); the files use LF only (check "
                                "git's core.autocrlf)")
        truncated = line_no == len(lines) and not complete
        try:
            values = parse_row(columns, line)
        except RowError as error:
            if truncated and error.column is None:
                raise fail(line_no, f"truncated row: {error}, and no line end at the "
                                    "end of the file") from None
            raise fail(line_no, str(error)) from None
        if truncated:
            raise fail(line_no, "truncated row: no line end at the end of the file")
        error = range_error(columns, values)
        if error:
            raise fail(line_no, str(error))
        rows.append(values)
    if len(rows) != cycles:
        raise VectorFormatError(f"{path}: {len(rows)} rows, the manifest says {cycles} "
                                f"cycles (file truncated or extended); {REGENERATE}")
    digest = hashlib.sha256(data).hexdigest()
    if digest != manifest.text(f"{group}.sha256").lower():
        raise VectorFormatError(f"{path}: SHA-256 {digest} differs from the manifest's; "
                                f"the file was changed after generation; {REGENERATE}")
    return tuple(rows)


class _Manifest:
    """Typed access to manifest keys, with errors naming the file and the dotted key."""

    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        self.path = path
        self.data = data

    @classmethod
    def load(cls, path: Path) -> _Manifest:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise VectorFormatError(f"{path}: missing; not a vector case folder (give the "
                                    "folder that holds manifest.json)") from None
        except (OSError, UnicodeDecodeError) as error:
            raise VectorFormatError(f"{path}: cannot be read ({error}); {REGENERATE}") from None
        except json.JSONDecodeError as error:
            raise VectorFormatError(f"{path}: line {error.lineno}: not valid JSON "
                                    f"({error.msg}); {REGENERATE}") from None
        if not isinstance(data, dict):
            raise VectorFormatError(f"{path}: expected a JSON object; {REGENERATE}")
        return cls(path, data)

    def error(self, key: str, problem: str) -> VectorFormatError:
        return VectorFormatError(f"{self.path}: key '{key}': {problem}; {REGENERATE}")

    def check_schema(self) -> None:
        schema = self.data.get("schema")
        if schema != SCHEMA:
            raise self.error("schema", f"{schema!r} is not {SCHEMA!r}: not a vector manifest")
        version = self.data.get("schema_version")
        if version != SCHEMA_VERSION:
            raise VectorFormatError(
                f"{self.path}: schema version {version!r} is not supported (this tool reads "
                f"version {SCHEMA_VERSION}); regenerate the vectors with this tool or use "
                "the tool version that wrote them")

    def get(self, key: str, kind: type, source: dict[str, Any] | None = None,
            where: str = "") -> Any:
        """The value at dotted ``key`` (in ``source``, itself at ``where``), of ``kind``."""
        full_key = f"{where}.{key}" if where else key
        value: Any = self.data if source is None else source
        for part in key.split("."):
            if not isinstance(value, dict) or part not in value:
                raise self.error(full_key, "missing")
            value = value[part]
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise self.error(full_key, f"expected a JSON {_JSON_TYPES[kind]}, found {value!r}")
        return value

    def text(self, key: str) -> str:
        return self.get(key, str)

    def integer(self, key: str, low: int) -> int:
        value = self.get(key, int)
        if value < low:
            raise self.error(key, f"{value} is below {low}")
        return value

    def decimal(self, key: str) -> int:
        return self._decimal(self.get(key, str), key)

    def _decimal(self, value: Any, key: str) -> int:
        """An integer written as a decimal string (int64 values do not survive JSON
        numbers in every reader)."""
        if not isinstance(value, str) or not _DECIMAL.fullmatch(value):
            raise self.error(key, f"{value!r} is not a decimal integer string")
        return int(value)

    def columns(self, key: str) -> tuple[Column, ...]:
        columns = []
        for index, entry in enumerate(self.get(key, list)):
            where = f"{key}[{index}]"
            if not isinstance(entry, dict):
                raise self.error(where, "expected a JSON object")
            bounds = self.get("range", list, entry, where)
            if len(bounds) != 2:
                raise self.error(f"{where}.range", "expected [minimum, maximum]")
            minimum, maximum = (self._decimal(bound, f"{where}.range[{i}]")
                                for i, bound in enumerate(bounds))
            try:
                columns.append(Column(
                    name=self.get("name", str, entry, where),
                    word_length=self.get("word_length", int, entry, where),
                    fraction_length=self.get("fraction_length", int, entry, where),
                    signed=self.get("signed", bool, entry, where),
                    minimum=minimum, maximum=maximum,
                    description=self.get("description", str, entry, where)))
            except VectorFormatError:
                raise
            except ValueError as error:
                raise self.error(where, str(error)) from None
        return tuple(columns)


_JSON_TYPES = {str: "string", int: "integer", bool: "boolean", list: "array", dict: "object"}
