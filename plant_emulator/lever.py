"""Scripted operator: hand-lever position (-1..1, 1 = full up) and deadman switch over time.

A profile is a list of breakpoints (time, position, deadman). The position is linear
between breakpoints (two breakpoints at the same time make a step), the deadman holds
the value of the latest breakpoint; before the first and after the last breakpoint the
end values hold. Positions are quantized to the lever's raw step (0.001).

Named profiles (``NAMED_PROFILES``; times in s, deadman pressed from 0.5 s unless idle):
- ``paper_raise_65_71``: the paper's experiment at 53.2 m, from rest at 65 deg: full up
  from 1.0 s for 2.31 s, then rest until 20 s. The design controller cruises at about
  2.6 deg/s at these angles (0.9 k_A(phi), docs/controller.md): 2.31 s x 2.6 deg/s = 6 deg.
- ``paper_lower_71_65``: its mirror, full down for 2.31 s from rest at 71 deg.
- ``raise_full`` / ``lower_full``: full lever for 10 s (ramps of 0.2 s), rest until 25 s;
  suggested start 30 / 60 deg.
- ``idle``: lever at rest, deadman released, 10 s (the ECU stands by: no damping).
- ``hold``: lever at rest, deadman pressed, 10 s (the ECU is active and damps).
- ``overtone_rich``: ``overtone_burst`` at 1.53 Hz (the 2nd mode at 53.2 m with a full
  cage): two tapered bursts of full-lever reversals, to excite the overtone for
  observer tests; suggested start 40 deg. ``overtone_burst(f1)`` targets any length.
- ``identify``: for the ECU's identification mode (``--mode identify``): lever at rest, the
  deadman pressed from 0.5 s for ``IDENTIFY_HOLD_S`` (the experiment and a margin), then
  released, 1.5 s more; suggested start 60 deg.
"""
from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from plant_emulator.config import ConfigError, Field
from plant_emulator.sensors import to_raw

LEVER_POSITION_STEP = 0.001
#: the design controller's cruise at 65-71 deg: 0.9 k_A(phi), about 2.6 deg/s (docs/controller.md)
CRUISE_RATE_DEG_S = 2.6
#: the overtone_rich profile's frequency: f1 at 53.2 m with a full cage (derived)
OVERTONE_RICH_HZ = 1.53
#: the identify profile's deadman hold (s): the identification experiment at the ECU's default
#: phases, 47 s with the overtone burst (firmware_ref.identification), + 2 s margin
IDENTIFY_HOLD_S = 49.0


class LeverState(NamedTuple):
    """Lever position (-1..1, quantized), deadman pressed, and the raw position (int16, 0.001/LSB)."""

    position: float
    deadman: bool
    raw_position: int


@dataclass(frozen=True)
class LeverPoint:
    """A breakpoint: at ``t_us`` the lever is at ``position`` (-1..1) with the deadman as given."""

    t_us: int
    position: float
    deadman: bool


def _lever_state(position: float, deadman: bool) -> LeverState:
    """The state at ``position`` (-1..1), quantized to the raw step."""
    raw = to_raw(position, LEVER_POSITION_STEP, "lever")
    return LeverState(raw * LEVER_POSITION_STEP, deadman, raw)


class _Ramp(NamedTuple):
    """A segment whose position changes: from ``position`` at ``start_us`` by ``rise`` over ``span_us``."""

    start_us: int
    span_us: int
    position: float
    rise: float
    deadman: bool

    def at(self, t_us: int) -> LeverState:
        return _lever_state(self.position + (t_us - self.start_us) / self.span_us * self.rise, self.deadman)


