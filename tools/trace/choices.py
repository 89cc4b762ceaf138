"""Choices of the trace verbs' options (names only: the parser imports nothing heavy)."""
from __future__ import annotations

from typing import Literal

#: where the control metrics take the sway from: auto (the ECU's v0_hat when the trace has it, else the strain
#: gauge), or one of them
SwaySource = Literal["auto", "strain", "v0_hat"]
SWAY_SOURCES: tuple[SwaySource, ...] = ("auto", "strain", "v0_hat")
