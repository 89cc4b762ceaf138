"""The C twin's header (tools/tables/c_header.py -> firmware_ref/generated/ladder_tables.h):
generated from the Python tables, refusing tables that disagree with the Q formats, and
holding every integer of them and nothing else."""
from __future__ import annotations

import re
import types

import pytest

from firmware_ref.generated import fixed_schedule
from tools.errors import UserError
from tools.tables import c_header


def test_the_header_is_generated_from_the_python_tables() -> None:
    assert c_header.render(fixed_schedule) == c_header.OUTPUT_PATH.read_text(encoding="ascii")


def test_tables_that_disagree_with_the_q_formats_are_refused() -> None:
    stale = types.SimpleNamespace(**{**vars(fixed_schedule), "COEFFICIENTS": fixed_schedule.COEFFICIENTS[::-1]})
    with pytest.raises(UserError, match="does not match firmware_ref/fixed/qformats.py; run `ladder tables generate`"):
        c_header.render(stale)
    short = types.SimpleNamespace(**{**vars(fixed_schedule), "KA": fixed_schedule.KA[:-1]})
    with pytest.raises(UserError, match="KA has 22 entries"):
        c_header.render(short)


def test_every_integer_of_the_python_tables_is_in_the_header() -> None:
    header = c_header.OUTPUT_PATH.read_text(encoding="ascii")
    numbers = re.findall(r"-?\d+", header)
    for value in (*fixed_schedule.KA, *fixed_schedule.CRUISE, fixed_schedule.LIMIT_NUMERATOR,
                  *(v for table in fixed_schedule.NODES for row in table for cell in row for v in cell)):
        assert str(value) in numbers
    code = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    assert not re.search(r"\bfloat\b|\bdouble\b|\d\.\d|\d[eE][-+]?\d", code)
