"""The ECU's identification mode: the experiment's valve sequence and the mode's logic.

Pure and deterministic (no I/O, no clock, no randomness): the same configuration gives the
same raw Valve_Command words (Q15, dbc/ladder.dbc), one per 10 ms cycle.

:func:`experiment_words` is the experiment (docs/identify.md, "Recording an experiment"):
``rest_s`` at rest (the gyro bias), ``pairs`` pairs of opposite valve steps, each followed by
a free decay (the fundamental, the drive: the ladder ends where it started), then, when the
overtone's frequency is known, a square-wave burst of the valve at it and a rest. Every
command keeps the commanded rate k_A(phi) |u| ``1 - rate_margin`` below the flow limit at the
start angle, so the drive stays linear (the identification's model has no rate clip).

:class:`IdentifyMode` runs it cycle by cycle: it starts on a deadman press while the ECU is
ready, sends the words, and when the sequence ends, or ``go`` drops (deadman released, the
lever moved, a fault or an input timeout: the caller's verdict), ramps the command to 0 by
:data:`RAMP_STEP` per cycle (the state machine's stop ramp: full valve in 0.5 s, no jump), then
holds 0; it starts again only after the deadman has been released and pressed anew.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Final

from firmware_ref.fixed.state_machine import STOP_RAMP
from firmware_ref.period import TS_S

#: Valve_Command's raw step (Q15: 2^-15 of full valve) and its raw range
VALVE_STEP: Final = 2.0 ** -15
VALVE_RAW: Final = (-2 ** 15, 2 ** 15 - 1)
#: the safe ramp to 0 (raw per cycle): the fixed-point state machine's STOP_RAMP, 0.02 of full
#: valve per 10 ms cycle (full valve to 0 in 0.5 s)
RAMP_STEP: Final = STOP_RAMP


@dataclass(frozen=True)
class ExperimentConfig:
    """What the ECU knows when the experiment starts, and the experiment's phases.

    ka_rad_s: the drive gain k_A at the start angle (rad/s of raise rate per unit valve
    command); max_rate_rad_s: the flow limit (rad/s); overtone_hz: the 2nd mode's frequency at
    the length and load (Hz; None: no overtone burst); ts_s: the cycle (s). Phases (s):
    rest_s at rest first; pairs x (step_s at +amplitude, decay_s at rest, step_s at -amplitude,
    decay_s at rest); burst_s of the burst, burst_decay_s at rest after it. step_amplitude: the
    steps' command (fraction of full valve) unless the rate limit is lower; rate_margin: the
    fraction of the flow limit the commanded rate may reach.
    """

    ka_rad_s: float
    max_rate_rad_s: float
    overtone_hz: float | None = None
    ts_s: float = TS_S
    rest_s: float = 2.0
    step_s: float = 1.0
    decay_s: float = 8.0
    pairs: int = 2
    burst_s: float = 6.0
    burst_decay_s: float = 3.0
    step_amplitude: float = 0.5
    rate_margin: float = 0.95

    def __post_init__(self) -> None:
        if not (self.ka_rad_s > 0.0 and self.max_rate_rad_s > 0.0 and self.ts_s > 0.0):
            raise ValueError(f"identification experiment: k_A {self.ka_rad_s!r} rad/s, the flow limit "
                             f"{self.max_rate_rad_s!r} rad/s and the cycle {self.ts_s!r} s must be positive")
        if self.overtone_hz is not None and not 0.0 < self.overtone_hz < 0.5 / self.ts_s:
            raise ValueError(f"identification experiment: the overtone {self.overtone_hz!r} Hz must lie between 0 and "
                             f"the cycle's Nyquist frequency {0.5 / self.ts_s:g} Hz")

    def amplitude_limit(self) -> float:
        """The largest command (fraction of full valve, <= 1, on the Q15 step) whose rate k_A |u|
        stays within ``rate_margin`` of the flow limit."""
        return min(1.0, math.floor(self.rate_margin * self.max_rate_rad_s / self.ka_rad_s / VALVE_STEP) * VALVE_STEP)

    def duration_s(self) -> float:
        """The experiment's length (s)."""
        return len(experiment_words(self)) * self.ts_s


def cycles(seconds: float, ts_s: float) -> int:
    """``seconds`` as a whole number of cycles of ``ts_s`` (s)."""
    return int(round(seconds / ts_s))