class LeverProfile:
    """Piecewise-linear lever script; ``at(t_us)`` gives the lever state at a time (us)."""

    def __init__(self, name: str, points: Sequence[LeverPoint], duration_us: int | None = None,
                 start_angle_deg: float | None = None, description: str = "") -> None:
        if not points:
            raise ValueError(f"lever profile {name!r} needs at least one breakpoint")
        for index, point in enumerate(points):
            if not -1.0 <= point.position <= 1.0:
                raise ValueError(f"lever profile {name!r}: breakpoint {index} position {point.position!r} is outside -1..1")
            if index and point.t_us < points[index - 1].t_us:
                raise ValueError(f"lever profile {name!r}: breakpoint {index} at {point.t_us} us is earlier "
                                 f"than the one before; times must not decrease")
        self.name = name
        self.points = tuple(points)
        self.duration_us = points[-1].t_us if duration_us is None else duration_us
        self.start_angle_deg = start_angle_deg
        self.description = description
        self._times = [point.t_us for point in self.points]
        #: per interval of ``_times`` (before the first breakpoint, between two, after the
        #: last): the state where the position holds (start + fraction * 0 quantizes like the
        #: start), else the ramp
        self._intervals: list[LeverState | _Ramp] = [_lever_state(self.points[0].position, self.points[0].deadman)]
        for here, after in zip(self.points, self.points[1:]):
            rise = after.position - here.position
            self._intervals.append(_Ramp(here.t_us, after.t_us - here.t_us, here.position, rise, here.deadman) if rise
                                   else _lever_state(here.position, here.deadman))
        self._intervals.append(_lever_state(self.points[-1].position, self.points[-1].deadman))

    def at(self, t_us: int) -> LeverState:
        interval = self._intervals[bisect.bisect_right(self._times, t_us)]
        return interval if isinstance(interval, LeverState) else interval.at(t_us)


def _us(t_s: float) -> int:
    """``t_s`` seconds as whole microseconds, rounded half up."""
    return math.floor(t_s * 1e6 + 0.5)


def profile_from_seconds(name: str, points_s: Sequence[tuple[float, float, bool]], duration_s: float | None = None,
                         start_angle_deg: float | None = None, description: str = "") -> LeverProfile:
    """A profile through ``points_s`` (t in s, position -1..1, deadman), ``duration_s``
    long (s; None: until the last breakpoint); times rounded to whole microseconds."""
    points = [LeverPoint(_us(t), position, deadman) for t, position, deadman in points_s]
    return LeverProfile(name, points, None if duration_s is None else _us(duration_s), start_angle_deg, description)


def _paper_move(name: str, sign: float, start_angle_deg: float) -> Callable[[], LeverProfile]:
    """The paper's 2.31 s move (``sign`` 1: up, -1: down) from rest at ``start_angle_deg``."""
    def build() -> LeverProfile:
        hold_s = math.floor(6.0 / CRUISE_RATE_DEG_S * 100.0 + 0.5) / 100.0
        return profile_from_seconds(name,
                                    [(0.0, 0.0, False), (0.5, 0.0, True), (1.0, 0.0, True), (1.0, sign, True),
                                     (1.0 + hold_s, sign, True), (1.0 + hold_s, 0.0, True)],
                                    20.0, start_angle_deg, f"full lever {'up' if sign > 0 else 'down'} for "
                                    f"{hold_s:g} s from rest at {start_angle_deg:g} deg: 6 deg at "
                                    f"{CRUISE_RATE_DEG_S:g} deg/s (L = 53.2 m)")
    return build


def _full_move(name: str, sign: float, start_angle_deg: float) -> Callable[[], LeverProfile]:
    def build() -> LeverProfile:
        return profile_from_seconds(name,
                                    [(0.0, 0.0, False), (0.5, 0.0, True), (1.0, 0.0, True), (1.2, sign, True),
                                     (11.2, sign, True), (11.4, 0.0, True)],
                                    25.0, start_angle_deg, f"full lever {'up' if sign > 0 else 'down'} for 10 s")
    return build


def _idle() -> LeverProfile:
    return profile_from_seconds("idle", [(0.0, 0.0, False)], 10.0, None, "lever at rest, deadman released")


def _hold() -> LeverProfile:
    return profile_from_seconds("hold", [(0.0, 0.0, True)], 10.0, None, "lever at rest, deadman pressed")


def _identify() -> LeverProfile:
    release_s = 0.5 + IDENTIFY_HOLD_S
    return profile_from_seconds("identify", [(0.0, 0.0, False), (0.5, 0.0, True), (release_s, 0.0, False)],
                                release_s + 1.5, 60.0, f"lever at rest, deadman pressed for {IDENTIFY_HOLD_S:g} s "
                                "(the ECU's identification experiment), then released")


