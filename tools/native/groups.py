"""The compiled groups: which modules mypyc compiles, one shared library a group.

``firmware_ref.fixed``: the fixed-point cycle. ``plant_emulator``: the plant's sub-steps
(ZOH step, end stops, disturbances) and the sensors, the other half of every closed loop
(the parameter dataclasses, the beam model and the lever run interpreted). ``can_io``: the lock-step hot path (its
calls into ``firmware_ref.fixed`` go through Python whichever build of it runs, so
either group may run interpreted). The manifest of each also hashes the project modules
they import (found from their imports, ``CompiledGroup.type_sources``).
"""
from __future__ import annotations

from tools.native.select import CompiledGroup

FIXED = CompiledGroup("firmware_ref.fixed", modules=("ops", "state_machine", "calibration", "state", "cycle"))
PLANT = CompiledGroup("plant_emulator", modules=("zoh", "sensors", "plant"))
CAN_IO = CompiledGroup("can_io", modules=("e2e", "mailbox", "contract", "nodes.frames", "nodes.controller",
                                          "nodes.ecu", "nodes.plant", "nodes.lockstep"))
#: package -> its group
GROUPS: dict[str, CompiledGroup] = {group.package: group for group in (FIXED, PLANT, CAN_IO)}


def select_builds() -> None:
    """Select every group's build (once per process: ``import tools`` calls it)."""
    for group in GROUPS.values():
        group.select()
