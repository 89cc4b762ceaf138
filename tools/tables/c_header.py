"""The C emitter of the fixed-point tables: firmware_ref/generated/ladder_tables.h.

:func:`render` writes the header the C twin of the cycle (firmware_ref/c/ladder_cycle.c)
compiles against, from the same Python data the Python cycle uses (the module object
tools/tables/fixed.py builds, or the imported firmware_ref.generated.fixed_schedule), so
Python and C never hold different integers:

- every integer of firmware_ref/generated/fixed_schedule.py (axes, windows, scalar
  constants, the angle tables, the coefficient nodes), written as the same integers;
- from firmware_ref/fixed/qformats.py: the fraction length of every entry
  (``LADDER_Q_<NAME>``), the fixed-point families, the coefficient order
  (``LADDER_COEF_<NAME>``) and the plausible ranges of the inputs;
- from firmware_ref/fixed/state_machine.py: modes, fault bits, thresholds.

Every name carries the ``LADDER_`` prefix (state machine ones ``LADDER_SM_``). Every
number is *derived*.
"""
from __future__ import annotations

import types
from collections.abc import Iterable

from firmware_ref.fixed import qformats, state_machine
from firmware_ref.fixed.qformats import COEFFICIENTS, INPUTS, NODE_COEFFICIENTS, QFORMATS, QFormat
from tools.errors import UserError
from tools.tables.files import GENERATED_DIR, REGENERATE, marked

OUTPUT_PATH = GENERATED_DIR / "ladder_tables.h"
SOURCE_LABEL = "firmware_ref/generated/fixed_schedule.py"

#: fixed_schedule tuples of plain integers -> names of their entries
_TUPLE_FIELDS = {
    "LENGTH_AXIS": ("ORIGIN", "SHIFT", "POINTS"),
    "LOAD_AXIS": ("ORIGIN", "SHIFT", "POINTS"),
    "ANGLE_AXIS": ("ORIGIN", "SHIFT", "POINTS"),
    "WINDOWS": ("N1", "N2", "N3"),
}
#: fixed_schedule names that are not integer data, checked against qformats instead
_CHECKED_NAMES = {"OBSERVERS", "COEFFICIENTS", "FRACTION_LENGTHS", "NODES"}
_FAMILIES = ("ANGLE_Q", "RATE_Q", "ACCEL_Q", "DEFLECTION_Q", "COMMAND_Q", "VALVE_Q", "RING_SIZE")
_VALUES_PER_LINE = 6


def render(tables: types.ModuleType) -> str:
    """The text of ladder_tables.h for the generated Python tables module ``tables``."""
    _check_consistent(tables)
    data = {name: value for name, value in vars(tables).items() if name.isupper() and name not in _CHECKED_NAMES}
    lines = [
        marked("/*", "*/"),
        "/*",
        " * ladder_tables.h (tools/tables/c_header.py): the integer tables of the C twin.",
        " *",
        f" * Source: {SOURCE_LABEL} (the integers of the Python cycle),",
        " * firmware_ref/fixed/qformats.py (Q formats, plausible input ranges) and",
        " * firmware_ref/fixed/state_machine.py (modes, fault bits, thresholds). Provenance:",
        " * every value is *derived* from the plant model and our sizing, not measured;",
        " * replace the tables upstream and regenerate. Physical value = raw * 2^-Q.",
        " */",
        "#ifndef LADDER_TABLES_H",
        "#define LADDER_TABLES_H",
        "",
        "#include <stdint.h>",
        "",
        "/* fixed-point families and the trajectory ring (qformats.py) */",
        *(_define(name, getattr(qformats, name)) for name in _FAMILIES),
        "",
        "/* fraction length of every entry of the Q-format table (qformats.fraction), by name */",
        *(_define(f"Q_{name}", QFORMATS[name].fraction_length) for name in sorted(QFORMATS)),
        "",
        "/* plausible raw range of each input (state_machine.py range faults) */",
        *(line for entry in INPUTS if not entry.name.endswith("_fresh")
          for line in (_define(f"MIN_{entry.name}", entry.minimum), _define(f"MAX_{entry.name}", entry.maximum))),
        "",
        "/* coefficient order: NODES entries, then the schedule products (qformats.COEFFICIENTS) */",
        *(_define(f"COEF_{entry.name}", index) for index, entry in enumerate(COEFFICIENTS)),
        _define("N_NODE", len(NODE_COEFFICIENTS)),
        _define("N_COEF", len(COEFFICIENTS)),
        _define("N_OBSERVERS", len(tables.OBSERVERS)),
        "",
        "/* state machine (state_machine.py) */",
        *(_define(f"SM_{name}", value) for name, value in _state_machine_constants()),
        "",
        f"/* scalars and angle tables ({SOURCE_LABEL}) */",
    ]
    for name, value in data.items():
        lines += _data_lines(name, value)
    origin, shift, _ = tables.LENGTH_AXIS
    lines += ["", "/* NODES[observer][length index][load index][coefficient] */",
              "static const int32_t LADDER_NODES[LADDER_N_OBSERVERS][LADDER_LENGTH_AXIS_POINTS]"
              "[LADDER_LOAD_AXIS_POINTS][LADDER_N_NODE] = {"]
    for variant, table in zip(tables.OBSERVERS, tables.NODES):
        lines.append(f"    {{ /* {variant} */")
        for i, cells in enumerate(table):
            lines.append(f"        {{ /* L = {origin + (i << shift)} mm */")
            for cell in cells:
                lines.append("            {")
                lines += [f"                {row}," for row in _rows(cell)]
                lines.append("            },")
            lines.append("        },")
        lines.append("    },")
    lines += ["};", "", "#endif /* LADDER_TABLES_H */", ""]
    return "\n".join(lines)


