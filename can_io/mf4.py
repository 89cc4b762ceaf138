"""python-can's MF4 (ASAM MDF 4) reader and writer, with asammdf imported on first use.

python-can imports asammdf, and with it pandas, when it is itself imported (about 1.3 s
on the project machine), for its MF4 classes alone. ``tools.defer_asammdf``, called by the
``tools`` package before any layer imports python-can, hides asammdf during that import:
python-can then defines ``MF4Reader`` and ``MF4Writer`` with ``asammdf = None`` (they
raise ``NotImplementedError`` when used); any later ``import asammdf`` works as usual.
:func:`load_mf4` imports asammdf and gives python-can's MF4 module the names its failed
import left unset, so that those same
classes (``can.MF4Writer``, ``can.Logger`` and ``can.LogReader`` for ``.mf4``) work from
then on. Call it before using them; a process that never imported ``tools`` needs neither.
"""
from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

#: python-can's MF4 module (tools.defer_asammdf watches its import)
MF4_MODULE = "can.io.mf4"


def load_mf4() -> ModuleType:
    """python-can's MF4 module with asammdf imported (``NotImplementedError`` from its classes if
    asammdf is not installed)."""
    import can.io.mf4

    module = sys.modules[MF4_MODULE]
    if module.asammdf is None and importlib.util.find_spec("asammdf") is not None:
        spec = importlib.util.find_spec(MF4_MODULE)
        assert spec is not None and spec.loader is not None
        complete = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(complete)  # python-can's module source again, now with asammdf
        for name, value in vars(complete).items():
            if getattr(module, name, None) is None:  # what the failed import left None or undefined
                setattr(module, name, value)
    return can.io.mf4
