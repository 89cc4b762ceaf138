"""Scripted changes laid over a closed-loop recording of the controller's inputs:
per-cycle changes (``Change``), events over a cycle range, the fault-episode blocks
and the lever profiles (steps between breakpoints) they run under.

Times are in s (``cycle_time_s``) or whole cycles of ``TS_US`` microseconds; raw input
values are the bus integers of ``qformats.INPUTS`` (e.g. length in mm).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from firmware_ref.fixed.cycle import Inputs
from firmware_ref.period import TS_US

if TYPE_CHECKING:  # the closed-loop modules take a second to import: only the cases need them
    from plant_emulator.lever import LeverProfile

#: (actual inputs from the plant, inputs so far this cycle, inputs given last cycle) -> inputs
Change = Callable[[Inputs, Inputs, Inputs], Inputs]


def set_to(**values: int) -> Change:
    """The given inputs set to fixed values."""
    return lambda actual, current, previous: current._replace(**values)


def step_from_previous(name: str, delta: int) -> Change:
    """``name`` = last cycle's value + ``delta`` (a jump of exactly ``delta``)."""
    return lambda actual, current, previous: current._replace(**{name: getattr(previous, name) + delta})


def toward(name: str, target: int | None, max_step: int) -> Change:
    """``name`` moves from last cycle's value toward ``target`` (None: the plant's value)
    by at most ``max_step`` per cycle (below the jump limits)."""
    def change(actual: Inputs, current: Inputs, previous: Inputs) -> Inputs:
        goal = getattr(actual, name) if target is None else target
        last = getattr(previous, name)
        return current._replace(**{name: last + max(-max_step, min(max_step, goal - last))})
    return change


@dataclass(frozen=True)
class Event:
    """A change applied from cycle ``first`` to ``last`` (inclusive)."""

    first: int
    last: int
    change: Change


class Script:
    """Applies the events to each recorded cycle, in list order."""

    def __init__(self, events: Sequence[Event]) -> None:
        self.events = tuple(events)
        self.previous: Inputs | None = None

    def __call__(self, k: int, actual: Inputs) -> Inputs:
        """The inputs cycle ``k`` is given, from the plant's ``actual`` ones."""
        current = actual
        for event in self.events:
            if event.first <= k <= event.last:
                current = event.change(actual, current, self.previous or actual)
        self.previous = current
        return current


@dataclass(frozen=True)
class Episode:
    """One fault episode of BLOCK_CYCLES cycles: deadman pressed at its start, the lever
    at ``lever`` from +5 to +40, the deadman released at +45 (``lever`` 0: the deadman
    stays released, the episode runs in STANDBY); ``events`` at cycles relative to the
    start. The cycle recovers (100 clean cycles, valve at 0) before the next episode."""

    events: tuple[tuple[int, int, Change], ...]
    lever: float = 1.0


BLOCK_CYCLES = 170
LEAD_CYCLES = 60  # deadman released: INIT -> STANDBY before the first episode


def episode_blocks(episodes: Sequence[Episode], block_cycles: int = BLOCK_CYCLES
                   ) -> tuple[list[tuple[float, float, bool]], list[Event], int]:
    """Lever breakpoints (t_s, position, deadman), events and the cycle count."""
    points = [(0.0, 0.0, False)]
    events: list[Event] = []
    for index, episode in enumerate(episodes):
        start = LEAD_CYCLES + index * block_cycles
        pressed = episode.lever != 0.0
        points += [(cycle_time_s(start), 0.0, pressed), (cycle_time_s(start + 5), episode.lever, pressed),
                   (cycle_time_s(start + 40), 0.0, pressed), (cycle_time_s(start + 45), 0.0, False)]
        events += [Event(start + first, start + last, change) for first, last, change in episode.events]
    return held_steps(points), events, LEAD_CYCLES + len(episodes) * block_cycles


def cycle_time_s(k: int) -> float:
    """Time of cycle ``k`` in s."""
    return k * TS_US * 1e-6


def held_steps(points: Sequence[tuple[float, float, bool]]) -> list[tuple[float, float, bool]]:
    """Breakpoints held until the next one (steps, not ramps)."""
    held = [points[0]]
    for t_s, position, deadman in points[1:]:
        held += [(t_s, held[-1][1], held[-1][2]), (t_s, position, deadman)]
    return held


def lever_profile(points: Sequence[tuple[float, float, bool]], name: str, duration_s: float | None = None) -> LeverProfile:
    """A lever profile through ``points`` (t_s, position, deadman)."""
    from plant_emulator.lever import profile_from_seconds

    return profile_from_seconds(name, points, duration_s)


def lever_move(t_on: float, t_off: float, position: float, duration_s: float, name: str,
               release_s: float | None = None, press_s: float | None = None) -> LeverProfile:
    """Deadman pressed from 0.5 s, the lever at ``position`` from ``t_on`` to ``t_off``;
    optionally the deadman released at ``release_s`` and pressed again at ``press_s``."""
    points = [(0.0, 0.0, False), (0.5, 0.0, True), (t_on, position, True), (t_off, 0.0, True)]
    if release_s is not None:
        points.append((release_s, position if release_s < t_off else 0.0, False))
    if press_s is not None:
        points.append((press_s, position if press_s < t_off else 0.0, True))
    return lever_profile(held_steps(sorted(points, key=lambda point: point[0])), name, duration_s)



def schedule_walk(start_length: int) -> tuple[list[Event], int]:
    """Length through every breakpoint of the schedule grid (at it, 1 mm either side,
    half-way to the next), below and beyond the grid, at most 250 mm per cycle from
    ``start_length`` (mm); the load stepping through its breakpoints, between them and
    beyond the grid; then back to the plant's values. Returns the events and the cycle
    after the last one."""
    from firmware_ref.generated.fixed_schedule import LENGTH_AXIS, LOAD_AXIS

    origin, shift, points = LENGTH_AXIS
    targets = [10_000]
    for index in range(points):
        node = origin + (index << shift)
        targets += [node - 1, node, node + 1] + ([node + (1 << (shift - 1))] if index < points - 1 else [])
    targets.append(56_000)
    load_origin, load_shift, load_points = LOAD_AXIS
    nodes = [load_origin + (index << load_shift) for index in range(load_points)]
    half = 1 << (load_shift - 1)
    loads = [nodes[0], nodes[1], nodes[0] + half, nodes[2], nodes[-1], nodes[-1] + 1, 4500, nodes[1] + half]
    events, k, length = [], 20, start_length
    for index, target in enumerate(targets):
        cycles = -(-abs(target - length) // 250) + 2  # ramp, then held for two cycles
        events += [Event(k, k + cycles - 1, toward("length", target, 250)),
                   Event(k, k + cycles - 1, set_to(load=loads[index % len(loads)]))]
        k, length = k + cycles, target
    back = -(-abs(start_length - length) // 250) + 10
    events += [Event(k, k + back, toward("length", None, 250)), Event(k, k + back, toward("load", None, 1000))]
    return events, k + back + 1

