"""Vector case folders: atomic write, validated read (docs/vectors.md, schema version 1).

A case folder holds ``manifest.json`` (manifest.py) and two data files, ``inputs.hex``
and ``outputs.hex`` (or, compressed, ``inputs.hex.gz`` and ``outputs.hex.gz``): a header
line ``# name name ...`` and then one row per control cycle in the hex row format of
spec.py, LF line ends. Row k (line k + 2) is cycle k; the output row holds what the
implementation returns for cycle k's inputs (outputs and internal states). The manifest's
SHA-256 of a data file is that of its text (after decompression for ``.gz``), so a
compressed and a plain copy of a case have the same manifest but for the file names.

Every read problem raises :class:`VectorFormatError` naming the file, line (cycle) and
column, what was expected and what to do.
"""
from __future__ import annotations

import gzip
import hashlib
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from can_io.files import OutputError, staged_folder
from tools.vectors.manifest import MANIFEST_NAME, REGENERATE, Manifest, manifest_bytes
from tools.vectors.spec import (
    Case, Column, CycleSpec, Provenance, RowError, VectorFormatError, format_row, parse_row, range_error,
)
from tools.vectors.vector_set import indexed_cases, is_set

INPUTS_NAME = "inputs.hex"
OUTPUTS_NAME = "outputs.hex"
#: the suffix of a gzip-compressed data file (RFC 1952; zcat reads it)
GZIP_SUFFIX = ".gz"

_CASE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


@dataclass(frozen=True)
class VectorCase:
    """A case folder as read and validated: spec, case (params, inputs), expected output
    rows and provenance."""

    path: Path
    spec: CycleSpec
    case: Case
    outputs: tuple[tuple[int, ...], ...]
    provenance: Provenance
    compressed: bool = False  # the data files are gzip streams


# --- writing ---------------------------------------------------------------------

def write_case(out_dir: Path, spec: CycleSpec, case: Case,
               outputs: Sequence[Sequence[int]], provenance: Provenance, *,
               compress: bool = False) -> Path:
    """Writes the folder ``out_dir/case.name`` atomically (temporary folder, then
    rename; a previous version of the case is replaced) and returns its path.

    Everything is checked before a byte is written: case name, parameters, every input
    and output value against its column. The bytes depend only on the arguments.
    ``compress``: the data files gzip-compressed (level 9, no name, no time stamp); a
    previous file whose text is unchanged keeps its bytes, so another zlib never shows
    as a change in version control.
    """
    folder = Path(out_dir) / case.name
    if folder.exists() and not (folder / MANIFEST_NAME).is_file():
        raise VectorFormatError(f"{folder}: exists and is not a vector case (no "
                                f"{MANIFEST_NAME}); remove it or choose another output folder")
    suffix = GZIP_SUFFIX if compress else ""
    names = (INPUTS_NAME + suffix, OUTPUTS_NAME + suffix)
    inputs_text, outputs_text, manifest_text = _render(spec, case, outputs, provenance, names)
    inputs_data, outputs_data = (_stored(folder / name, text, compress)
                                 for name, text in zip(names, (inputs_text, outputs_text)))
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise VectorFormatError(f"{folder.parent}: cannot be created ({error.strerror}); "
                                "choose another output folder") from None
    try:
        with staged_folder(folder) as staging:
            (staging / names[0]).write_bytes(inputs_data)
            (staging / names[1]).write_bytes(outputs_data)
            (staging / MANIFEST_NAME).write_bytes(manifest_text)
    except (OSError, OutputError) as error:
        reason = error.strerror if isinstance(error, OSError) else error.reason
        raise VectorFormatError(f"{folder}: cannot be written ({reason}); check the "
                                "output folder and the free space") from None
    return folder


def _stored(path: Path, text: bytes, compress: bool) -> bytes:
    """The bytes of a data file holding ``text``: itself, or its gzip stream (the previous
    file's, when that holds the same text)."""
    if not compress:
        return text
    try:
        previous = path.read_bytes()
        if _decompressed(path, previous) == text:
            return previous
    except (OSError, VectorFormatError):  # no previous file, or not a readable one
        pass
    return gzip.compress(text, compresslevel=9, mtime=0)


def _decompressed(path: Path, data: bytes) -> bytes:
    """The text of a data file's bytes: gunzipped when its name ends in .gz."""
    if path.name.endswith(GZIP_SUFFIX):
        try:
            return gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as error:  # gzip.BadGzipFile is an OSError
            raise VectorFormatError(f"{path}: not a complete gzip stream ({error}); "
                                    f"{REGENERATE}") from None
    return data


def _render(spec: CycleSpec, case: Case, outputs: Sequence[Sequence[int]],
            provenance: Provenance, names: tuple[str, str]) -> tuple[bytes, bytes, bytes]:
    """The data files' text and the manifest's bytes (naming the data files ``names``),
    after checking every value."""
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
    manifest_text = manifest_bytes(spec, case, provenance, (names[0], inputs_text),
                                   (names[1], outputs_text))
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


# --- reading ---------------------------------------------------------------------

def find_cases(paths: Sequence[Path]) -> list[Path]:
    """Case folders named by ``paths``: a folder with a manifest is a case, a vector set
    stands for the cases of its index (checked, vector_set.py), any other folder for its
    sub-folders that are cases (sorted by name)."""
    found: list[Path] = []
    for path in map(Path, paths):
        if (path / MANIFEST_NAME).is_file():
            found.append(path)
            continue
        if is_set(path):
            found.extend(indexed_cases(path))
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
    manifest = Manifest.load(folder / MANIFEST_NAME)
    manifest.check_schema()
    spec = manifest.cycle_spec()
    name = manifest.text("case")
    if not _CASE_NAME.fullmatch(name):
        raise manifest.error("case", f"case name {name!r} is not a valid folder name")
    cycles = manifest.integer("cycles", low=0)
    params = manifest.parameter_values(spec)
    inputs = _read_rows(folder, manifest, "inputs", spec.inputs, cycles)
    outputs = _read_rows(folder, manifest, "outputs", spec.outputs, cycles)
    provenance = manifest.provenance()
    case = Case(name=name, description=manifest.text("description"), params=params,
                inputs=inputs)
    return VectorCase(path=folder, spec=spec, case=case, outputs=outputs,
                      provenance=provenance,
                      compressed=manifest.text("outputs.file").endswith(GZIP_SUFFIX))


def _read_rows(folder: Path, manifest: Manifest, group: str, columns: tuple[Column, ...],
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
    data = _decompressed(path, data)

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
        out_of_range = range_error(columns, values)
        if out_of_range:
            raise fail(line_no, str(out_of_range))
        rows.append(values)
    if len(rows) != cycles:
        raise VectorFormatError(f"{path}: {len(rows)} rows, the manifest says {cycles} "
                                f"cycles (file truncated or extended); {REGENERATE}")
    digest = hashlib.sha256(data).hexdigest()
    if digest != manifest.text(f"{group}.sha256").lower():
        raise VectorFormatError(f"{path}: SHA-256 {digest} differs from the manifest's; "
                                f"the file was changed after generation; {REGENERATE}")
    return tuple(rows)
