"""Trajectory generator: hand-lever velocity command -> flat-output reference.

The reference y~ (rad, the cage angle phi_A + v/L_eff) is the lever's velocity
command passed through three moving averages of 2.56, 0.32 and 0.32 s, taken in
continuous time on the zero-order-held command. Its fourth derivative (snap) is
then constant over every control cycle and equals a signed sum of eight past
commands, so the whole chain is kept in exact integers:

- ``w_k``: velocity command in raw steps (0.001 of V), after the deadman, the
  acceleration clip and the end-stop clip;
- ``D_k = w_k - w_{k-32} - w_{k-32} + w_{k-64} - w_{k-256} + w_{k-288} + w_{k-288}
  - w_{k-320}`` (the three box derivatives), snap on [t_k, t_k + Ts) = ``c D_k``;
- jerk, acceleration, velocity and position are the exact polynomial integrals of
  that piecewise-constant snap, held as integers scaled by ``c Ts``, ``c Ts^2/2``,
  ``c Ts^3/6`` and ``c Ts^4/24`` (``c = cruise / (1000 T1 T2 T3)``).

So the reference is the exact sample of a C^3 trajectory, its derivatives are
mutually consistent, it is exactly at rest (all integers zero) once the lever has
been idle for 3.20 s, and it never drifts. The moving averages conserve the
command's integral: the position the reference comes to rest at (the *committed*
position) is known the moment a command enters, and the command is clipped so that
it stays inside the end stops minus a margin.

Limits (cruise rate V at full lever): velocity V; acceleration V / 2.56 s (the command
may change by at most one full lever within 2.56 s, so a reversal passes through
zero); jerk V / (2.56 s * 0.32 s) and snap (the flat output's fourth derivative,
piecewise constant) V / (2.56 s * 0.32 s * 0.32 s) from or to rest, at most 2x and 4x
those when the command changes direction within the windows.

The windows are powers of two cycles, so the fixed-point twin divides by
N1 N2 N3 = 2^18 with a shift. They set the trade-off between sway and delay: the
controlled sway follows the reference's acceleration, at most V / T1 (1.0 deg/s^2 at
the paper's move), which keeps the peak sway of the paper's move below 19 % of the
uncontrolled one over 12..53.2 m and every load, with the cage about 1.6 s behind the
lever's ideal angle (measured: docs/controller.md, section 2, "Why these windows").
"""
from __future__ import annotations

import math
from typing import NamedTuple

from firmware_ref.period import TS_S  # the control cycle, s (also read from here)

#: moving-average windows in cycles (2.56, 0.32, 0.32 s): powers of two (measured choice,
#: docs/controller.md section 2)
WINDOWS = (256, 32, 32)
_N1, _N2, _N3 = WINDOWS
#: raw lever steps per full lever
LEVER_FULL_RAW = 1000

_HISTORY = sum(WINDOWS) + 1  # commands kept: w_k .. w_{k-320}


class Reference(NamedTuple):
    """One cycle's reference at t_k: ``z = (y, dy, ddy, dddy)`` in rad, rad/s,
    rad/s^2, rad/s^3 and ``nu`` = snap (rad/s^4) held over [t_k, t_k + Ts).
    ``z_mid``: the same at t_k + Ts/2, where a zero-order-held feedforward is exact
    to second order."""

    z: tuple[float, float, float, float]
    z_mid: tuple[float, float, float, float]
    nu: float
    at_rest: bool
    command_raw: int  # velocity command after all clips (0.001 of the cruise rate)


