"""A case folder's ``manifest.json`` (docs/vectors.md, schema version 1): written from a
spec, a case and its data files (:func:`manifest_bytes`), read back with typed access
whose errors name the file and the dotted key (:class:`Manifest`).

Integers that may not survive JSON numbers (raw int64 values, the seed) are decimal
strings; the data files are named and their SHA-256 recorded.
"""
from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tools.vectors.spec import Case, Column, CycleSpec, Provenance, VectorFormatError

SCHEMA = "ladder-vectors"
SCHEMA_VERSION = 1
MANIFEST_NAME = "manifest.json"
REGENERATE = ("regenerate the case with 'ladder vectors generate' "
              "or restore the folder from version control")

_DECIMAL = re.compile(r"-?[0-9]+")


def manifest_bytes(spec: CycleSpec, case: Case, provenance: Provenance,
                   inputs: tuple[str, bytes], outputs: tuple[str, bytes]) -> bytes:
    """The manifest of ``case`` (values already checked): ``inputs`` and ``outputs`` are
    the data files as (file name, bytes). ASCII, indented JSON, LF line ends."""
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
        "inputs": _file_json(*inputs, spec.inputs),
        "outputs": _file_json(*outputs, spec.outputs),
    }
    return (json.dumps(manifest, indent=2, ensure_ascii=True) + "\n").encode("ascii")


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


class Manifest:
    """Typed access to manifest keys, with errors naming the file and the dotted key."""

    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        self.path = path
        self.data = data

    @classmethod
    def load(cls, path: Path) -> Manifest:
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

    def cycle_spec(self) -> CycleSpec:
        """The spec the manifest declares (columns, cycle time, rounding rules)."""
        try:
            return CycleSpec(inputs=self.columns("inputs.columns"),
                             outputs=self.columns("outputs.columns"),
                             parameters=self.columns("parameters.columns"),
                             ts_us=self.integer("ts_us", low=1),
                             rounding=self.text("rounding"))
        except VectorFormatError:
            raise
        except ValueError as error:  # duplicate or missing columns
            raise self.error("columns", str(error)) from None

    def parameter_values(self, spec: CycleSpec) -> dict[str, int]:
        """The case's parameter values: one per declared parameter, each in its range."""
        params = {column.name: self.decimal(f"parameters.values.{column.name}")
                  for column in spec.parameters}
        extra = sorted(set(self.get("parameters.values", dict)) - set(params))
        if extra:
            raise self.error("parameters.values", f"values for undeclared parameters {extra}")
        for column in spec.parameters:
            problem = column.range_problem(params[column.name])
            if problem:
                raise self.error(f"parameters.values.{column.name}", problem)
        return params

    def provenance(self) -> Provenance:
        """Generator name and version, and the seed."""
        return Provenance(generator=self.text("generator.name"),
                          version=self.text("generator.version"),
                          seed=self.decimal("seed"))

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
