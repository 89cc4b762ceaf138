"""The user cache folder of ladder-ecu (``platformdirs.user_cache_dir("ladder-ecu")``): where the
C builds (tools/core/c_cycle.py, tools/core/c_ecu.py), the DBC layouts of ``ladder trace``
(tools/trace/dbc.py) and the uncontrolled move figures (tools/hil/move.py) are kept, each in
a folder of its own. Everything in it can be deleted: it is made again when needed."""
from __future__ import annotations

from pathlib import Path

APP_NAME = "ladder-ecu"


def cache_folder(name: str) -> Path:
    """The folder ``name`` of the user cache folder (not created here)."""
    from platformdirs import user_cache_dir  # only when a cache is used

    return Path(user_cache_dir(APP_NAME)) / name
