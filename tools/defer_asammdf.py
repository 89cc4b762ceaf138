"""python-can's import of asammdf deferred to the first MF4 file (``can_io.mf4.load_mf4``).

python-can imports asammdf, and with it pandas (about 1.3 s), when it is itself imported, for
its MF4 reader and writer alone; ``import tools`` calls :func:`defer_asammdf` before any layer
imports python-can. A module of its own, importing no layer: ``ladder --help`` stays light.
"""
from __future__ import annotations

import importlib.abc
import sys

#: python-can's MF4 module (the same name as can_io.mf4.MF4_MODULE; tools imports no layer here)
MF4_MODULE = "can.io.mf4"


class _AsammdfWhilePythonCanLoads(importlib.abc.MetaPathFinder):
    """Refuses ``import asammdf`` while python-can's MF4 module is being imported (it then
    leaves its MF4 classes without asammdf); every other import of asammdf goes on as usual."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        module = sys.modules.get(MF4_MODULE)
        if name == "asammdf" and module is not None and not hasattr(module, "MF4Writer"):
            raise ImportError("asammdf deferred to the first MF4 file (can_io.mf4.load_mf4)")
        return None


def defer_asammdf() -> None:
    """Keep python-can from importing asammdf when it is imported (a no-op once either is imported)."""
    if "can" not in sys.modules and "asammdf" not in sys.modules:
        sys.meta_path.insert(0, _AsammdfWhilePythonCanLoads())
