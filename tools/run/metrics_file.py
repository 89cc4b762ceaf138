"""metrics.json of ``ladder run`` (schema ``SCHEMA``): the scenario, every figure keyed by
its stable id (value, unit, bound as operator and number with where it is defined, status)
and the run's provenance (parameter file and its SHA-256, the tables' parameter file and its
SHA-256 when they are generated, the committed tables' hash,
the project's version, seed, command line). Keys: docs/controller.md, section 8."""
from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from can_io.files import sha256_of
from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools.core.scenario import Scenario
from tools.run.table import Row, row_json

SCHEMA = "ladder.run.metrics/2"
#: the committed tables (``ladder tables generate`` writes them)
GENERATED_TABLES = Path(__file__).resolve().parents[2] / "firmware_ref" / "generated"
PROJECT = "ladder-ecu"


def tables_sha256(folder: Path = GENERATED_TABLES) -> str:
    """Hex SHA-256 over every generated table file of ``folder`` (sorted by name: name, NUL, bytes, NUL)."""
    digest = hashlib.sha256()
    for path in sorted(folder.iterdir()):
        if path.is_file() and path.suffix in (".py", ".h"):
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def project_version() -> str:
    """The installed project's version (importlib.metadata); "unknown" when it is not installed."""
    try:
        return metadata.version(PROJECT)
    except metadata.PackageNotFoundError:
        return "unknown"


def provenance(scenario: Scenario, command_line: str) -> dict[str, Any]:
    """Where the run's numbers come from, enough to repeat it."""
    params, tables = scenario.params_path or DEFAULT_PARAMS_PATH, scenario.tables_path
    return {
        "params_file": str(params), "params_sha256": sha256_of(params),
        "tables": "committed" if tables is None else "generated from tables_file",
        "tables_file": None if tables is None else str(tables),
        "tables_file_sha256": None if tables is None else sha256_of(tables),
        "committed_tables_sha256": tables_sha256(),
        "project_version": project_version(), "seed": scenario.seed, "command_line": command_line,
    }


def document(rows: Sequence[Row], scenario: Scenario, command_line: str) -> dict[str, Any]:
    """The metrics.json document."""
    return {
        "schema": SCHEMA,
        "scenario": {"length_m": scenario.length_m, "payload_kg": scenario.payload_kg,
                     "lever": scenario.lever if isinstance(scenario.lever, str) else scenario.lever.name,
                     "observer": scenario.observer, "seed": scenario.seed},
        "figures": {row.figure.key: row_json(row) for row in rows},
        "provenance": provenance(scenario, command_line),
    }


def document_text(rows: Sequence[Row], scenario: Scenario, command_line: str) -> str:
    """:func:`document` as indented JSON text."""
    return json.dumps(document(rows, scenario, command_line), indent=2) + "\n"
