"""Fixed-point firmware reference: the operator set (``ops``), the Q-format table
(``qformats``), the state machine and the 10 ms controller cycle (``cycle``).

Pure and deterministic: plain Python ints, no float, no I/O, no clock. The C twin is
``firmware_ref/c/`` (``fxp_ops.h``, ``ladder_cycle.c``); conventions in
docs/fixed_point.md.

``ops``, ``state_machine`` and ``cycle`` also exist compiled by mypyc from the same
sources (``python -m tools.build_native``, run by ``make``); on import the package
picks the compiled build when it matches the sources, else the sources
(``native.py``, ``firmware_ref/native.py``; ``LADDER_INTERPRETED=1`` forces the sources). Same integers, either way.
"""
from firmware_ref.fixed import native as _native

_native.GROUP.select()