def overtone_burst(f1_hz: float, start_angle_deg: float = 40.0, cycles: int = 12, taper: int = 4,
                   bursts: int = 2, gap_s: float = 4.0) -> LeverProfile:
    """Full-lever square wave at ``f1_hz`` (the 2nd mode), rich in the overtone and poor
    in the fundamental, for observer tests.

    Half-length first and last segments keep the commanded position centred (no net
    move), and the amplitude ramps over ``taper`` cycles at both ends of each burst.
    """
    points = [LeverPoint(0, 0.0, False), LeverPoint(500_000, 0.0, True)]
    t_s, half_s = 1.0, 0.5 / f1_hz
    segments = 2 * cycles
    for _ in range(bursts):
        for index in range(segments + 1):
            envelope = min(1.0, (index + 0.5) / (2 * taper), (segments - index + 0.5) / (2 * taper))
            level = math.floor((1.0 if index % 2 == 0 else -1.0) * envelope * 1000.0 + 0.5) / 1000.0
            points += [LeverPoint(_us(t_s), points[-1].position, True), LeverPoint(_us(t_s), level, True)]
            t_s += half_s / 2 if index in (0, segments) else half_s
        points += [LeverPoint(_us(t_s), points[-1].position, True), LeverPoint(_us(t_s), 0.0, True)]
        t_s += gap_s
    return LeverProfile("overtone_burst", points, _us(t_s), start_angle_deg,
                        f"square wave at {f1_hz:.3f} Hz, tapered, {bursts} bursts")


def _overtone_rich() -> LeverProfile:
    return overtone_burst(OVERTONE_RICH_HZ)


NAMED_PROFILES: Mapping[str, Callable[[], LeverProfile]] = {
    "paper_raise_65_71": _paper_move("paper_raise_65_71", 1.0, 65.0),
    "paper_lower_71_65": _paper_move("paper_lower_71_65", -1.0, 71.0),
    "raise_full": _full_move("raise_full", 1.0, 30.0),
    "lower_full": _full_move("lower_full", -1.0, 60.0),
    "idle": _idle,
    "hold": _hold,
    "overtone_rich": _overtone_rich,
    "identify": _identify,
}


def named_profile(name: str) -> LeverProfile:
    """The named lever profile; ValueError listing the names if unknown."""
    if name not in NAMED_PROFILES:
        raise ValueError(f"unknown lever profile {name!r}; choose one of {', '.join(NAMED_PROFILES)}")
    return NAMED_PROFILES[name]()


#: Keys of a scenario's lever table (combine with config.prefixed("lever", LEVER_SCHEMA)).
LEVER_SCHEMA: dict[str, Field] = {
    "profile": Field(str, choices=tuple(NAMED_PROFILES)),
    "segments": Field(list, min=1, max=100_000, item={
        "t_s": Field(float, min=0.0, required=True),
        "position": Field(float, min=-1.0, max=1.0, required=True),
        "deadman": Field(bool, default=True),
    }),
    "duration_s": Field(float, min=0.0, exclusive_min=True),
    "start_angle_deg": Field(float, min=-90.0, max=90.0),
}


def lever_profile_from_config(values: Mapping[str, Any], source: str, prefix: str = "lever") -> LeverProfile:
    """Build the profile from checked config values (keys ``{prefix}.profile`` etc.).

    Either ``profile`` names a built-in profile or ``segments`` lists breakpoints; raises
    ConfigError naming ``source`` and the key otherwise.
    """
    name, segments = values.get(f"{prefix}.profile"), values.get(f"{prefix}.segments")
    duration_s, start_angle = values.get(f"{prefix}.duration_s"), values.get(f"{prefix}.start_angle_deg")
    if name is not None and segments is None:
        profile = named_profile(name)
        if duration_s is None and start_angle is None:
            return profile
        return LeverProfile(profile.name, profile.points,
                            profile.duration_us if duration_s is None else _us(duration_s),
                            profile.start_angle_deg if start_angle is None else start_angle, profile.description)
    if segments is None or name is not None:
        raise ConfigError(f"{source}: give exactly one of {prefix}.profile (one of {', '.join(NAMED_PROFILES)}) "
                          f"or {prefix}.segments (breakpoints t_s, position, deadman)")
    for index in range(1, len(segments)):
        if segments[index]["t_s"] < segments[index - 1]["t_s"]:
            raise ConfigError(f"{source}: {prefix}.segments[{index}].t_s = {segments[index]['t_s']:g} is earlier "
                              f"than the segment before ({segments[index - 1]['t_s']:g}); times must not decrease")
    points = [LeverPoint(_us(s["t_s"]), s["position"], s["deadman"]) for s in segments]
    return LeverProfile("scenario", points, None if duration_s is None else _us(duration_s), start_angle,
                        f"scripted in {source}")
