"""Fixed-point firmware reference: the operator set (``ops``), the Q-format table
(``qformats``), the calibration taken from the generated tables (``calibration``), the
state record (``state``), the state machine and the 10 ms controller cycle (``cycle``).

Pure and deterministic: plain Python ints, no float, no I/O, no clock. The C twin is
``firmware_ref/c/`` (``fxp_ops.h``, ``ladder_cycle.c``, ``ladder_state_machine.c``);
conventions in docs/fixed_point.md.

``ops``, ``state_machine``, ``calibration``, ``state`` and ``cycle`` may also run compiled
by mypyc from the same sources: the ``tools`` layer builds and selects that
(``tools/native``); this package knows nothing of it. Same integers, either way.
"""
