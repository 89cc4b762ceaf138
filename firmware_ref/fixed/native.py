"""Which build of the fixed-point cycle runs: the mypyc-compiled modules or the sources.

:data:`GROUP` (a :class:`firmware_ref.native.CompiledGroup`) declares the build:
``tools/build_native.py`` compiles ``GROUP.modules`` in place and records the SHA-256 of
``GROUP.hashed_sources`` in ``native.json``; the package selects on import
(the compiled modules while that record matches the sources, else the sources; with
``LADDER_INTERPRETED=1`` always the sources). Both compute the same integers. Read
:data:`IMPLEMENTATION` (``"compiled"`` or ``"interpreted"``) and :data:`REASON` after
importing ``firmware_ref.fixed``.
"""
from __future__ import annotations

from pathlib import Path

from firmware_ref.native import ENVIRONMENT_SWITCH, CompiledGroup  # noqa: F401 (re-exported)

PACKAGE_DIR = Path(__file__).resolve().parent
GROUP = CompiledGroup("firmware_ref.fixed", PACKAGE_DIR, modules=("ops", "state_machine", "cycle"),
                      type_sources=("firmware_ref/fixed/qformats.py", "firmware_ref/generated/fixed_schedule.py"))
source_path = GROUP.source_path
__getattr__ = GROUP.module_attribute  # IMPLEMENTATION, REASON
