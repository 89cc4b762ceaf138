"""What a cycle under test exchanges and how one cycle's values are written: the
columns (raw two's-complement words with a Q format and a declared range), the cycle
spec, a case before its expected outputs, the provenance, and the hex rows of the data
files (docs/vectors.md): one fixed-width upper-case hex field per column, width
``ceil(word_length / 4)`` digits, separated by one space.

The format's two errors live here: :class:`VectorFormatError` (a case that cannot be
read or written; exit 2) and :class:`RowError` (a row that does not match its columns).
"""
from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from firmware_ref.fixed.qformats import word_range
from firmware_ref.period import TS_US

_COLUMN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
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
            duplicates = repeated([column.name for column in getattr(self, group)])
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


def repeated(names: Sequence[str]) -> list[str]:
    """The names that occur more than once in ``names``, sorted."""
    return sorted({name for name in names if names.count(name) > 1})


def format_row(columns: Sequence[Column], values: Sequence[int]) -> str:
    """One row of fields, no line end."""
    return " ".join(column.to_hex(value) for column, value in zip(columns, values))


class _RowLayout:
    """What the fast paths of :func:`parse_row` and :func:`range_error` need of one column
    sequence, computed once: a pattern of the canonical row (fields of exactly their width,
    one space between), the words a field's top digit can overflow, the signed words, the
    declared ranges."""

    def __init__(self, columns: Sequence[Column]) -> None:
        self.columns = columns  # kept alive: the cache is keyed by its id
        self.pattern = re.compile(" ".join(f"([0-9A-Fa-f]{{{column.width}}})" for column in columns))
        self.overflowing = tuple((index, 1 << column.word_length) for index, column in enumerate(columns)
                                 if column.word_length % 4)
        self.signed = tuple((index, 1 << (column.word_length - 1), 1 << column.word_length)
                            for index, column in enumerate(columns) if column.signed)
        self.bounds = tuple((column.minimum, column.maximum) for column in columns)


_LAYOUTS: dict[int, _RowLayout] = {}


def _layout(columns: Sequence[Column]) -> _RowLayout:
    layout = _LAYOUTS.get(id(columns))
    if layout is None or layout.columns is not columns:
        if len(_LAYOUTS) >= 64:  # many specs (the randomized tests): keep the cache small
            _LAYOUTS.clear()
        layout = _LAYOUTS[id(columns)] = _RowLayout(columns)
    return layout


def parse_row(columns: Sequence[Column], text: str) -> tuple[int, ...]:
    """The values of one row (fields separated by spaces or tabs); raises
    :class:`RowError` on a wrong field count or a bad field. Ranges are not checked.
    A canonical row (as written) is parsed in one match; any other goes field by field,
    which names the first bad field."""
    layout = _layout(columns)
    match = layout.pattern.fullmatch(text)
    if match is not None:
        values = [int(field, 16) for field in match.groups()]
        if all(values[index] < limit for index, limit in layout.overflowing):
            for index, half, modulus in layout.signed:
                if values[index] >= half:
                    values[index] -= modulus
            return tuple(values)
    fields = text.split()
    if len(fields) != len(columns):
        raise RowError(f"{len(fields)} fields, expected {len(columns)} "
                       f"({' '.join(column.name for column in columns)})")
    return tuple(column.from_hex(field) for column, field in zip(columns, fields))


def range_error(columns: Sequence[Column], values: Sequence[int]) -> RowError | None:
    """The first value outside its column's declared range, as a RowError, or None."""
    if all(low <= value <= high for (low, high), value in zip(_layout(columns).bounds, values)):
        return None
    for column, value in zip(columns, values):
        problem = column.range_problem(value)
        if problem:
            return RowError(problem, column.name)
    return None
