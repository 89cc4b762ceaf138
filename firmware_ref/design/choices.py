"""The design controller's configuration choices, as the command line and the bus name
them (a module of names only: importing it costs nothing)."""
from __future__ import annotations

from typing import Literal

#: the control law: valve ramp only, feedforward only, feedforward and feedback (Status_Mode 0, 1, 2)
Mode = Literal["off", "feedforward", "full"]
MODES: tuple[Mode, ...] = ("off", "feedforward", "full")
#: the ECU's modes: a control law, or the identification experiment (Status_Mode 3; the ECU
#: node's only: firmware_ref.identification, can_io.nodes.ecu.IdentificationCycle)
EcuMode = Literal["off", "feedforward", "full", "identify"]
IDENTIFY: Literal["identify"] = "identify"
ECU_MODES: tuple[EcuMode, ...] = (*MODES, IDENTIFY)
#: the disturbance observer: the MIMO observer of strain gauge and gyro, or the paper's (Status_Observer 0, 1)
ObserverVariant = Literal["mimo", "paper"]
OBSERVER_VARIANTS: tuple[ObserverVariant, ...] = ("mimo", "paper")
