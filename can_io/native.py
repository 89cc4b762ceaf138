"""Which build of can_io's lock-step hot path runs: compiled by mypyc or the sources.

:data:`GROUP` (a :class:`firmware_ref.native.CompiledGroup`, the same mechanism as
``firmware_ref.fixed.native``) lists the compiled modules, dotted below ``can_io``
(``"nodes.lockstep"`` is ``can_io/nodes/lockstep.py``), and the sources their types
come from. ``tools/build_native.py`` compiles them in place with their own shared
library ``can_io/native__mypyc*.so``, so their calls into ``firmware_ref.fixed`` go
through Python whichever build of it runs. ``can_io`` selects on import; read
:data:`IMPLEMENTATION` and :data:`REASON` after importing it.
"""
from __future__ import annotations

from pathlib import Path

from firmware_ref.native import CompiledGroup

GROUP = CompiledGroup("can_io", Path(__file__).resolve().parent,
                      modules=("e2e", "mailbox", "contract", "nodes.frames", "nodes.controller", "nodes.ecu",
                               "nodes.plant", "nodes.lockstep"),
                      type_sources=("can_io/bus.py", "can_io/codec.py", "can_io/errors.py",
                                    "firmware_ref/design/controller.py", "firmware_ref/design/schedule.py",
                                    "firmware_ref/fixed/cycle.py", "firmware_ref/fixed/ops.py",
                                    "firmware_ref/fixed/state_machine.py",
                                    "plant_emulator/lever.py", "plant_emulator/plant.py", "plant_emulator/sensors.py"))
__getattr__ = GROUP.module_attribute  # IMPLEMENTATION, REASON
