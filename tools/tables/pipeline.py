"""The steps of `ladder tables generate|check`, in order, each fed the module the previous one built.

Design tables from the plant parameter file (compared within a numeric tolerance, see
tools/tables/design.py), then, with the committed design file, the outputs compared
exactly: their integers and text never depend on the machine. They follow the design
tables as `generate` leaves them (the committed ones when kept).
"""
from __future__ import annotations

import types
from collections.abc import Callable
from pathlib import Path

from can_io.files import check_output_location
from plant_emulator.config import ConfigError
from plant_emulator.params import DEFAULT_PARAMS_PATH, PlantParams, load_params
from tools import progress
from tools.errors import UserError
from can_io.codec import load_codec
from tools.tables import c_header, contract_doc, dbc_codec, design, fixed, qformat_doc, sensor_doc
from tools.tables.files import write_or_check, write_or_check_section


def run(action: str, params_path: Path | None = None, design_output: Path | None = None,
        quiet: bool = False) -> int:
    """``action`` "generate" or "check" every generated file from ``params_path`` (None:
    the committed parameter file): 0 all written or up to date, 1 one is stale (check).
    With a ``design_output`` (None: the committed design file), that design file only.
    A bar counts the files on stderr unless ``quiet`` (``tools.progress``)."""
    if action == "generate" and design_output is not None:
        check_output_location(design_output, "--out")
    try:
        params = load_params(params_path)
    except ConfigError as error:
        raise UserError(str(error)) from None
    with progress.bar(total=1 if design_output is not None else 1 + len(EXACT_OUTPUTS),
                      desc=f"ladder tables {action}", unit="file", quiet=quiet) as shown:
        result, design_tables = design.write_or_keep(
            design_output or design.OUTPUT_PATH, design.build(params, (params_path or DEFAULT_PARAMS_PATH).name),
            action)
        shown.update(1)
        if design_output is not None:
            return result
        fixed_tables = fixed.build(design_tables, fixed.DEFAULT_SOURCE)
        for output in EXACT_OUTPUTS:
            result = max(result, output(fixed_tables, params, action))
            shown.update(1)
    return result


#: the files that follow the design tables, each compared exactly: (fixed tables, params, action) -> 0 or 1
EXACT_OUTPUTS: tuple[Callable[[types.ModuleType, PlantParams, str], int], ...] = (
    lambda tables, params, action: write_or_check(fixed.OUTPUT_PATH, fixed.render(tables), action),
    lambda tables, params, action: write_or_check(c_header.OUTPUT_PATH, c_header.render(tables), action,
                                                  encoding="ascii"),
    lambda tables, params, action: write_or_check_section(sensor_doc.DOC_PATH, sensor_doc.BEGIN, sensor_doc.END,
                                                          sensor_doc.render(params=params), action),
    lambda tables, params, action: write_or_check_section(qformat_doc.DOC_PATH, qformat_doc.BEGIN,
                                                          qformat_doc.END, qformat_doc.render(), action),
    lambda tables, params, action: write_or_check_section(contract_doc.DOC_PATH, contract_doc.BEGIN,
                                                          contract_doc.END, contract_doc.render(), action),
    lambda tables, params, action: dbc_codec.write_or_check_codec(0, action),
    lambda tables, params, action: dbc_codec.write_or_check_codec(1, action),
    lambda tables, params, action: write_or_check(dbc_codec.BUS_PATH, dbc_codec.render_bus(load_codec()), action,
                                                  encoding="ascii"),
)
