"""The one loader of generated Python modules: import the file as a module.

The committed modules are imported as usual (``from firmware_ref.generated import
fixed_schedule``); :func:`load` imports one from any path, afresh: not cached in
``sys.modules`` and without writing bytecode next to it, so a file rewritten a moment
ago is read as it is now.
"""
from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path


class NotAModule(Exception):
    """A generated file that cannot be imported (corrupt, edited by hand, not Python)."""


def load(path: Path, name: str) -> types.ModuleType:
    """The module of the Python file ``path``, named ``name``; NotAModule when importing
    it fails (the first line of the reason in the message)."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise NotAModule(f"{path} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    writes_bytecode, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        spec.loader.exec_module(module)
    except Exception as error:  # noqa: BLE001 - whatever a broken file raises, it is not a table module
        raise NotAModule(f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}") from None
    finally:
        sys.dont_write_bytecode = writes_bytecode
    return module