def _check_consistent(tables: types.ModuleType) -> None:
    """The generated Python tables must match the Q-format table the C names come from."""
    if (tables.COEFFICIENTS != NODE_COEFFICIENTS
            or tables.FRACTION_LENGTHS != tuple(qformats.fraction(name) for name in NODE_COEFFICIENTS)):
        raise UserError(f"{SOURCE_LABEL} does not match firmware_ref/fixed/qformats.py; run `{REGENERATE}`")
    shape = (len(tables.OBSERVERS), tables.LENGTH_AXIS[2], tables.LOAD_AXIS[2], len(NODE_COEFFICIENTS))
    if _shape(tables.NODES) != shape:
        raise UserError(f"{SOURCE_LABEL}: NODES has shape {_shape(tables.NODES)}, the axes say {shape}; "
                        f"run `{REGENERATE}`")


def _shape(nested: object) -> tuple[int, ...]:
    shape = []
    while isinstance(nested, tuple):
        shape.append(len(nested))
        nested = nested[0]
    return tuple(shape)


def _state_machine_constants() -> list[tuple[str, int]]:
    """state_machine's public integer constants, in definition order."""
    return [(name, value) for name, value in vars(state_machine).items()
            if name.isupper() and not name.startswith("_") and isinstance(value, int)
            and not isinstance(value, bool)]


def _data_lines(name: str, value: object) -> list[str]:
    """One fixed_schedule entry: a tuple of plain integers, a scalar or an angle table."""
    if name in _TUPLE_FIELDS:
        return [_define(f"{name}_{field}", item) for field, item in zip(_TUPLE_FIELDS[name], value, strict=True)]
    entry = QFORMATS.get(name.lower())
    if entry is None:
        if isinstance(value, int):
            return [_define(name, value)]
        raise UserError(f"{SOURCE_LABEL}: {name} is neither an integer nor in the Q-format table; teach "
                        "tools/tables/c_header.py how to write it")
    where = f"{entry.type_name} Q{entry.fraction_length} {entry.unit}"
    if isinstance(value, tuple):
        if len(value) != entry.count:
            raise UserError(f"{SOURCE_LABEL}: {name} has {len(value)} entries, qformats declares {entry.count}; "
                            f"run `{REGENERATE}`")
        return [f"/* {where}: {entry.description} */",
                f"static const {_c_type(entry)} LADDER_{name}[{entry.count}] = {{",
                *(f"    {row}," for row in _rows(value)), "};"]
    return [_define(name, _c_literal(value, entry)) + f" /* {where} */"]


def _c_type(entry: QFormat) -> str:
    return f"{'' if entry.signed else 'u'}int{32 if entry.word_length <= 32 else 64}_t"


def _c_literal(value: int, entry: QFormat) -> str:
    """``value`` as a C constant of the entry's word (INT32_C, UINT32_C, INT64_C)."""
    low, high = entry.word_range
    if not low <= value <= high:
        raise UserError(f"{SOURCE_LABEL}: {entry.name.upper()} = {value} does not fit its {entry.type_name} word; "
                        f"run `{REGENERATE}`")
    bits = 32 if entry.word_length <= 32 else 64
    if value == -(1 << (bits - 1)):  # the literal 2^(bits-1) itself would not fit
        return f"(INT{bits}_C({value + 1}) - 1)"
    return f"{'' if entry.signed else 'U'}INT{bits}_C({value})"


def _define(name: str, value: int | str) -> str:
    return f"#define LADDER_{name.upper()} {value}"


def _rows(values: Iterable[int]) -> list[str]:
    items = [str(value) for value in values]
    return [", ".join(items[start:start + _VALUES_PER_LINE]) for start in range(0, len(items), _VALUES_PER_LINE)]