class TrajectoryGenerator:
    """Velocity command -> reference, one call per 10 ms cycle. Pure, deterministic.

    ``cruise_rad_s``: reference velocity V at a full command (rad/s). ``angle_min_rad``,
    ``angle_max_rad``: the window the committed position must stay in (end stops
    minus the margin, rad). The generator starts at rest at the first measured
    angle and re-anchors to the measured angle whenever it is at rest, so a
    mismatch between the plant and the design model never accumulates.
    """

    def __init__(self, cruise_rad_s: float, angle_min_rad: float, angle_max_rad: float) -> None:
        if not cruise_rad_s > 0.0:
            raise ValueError(f"cruise rate must be > 0 rad/s, got {cruise_rad_s!r}")
        if not angle_min_rad < angle_max_rad:
            raise ValueError(
                f"angle window is empty: min {angle_min_rad!r} rad >= max {angle_max_rad!r} rad"
            )
        t1, t2, t3 = (n * TS_S for n in WINDOWS)
        self._snap_per_d = cruise_rad_s / (LEVER_FULL_RAW * t1 * t2 * t3)
        self._jerk_scale = self._snap_per_d * TS_S
        self._accel_scale = self._snap_per_d * TS_S**2 / 2.0
        self._vel_scale = self._snap_per_d * TS_S**3 / 6.0
        self._pos_scale = self._snap_per_d * TS_S**4 / 24.0
        self._step_rad = cruise_rad_s * TS_S / LEVER_FULL_RAW  # committed rad per raw step
        self._angle_min = angle_min_rad
        self._angle_max = angle_max_rad
        self._history: list[int] = []  # ring buffer of w
        self._head = 0
        self._idle_cycles = 0  # consecutive zero commands (>= _HISTORY: at rest)
        self._jerk = self._accel = self._vel = self._pos = 0  # reference counts
        self.reset()
        self._anchor_rad = 0.0
        self._committed = 0  # sum of w since the anchor
        self._committed_lo = self._committed_hi = 0

    @property
    def at_rest(self) -> bool:
        """True when every derivative of the reference is exactly zero."""
        return self._idle_cycles >= _HISTORY

    def committed_position_rad(self) -> float:
        """Angle (rad) the reference comes to rest at if the lever is released now."""
        return self._anchor_rad + self._step_rad * self._committed

    def step(self, command_raw: int, measured_angle_rad: float) -> Reference:
        """Advance one cycle. ``command_raw``: velocity command in 0.001 of the cruise
        rate (the lever with the deadman applied: released means 0), clipped to
        +-1000. ``measured_angle_rad``: encoder angle, used only while at rest."""
        if self.at_rest:
            self._anchor(measured_angle_rad)
        head = self._head = (self._head + 1) % _HISTORY
        history = self._history
        window_ago = history[head - _N1]
        w = max(-LEVER_FULL_RAW, min(LEVER_FULL_RAW, command_raw))
        w = max(window_ago - LEVER_FULL_RAW, min(window_ago + LEVER_FULL_RAW, w))  # acceleration limit
        w = self._clip(w)
        self._committed += w
        self._idle_cycles = self._idle_cycles + 1 if w == 0 else 0
        history[head] = w
        # the three box derivatives: taps a*N1 + b*N2 + c*N3, sign (-1)^(a+b+c);
        # a negative index wraps the ring
        d = (w - history[head - _N3] - history[head - _N2] + history[head - _N2 - _N3] - history[head - _N1]
             + history[head - _N1 - _N3] + history[head - _N1 - _N2] - history[head - _N1 - _N2 - _N3])

        jerk, accel, vel, pos = self._jerk, self._accel, self._vel, self._pos
        # at t_k + Ts/2: the integrals over half a cycle, in the same integer units
        mid_jerk, mid_accel = 2 * jerk + d, 4 * accel + 4 * jerk + d
        mid_vel, mid_pos = 8 * vel + 12 * accel + 6 * jerk + d, 16 * pos + 32 * vel + 24 * accel + 8 * jerk + d
        reference = Reference(
            z=(
                self._anchor_rad + self._pos_scale * pos,
                self._vel_scale * vel,
                self._accel_scale * accel,
                self._jerk_scale * jerk,
            ),
            z_mid=(
                self._anchor_rad + self._pos_scale / 16 * mid_pos,
                self._vel_scale / 8 * mid_vel,
                self._accel_scale / 4 * mid_accel,
                self._jerk_scale / 2 * mid_jerk,
            ),
            nu=self._snap_per_d * d,
            at_rest=d == 0 and self._vel == 0 and self._accel == 0 and self._jerk == 0,
            command_raw=w,
        )
        self._pos = pos + 4 * vel + 6 * accel + 4 * jerk + d
        self._vel = vel + 3 * accel + 3 * jerk + d
        self._accel = accel + 2 * jerk + d
        self._jerk = jerk + d
        return reference

    def reset(self) -> None:
        """Back to rest: the command history and every derivative zero; the next
        ``step`` anchors at its measured angle (the firmware's STANDBY -> ACTIVE)."""
        self._history = [0] * _HISTORY
        self._head = 0
        self._idle_cycles = _HISTORY
        self._jerk = self._accel = self._vel = self._pos = 0

    def _anchor(self, angle_rad: float) -> None:
        self._anchor_rad = angle_rad
        self._pos = 0
        self._committed = 0
        self._committed_lo = math.ceil((self._angle_min - angle_rad) / self._step_rad)
        self._committed_hi = math.floor((self._angle_max - angle_rad) / self._step_rad)

    def _clip(self, w: int) -> int:
        """Clip w so the committed position stays in the window; from outside the
        window only moves back towards it are allowed."""
        room_down = min(0, self._committed_lo - self._committed)
        room_up = max(0, self._committed_hi - self._committed)
        return max(room_down, min(room_up, w))
