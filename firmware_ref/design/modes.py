"""The firmware's mode logic for the float design model: INIT -> STANDBY <-> ACTIVE.

A float twin of the fixed-point cycle's state machine (firmware_ref/fixed/state_machine.py,
docs/fixed_point.md "State machine") without its fault causes: the design model gets
physical measurements, not bus frames, so nothing goes stale, out of range or jumps, and
FAULT is never entered. With ``ControllerConfig(state_machine=True)`` the design
controller starts feeding back in the same cycle as the fixed-point one, which makes
the fixed-versus-float comparison fair (docs/fixed_point.md "Against the design
controller"):

- INIT: the first ``INIT_CYCLES`` cycles (the fixed cycle's inputs are all fresh and
  plausible from the first one in the loop without a bus); then STANDBY.
- STANDBY: the valve ramps to 0 by ``STOP_RAMP`` per cycle; a pressed deadman makes the
  next cycle ACTIVE, with the reference reset to rest at the encoder angle.
- ACTIVE: the trajectory generator gets the lever, the valve follows the law by at most
  ``SLEW_ACTIVE`` per cycle; a released deadman makes the next cycle STANDBY.

The transition is evaluated at the end of a cycle and governs the next one, as in the
firmware. The thresholds are the firmware's (derived), in valve units per cycle: the
fixed cycle's Q15 words are these values rounded (tests/firmware_ref/design/test_modes.py).
"""
from __future__ import annotations

from typing import Literal

ModeName = Literal["INIT", "STANDBY", "ACTIVE"]

#: cycles in INIT before STANDBY (the firmware's INIT_CYCLES, derived)
INIT_CYCLES = 10
#: valve slew per cycle (valve units, derived): ACTIVE 0.25, the ramp to 0 elsewhere 0.02
SLEW_ACTIVE = 0.25
STOP_RAMP = 0.02


class ModeLogic:
    """The mode of the current cycle (``mode``) and the transition at its end (``advance``)."""

    def __init__(self) -> None:
        self.mode: ModeName = "INIT"
        self._cycles = 0

    @property
    def active(self) -> bool:
        """True in ACTIVE: the lever drives the reference and the law drives the valve."""
        return self.mode == "ACTIVE"

    def applied(self, previous_u: float, law_u: float) -> float:
        """The valve command applied this cycle (-1..1): the law's ``law_u`` in ACTIVE, 0
        elsewhere, reached from ``previous_u`` by at most this mode's slew per cycle."""
        target, slew = (law_u, SLEW_ACTIVE) if self.active else (0.0, STOP_RAMP)
        return previous_u + max(-slew, min(slew, target - previous_u))

    def advance(self, deadman: bool) -> bool:
        """End of the cycle: the next cycle's mode from the deadman (True = pressed).
        Returns True when the next cycle must start with the reference reset to rest
        (STANDBY -> ACTIVE)."""
        if self.mode == "INIT":
            self._cycles += 1
            if self._cycles >= INIT_CYCLES:
                self.mode = "STANDBY"
        elif self.mode == "STANDBY":
            if deadman:
                self.mode = "ACTIVE"
                return True
        elif not deadman:
            self.mode = "STANDBY"
        return False
