"""Schema-checked TOML loading shared by the plant parameters and the scenario files.

A schema is a mapping of dotted key -> :class:`Field`. :func:`load_toml` refuses
a file that cannot be read or is not UTF-8 text, syntax errors (with their line),
unknown keys, wrong types (a bool is not an int; an int is accepted for a float),
values out of range or not among the choices, and missing required keys, with a :class:`ConfigError` naming file, key and what is allowed:

    ladder.toml: beam.ei_base_Nm2 = -3 is out of range (must be > 0)

The result is a flat dict with one entry per schema key (defaults filled in).
"""
from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

Schema = Mapping[str, "Field"]


class ConfigError(ValueError):
    """A configuration mistake: the message names the file, the key and what is allowed."""

    @property
    def user_message(self) -> str:
        return str(self)


@dataclass(frozen=True)
class Field:
    """One configuration key.

    ``type`` is bool, int, float, str or list. For a list, ``item`` describes the items:
    a Field for scalar items or a schema (mapping) for an array of tables, and
    ``min``/``max`` bound the number of items. For numbers, ``min``/``max`` bound the
    value (inclusive; ``exclusive_min`` makes the lower bound strict).
    """

    type: type
    min: float | None = None
    max: float | None = None
    default: Any = None
    required: bool = False
    choices: tuple[Any, ...] | None = None
    exclusive_min: bool = False
    item: "Field | Schema | None" = None

    def describe(self) -> str:
        """The allowed values in words, e.g. 'must be > 0' or 'must be in [12, 53.2]'."""
        if self.choices is not None:
            return "must be one of " + ", ".join(repr(c) for c in self.choices)
        if self.type is list:
            low, high = self.min, self.max
            if low is not None and high is not None:
                return f"must have {_fmt(low)} to {_fmt(high)} items"
            if low is not None:
                return f"must have at least {_fmt(low)} items"
            return f"must have at most {_fmt(high)} items" if high is not None else "must be a list"
        if self.min is not None and self.max is not None:
            bracket = "(" if self.exclusive_min else "["
            return f"must be in {bracket}{_fmt(self.min)}, {_fmt(self.max)}]"
        if self.min is not None:
            return f"must be {'>' if self.exclusive_min else '>='} {_fmt(self.min)}"
        if self.max is not None:
            return f"must be <= {_fmt(self.max)}"
        return f"must be of type {self.type.__name__}"


def _fmt(number: float) -> str:
    return str(number) if isinstance(number, int) else f"{number:g}"


def file_problem(path: Path) -> str | None:
    """Why ``path`` cannot be read as a file, in words ('no such file', 'is a folder,
    not a file'), or None when it is a file."""
    if path.is_file():
        return None
    if path.is_dir():
        return "is a folder, not a file; give the path of a file"
    return "no such file; check the path"


def load_toml(path: str | Path, schema: Schema) -> dict[str, Any]:
    """Read a TOML file (UTF-8) and check it against ``schema``; return {dotted key: value}."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{source}: cannot read the file ({error.strerror or error}); check the path") from None
    except UnicodeDecodeError as error:
        line = error.object[:error.start].count(b"\n") + 1
        raise ConfigError(f"{source}, line {line}: not UTF-8 text (byte 0x{error.object[error.start]:02x}); "
                          "save the file as UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: TOML syntax error: {error}") from None
    return validate(flatten(data, schema), schema, source)


def flatten(data: Mapping[str, Any], schema: Schema, prefix: str = "") -> dict[str, Any]:
    """Nested tables -> {dotted key: value}; tables that are schema keys stay values."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and dotted not in schema:
            flat.update(flatten(value, schema, dotted + "."))
        else:
            flat[dotted] = value
    return flat


def validate(
    flat: Mapping[str, Any], schema: Schema, source: str, *, partial: bool = False, key_prefix: str = ""
) -> dict[str, Any]:
    """Check {dotted key: value} against ``schema``.

    With ``partial`` (overrides), missing keys are neither required nor filled in.
    ``key_prefix`` is prepended to keys in messages (items of an array of tables).
    """
    result: dict[str, Any] = {}
    for key, value in flat.items():
        if key not in schema:
            raise ConfigError(_unknown_key_message(source, key, schema, key_prefix))
        result[key] = _check(source, key_prefix + key, value, schema[key])
    if partial:
        return result
    for key, field in schema.items():
        if key not in result:
            if field.required:
                raise ConfigError(f"{source}: missing required key {key_prefix}{key} ({field.describe()})")
            result[key] = field.default
    return result


def prefixed(prefix: str, schema: Schema) -> dict[str, Field]:
    """The same schema with every key under the table ``prefix`` (to combine sections)."""
    return {f"{prefix}.{key}": field for key, field in schema.items()}


def _unknown_key_message(source: str, key: str, schema: Schema, key_prefix: str) -> str:
    if any(known.startswith(key + ".") for known in schema):
        return f"{source}: {key_prefix}{key} must be a table of keys, not a value"
    table = key.rpartition(".")[0]
    siblings = [k for k in schema if k.rpartition(".")[0] == table]
    if not siblings:
        tables = sorted({k.partition(".")[0] for k in schema})
        return f"{source}: unknown key {key_prefix}{key} (known top-level names: {', '.join(tables)})"
    hint = difflib.get_close_matches(key, siblings, n=1)
    suggestion = f"; did you mean {key_prefix}{hint[0]}?" if hint else ""
    known = ", ".join(s.rpartition(".")[2] for s in siblings)
    where = f"under [{table}]" if table else "at top level"
    return f"{source}: unknown key {key_prefix}{key} (known keys {where}: {known}){suggestion}"


def _check(source: str, key: str, value: Any, field: Field) -> Any:
    expected = field.type
    type_ok = (
        isinstance(value, expected) and not (expected is int and isinstance(value, bool))
        if expected is not float
        else isinstance(value, (int, float)) and not isinstance(value, bool)
    )
    if not type_ok:
        raise ConfigError(
            f"{source}: {key} = {value!r} has the wrong type (expected {expected.__name__}, "
            f"got {type(value).__name__})"
        )
    if expected is float and not math.isfinite(value):
        raise ConfigError(f"{source}: {key} = {value!r} is not a finite number")
    if field.choices is not None and value not in field.choices:
        raise ConfigError(f"{source}: {key} = {value!r} is not allowed ({field.describe()})")
    measure = len(value) if expected is list else value if expected in (int, float) else None
    if measure is not None and not _in_range(measure, field):
        raise ConfigError(f"{source}: {key} = {value!r} is out of range ({field.describe()})")
    if expected is float:
        value = float(value)
    if expected is list and field.item is not None:
        value = [_check_item(source, f"{key}[{index}]", item, field.item) for index, item in enumerate(value)]
    return value


def _check_item(source: str, key: str, item: Any, spec: "Field | Schema") -> Any:
    if isinstance(spec, Field):
        return _check(source, key, item, spec)
    if not isinstance(item, dict):
        raise ConfigError(f"{source}: {key} must be a table (keys: {', '.join(spec)})")
    return validate(flatten(item, spec), spec, source, key_prefix=key + ".")


def _in_range(measure: float, field: Field) -> bool:
    if field.min is not None and (measure <= field.min if field.exclusive_min else measure < field.min):
        return False
    return field.max is None or measure <= field.max