def valve_steps(amplitude: float = 0.5, pairs: int = 2, rest_s: float = 2.0, step_s: float = 1.0,
                decay_s: float = 8.0, ts_s: float = TS_S) -> list[float]:
    """The valve command per cycle (-1..1): ``rest_s`` (s) at rest, then ``pairs`` times
    (+amplitude for ``step_s``, rest for ``decay_s``, -amplitude for ``step_s``, rest for ``decay_s``)."""
    if not 0.0 < amplitude <= 1.0:
        raise ValueError(f"amplitude {amplitude!r} must be in (0, 1]")
    valve = [0.0] * cycles(rest_s, ts_s)
    for _ in range(pairs):
        for sign in (1.0, -1.0):
            valve += [sign * amplitude] * cycles(step_s, ts_s) + [0.0] * cycles(decay_s, ts_s)
    return valve


def valve_burst(freq_hz: float, amplitude: float = 0.5, burst_s: float = 3.0, decay_s: float = 3.0,
                ts_s: float = TS_S) -> list[float]:
    """A square wave of the valve at ``freq_hz`` (Hz) for ``burst_s`` (s; +-``amplitude``, starting
    up), then ``decay_s`` (s) at rest: energy at an overtone that steps barely excite."""
    wave = [amplitude if math.sin(2.0 * math.pi * freq_hz * (k * ts_s + 0.5 * ts_s)) >= 0.0 else -amplitude
            for k in range(cycles(burst_s, ts_s))]
    return wave + [0.0] * cycles(decay_s, ts_s)


def valve_words(valve: Iterable[float]) -> tuple[int, ...]:
    """The raw Valve_Command words of ``valve`` (fractions of full valve, -1..1): rounded to the
    Q15 step (half to even), saturated to the raw range."""
    low, high = VALVE_RAW
    return tuple(min(high, max(low, round(u / VALVE_STEP))) for u in valve)


def experiment_words(config: ExperimentConfig) -> tuple[int, ...]:
    """The experiment of ``config`` (module docstring) as raw Valve_Command words, one per cycle;
    the last word is 0."""
    limit = config.amplitude_limit()
    valve = valve_steps(min(config.step_amplitude, limit), config.pairs, config.rest_s, config.step_s,
                        config.decay_s, config.ts_s)
    if config.overtone_hz is not None:
        valve += valve_burst(config.overtone_hz, limit, config.burst_s, config.burst_decay_s, config.ts_s)
    return valve_words(valve)


#: IdentifyMode's phases: waiting for the deadman's release, armed (the next press starts the
#: experiment), running it, ramping to 0
WAIT_RELEASE: Final = "wait_release"
ARMED: Final = "armed"
RUNNING: Final = "running"
STOPPING: Final = "stopping"


class IdentifyMode:
    """The identification mode's logic, one :meth:`step` per cycle (module docstring).

    ``phase``: WAIT_RELEASE at start (a deadman held since power-up does not start it), ARMED,
    RUNNING, STOPPING; ``command``: the last raw word sent; ``runs``: experiments started;
    ``completed``: experiments that ran to their end.
    """

    def __init__(self) -> None:
        self.phase = WAIT_RELEASE
        self.command = 0
        self.runs = 0
        self.completed = 0
        self._words: Sequence[int] = ()
        self._index = 0

    def step(self, go: bool, deadman: bool, start: Callable[[], Sequence[int]]) -> int:
        """This cycle's raw valve word. ``go``: the experiment may run (deadman pressed, the
        ECU ready and without fault, the lever at rest); ``deadman``: the deadman is pressed;
        ``start()``: the experiment's words, asked for at the press that starts it."""
        if self.phase == WAIT_RELEASE and not deadman:
            self.phase = ARMED
        if self.phase == ARMED and go:
            self._words, self._index = start(), 0
            self.phase, self.runs = RUNNING, self.runs + 1
        if self.phase == RUNNING:
            if go and self._index < len(self._words):
                self.command = self._words[self._index]
                self._index += 1
                return self.command
            if self._index >= len(self._words):
                self.completed += 1
            self.phase = STOPPING
        if self.phase == STOPPING:
            self.command -= max(-RAMP_STEP, min(RAMP_STEP, self.command))
            if self.command == 0:
                self.phase = WAIT_RELEASE
        return self.command
