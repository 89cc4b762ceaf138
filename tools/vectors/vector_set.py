"""A vector set: a folder of case folders with an index, ``index.json``, that names every
case and the SHA-256 of its manifest (docs/vectors.md, "The committed set"). Each manifest
holds the SHA-256 of its data files, so the index pins every byte of the set's content:
``verify`` refuses a set with a case missing, added or changed since it was written.

The index is ASCII JSON, keys in this order, indented by 2::

  {"schema": "ladder-vector-set", "schema_version": 1,
   "cases": [{"case": NAME, "generator": TARGET, "cycles": N, "manifest_sha256": HEX}, ...]}

with the cases sorted by name. It is written by ``ladder vectors generate --set`` and
``ladder vectors regenerate``, never by hand.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from can_io.files import OutputError, write_file
from tools.vectors.manifest import MANIFEST_NAME, Manifest
from tools.vectors.spec import VectorFormatError

INDEX_NAME = "index.json"
SCHEMA = "ladder-vector-set"
SCHEMA_VERSION = 1
RESTORE = ("restore the set from version control, or rewrite it with 'ladder vectors "
           "regenerate' (outputs) or 'ladder vectors generate --set' (cases) and review the diff")


def is_set(folder: Path) -> bool:
    """Whether ``folder`` is a vector set (holds an index)."""
    return (Path(folder) / INDEX_NAME).is_file()


def write_index(folder: Path) -> Path:
    """Writes (atomically) the index of the case folders now in ``folder``; returns its path."""
    folder = Path(folder)
    entries = []
    for case in case_folders(folder):
        manifest = Manifest.load(case / MANIFEST_NAME)
        entries.append({"case": case.name, "generator": manifest.text("generator.name"),
                        "cycles": manifest.integer("cycles", low=0),
                        "manifest_sha256": _digest(case / MANIFEST_NAME)})
    index = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "cases": entries}
    path = folder / INDEX_NAME
    try:
        write_file(path, json.dumps(index, indent=2, ensure_ascii=True) + "\n")
    except OutputError as error:
        raise VectorFormatError(f"{path}: cannot be written ({error.reason})") from None
    return path


def indexed_cases(folder: Path) -> list[Path]:
    """The case folders of the set ``folder``, after checking them against its index:
    every listed case present with the listed manifest, no case folder unlisted."""
    folder = Path(folder)
    path = folder / INDEX_NAME
    entries = _entries(path)
    listed = {entry["case"] for entry in entries}
    unlisted = sorted(case.name for case in case_folders(folder) if case.name not in listed)
    if unlisted:
        raise VectorFormatError(f"{path}: case folders {unlisted} are not in the index "
                                f"(added after the set was written); {RESTORE}")
    cases = []
    for entry in entries:
        case = folder / entry["case"]
        manifest = case / MANIFEST_NAME
        if not manifest.is_file():
            raise VectorFormatError(f"{path}: case '{entry['case']}' is listed but {manifest} is "
                                    f"missing; {RESTORE}")
        if _digest(manifest) != entry["manifest_sha256"]:
            raise VectorFormatError(f"{manifest}: SHA-256 differs from the index's (the case "
                                    f"changed after the set was written); {RESTORE}")
        cases.append(case)
    return cases


def _entries(path: Path) -> list[dict[str, Any]]:
    """The index's case entries, checked for shape."""
    try:
        index = json.loads(path.read_text(encoding="ascii"))
    except (OSError, UnicodeDecodeError) as error:
        raise VectorFormatError(f"{path}: cannot be read ({error}); {RESTORE}") from None
    except json.JSONDecodeError as error:
        raise VectorFormatError(f"{path}: line {error.lineno}: not valid JSON ({error.msg}); "
                                f"{RESTORE}") from None
    if not isinstance(index, dict) or index.get("schema") != SCHEMA:
        raise VectorFormatError(f"{path}: not a vector set index (schema {SCHEMA!r}); {RESTORE}")
    if index.get("schema_version") != SCHEMA_VERSION:
        raise VectorFormatError(f"{path}: schema version {index.get('schema_version')!r} is not "
                                f"supported (this tool reads version {SCHEMA_VERSION})")
    entries = index.get("cases")
    keys = {"case": str, "generator": str, "cycles": int, "manifest_sha256": str}
    if not isinstance(entries, list) or not all(
            isinstance(entry, dict) and set(entry) == set(keys)
            and all(isinstance(entry[key], kind) for key, kind in keys.items()) for entry in entries):
        raise VectorFormatError(f"{path}: key 'cases': expected a list of objects with the keys "
                                f"{', '.join(keys)}; {RESTORE}")
    names = [entry["case"] for entry in entries]
    if names != sorted(set(names)) or any(Path(name).name != name or name.startswith(".")
                                          for name in names):
        raise VectorFormatError(f"{path}: key 'cases': case names must be distinct plain folder "
                                f"names sorted by name; {RESTORE}")
    return entries


def case_folders(folder: Path) -> list[Path]:
    """The case folders (with a manifest) in ``folder``, listed or not, sorted by name."""
    try:
        return sorted(child for child in folder.iterdir() if (child / MANIFEST_NAME).is_file())
    except OSError as error:
        raise VectorFormatError(f"{folder}: cannot be listed ({error.strerror})") from None


def _digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as error:
        raise VectorFormatError(f"{path}: cannot be read ({error.strerror})") from None
