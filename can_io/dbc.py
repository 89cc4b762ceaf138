"""Find and load the project's DBC (``dbc/ladder.dbc``) once, with clear errors."""
from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING

from can_io.errors import DbcError

if TYPE_CHECKING:
    from cantools.database.can import Database

DBC_DIR = Path(__file__).resolve().parent.parent / "dbc"
DEFAULT_DBC = DBC_DIR / "ladder.dbc"


def resolve_dbc_path(path: str | os.PathLike[str] | None = None) -> Path:
    """Absolute path of a DBC file.

    ``None`` means ``dbc/ladder.dbc``. A relative path is looked up in the current
    directory first, then in the repository's ``dbc/`` folder (so ``"ladder.dbc"``
    works from anywhere).
    """
    if path is None:
        candidates = [DEFAULT_DBC]
    else:
        given = Path(path).expanduser()
        candidates = [given] if given.is_absolute() else [Path.cwd() / given, DBC_DIR / given]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    looked = " and ".join(str(candidate) for candidate in candidates)
    raise DbcError(
        f"DBC file '{path or DEFAULT_DBC}' not found (looked at {looked}); "
        "give the path of an existing .dbc file, or restore dbc/ladder.dbc with git"
    )


def load_database(path: str | os.PathLike[str] | None = None) -> Database:
    """The cantools database of a DBC file (default ``dbc/ladder.dbc``), parsed once.

    The same object is returned on every call until the file changes: treat it as
    read-only. Raises :class:`DbcError` for a missing or broken file.
    """
    resolved = resolve_dbc_path(path)
    return _load(resolved, resolved.stat().st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _load(resolved: Path, mtime_ns: int) -> Database:
    """``mtime_ns`` is part of the cache key: an edited file is parsed again."""
    import cantools  # here: finding a DBC (resolve_dbc_path) needs no cantools (0.1-0.2 s)

    try:
        database = cantools.database.load_file(resolved, database_format="dbc")
    except (cantools.database.Error, OSError, UnicodeError) as error:
        raise DbcError(
            f"cannot load DBC file {resolved}: {error}; fix the file (cantools must "
            "load it: `cantools dump FILE`) or restore dbc/ladder.dbc with git"
        ) from error
    if not database.messages:
        raise DbcError(f"DBC file {resolved} defines no messages; is it the right file?")
    return database
