"""python-can's MF4 (ASAM MDF 4) reader and writer, with asammdf imported on first use.

python-can imports asammdf, and with it pandas, when it is itself imported (about 1.3 s
on the project machine), for its MF4 classes alone. :func:`defer_asammdf`, called by the
``tools`` package before any layer imports python-can, hides asammdf during that import:
python-can then defines ``MF4Reader`` and ``MF4Writer`` with ``asammdf = None`` (they
raise ``NotImplementedError`` when used); any later ``import asammdf`` works as usual. :func:`load_mf4` imports asammdf and gives
python-can's MF4 module the names its failed import left unset, so that those same
classes (``can.MF4Writer``, ``can.Logger`` and ``can.LogReader`` for ``.mf4``) work from
then on. Call it before using them; a process that never imported ``tools`` needs neither.
"""
from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from types import ModuleType

_MF4_MODULE = "can.io.mf4"


class _AsammdfWhilePythonCanLoads(importlib.abc.MetaPathFinder):
    """Refuses ``import asammdf`` while python-can's MF4 module is being imported (it then
    leaves its MF4 classes without asammdf); every other import of asammdf goes on as usual."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        module = sys.modules.get(_MF4_MODULE)
        if name == "asammdf" and module is not None and not hasattr(module, "MF4Writer"):
            raise ImportError("asammdf deferred to the first MF4 file (can_io.mf4.load_mf4)")
        return None


def defer_asammdf() -> None:
    """Keep python-can from importing asammdf when it is imported (a no-op once either is imported)."""
    if "can" not in sys.modules and "asammdf" not in sys.modules:
        sys.meta_path.insert(0, _AsammdfWhilePythonCanLoads())


def load_mf4() -> ModuleType:
    """python-can's MF4 module with asammdf imported (``NotImplementedError`` from its classes if
    asammdf is not installed)."""
    import can.io.mf4

    module = sys.modules[_MF4_MODULE]
    if module.asammdf is None and importlib.util.find_spec("asammdf") is not None:
        spec = importlib.util.find_spec(_MF4_MODULE)
        assert spec is not None and spec.loader is not None
        complete = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(complete)  # python-can's module source again, now with asammdf
        for name, value in vars(complete).items():
            if getattr(module, name, None) is None:  # what the failed import left None or undefined
                setattr(module, name, value)
    return can.io.mf4
