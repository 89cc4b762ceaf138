"""The controller's vector cases (``cases(seed)``, listed in docs/c_twin.md): closed-loop
runs of the plant emulator with the Python fixed-point cycle (tools/core/loop.py),
recorded as the raw inputs the cycle saw, with scripted changes on top (script.py) for
faults, schedule breakpoints and saturation. The seed sets the plant's sensor noise;
same seed, same bytes."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from firmware_ref.fixed.cycle import Inputs
from tools.vectors.controller.script import (
    Change, Episode, Event, Script, cycle_time_s, episode_blocks, held_steps, lever_move, lever_profile,
    schedule_walk, set_to, step_from_previous, toward,
)
from tools.vectors.spec import Case

if TYPE_CHECKING:
    from plant_emulator.lever import LeverProfile


@dataclass(frozen=True)
class _Run:
    """A case: a closed-loop scenario (tools.core.scenario.Scenario's fields but the seed),
    optionally with scripted changes."""

    name: str
    description: str
    scenario: Mapping[str, Any]  # keyword arguments of Scenario
    events: tuple[Event, ...] = ()

    def case(self, seed: int) -> Case:
        from tools.core.loop import LAWS, OBSERVERS, simulate_fixed
        from tools.core.scenario import Scenario

        scenario = Scenario(**self.scenario, seed=seed)
        script = Script(self.events)
        recorded: list[tuple[int, ...]] = []

        def record(k: int, actual: Inputs) -> Inputs:
            inputs = script(k, actual)
            recorded.append(tuple(inputs))
            return inputs

        simulate_fixed(scenario, tamper=record)
        return Case(self.name, self.description,
                    {"law": LAWS[scenario.mode], "observer": OBSERVERS[scenario.observer]}, recorded)


def _stale(name: str, cycles: int) -> tuple[int, int, Change]:
    """The frame ``name`` not fresh for ``cycles`` cycles from +30 (fault if > 3)."""
    return (30, 29 + cycles, set_to(**{f"{name}_fresh": 0}))


def _fault_stale() -> _Run:
    frames = ("lever", "angle", "strain", "gyro", "length_load")
    episodes = [Episode(((10, 12, set_to(**{f"{frame}_fresh": 0})),  # 3 cycles: held, no fault
                          _stale(frame, 5)), 1.0 if index % 2 == 0 else -1.0)
                for index, frame in enumerate(frames)]
    episodes += [
        # a second cause while in FAULT joins fault_code; a stale frame during the
        # recovery count restarts it
        Episode((_stale("gyro", 6), (33, 40, set_to(strain_fresh=0)), (60, 64, set_to(angle_fresh=0)))),
        Episode((_stale("strain", 4),), 0.0),  # in STANDBY
    ]
    points, events, cycles = episode_blocks(episodes)
    power_up = [Event(0, 5, set_to(length_load_fresh=0)), Event(0, 2, set_to(lever_fresh=0)),
                Event(3, 8, set_to(gyro_fresh=0))]  # INIT with causes: estimators restart
    return _Run("fault_stale", "every frame stale below the limit (3 cycles, held) and beyond it (fault), "
                "during a move; a second cause in FAULT, a stale frame during recovery, a fault in STANDBY; "
                "frames missing at power-up (INIT); recovery to STANDBY after each",
                dict(length_m=53.2, payload_kg=300.0, lever=lever_profile(points, "fault_stale"),
                     start_angle_deg=60.0, duration_s=cycle_time_s(cycles)), tuple(power_up + events))


def _fault_range() -> _Run:
    episodes = [
        Episode(((10, 10, set_to(lever=1000)), (30, 31, set_to(lever=1001)))),
        Episode(((10, 10, set_to(lever=-1000)), (30, 31, set_to(lever=-1001))), -1.0),
        Episode(((10, 10, set_to(strain=300_000)), (11, 11, set_to(strain=-300_000)), (30, 30, set_to(strain=300_001)))),
        Episode(((30, 30, set_to(strain=-300_001)),), 0.0),  # in STANDBY
        Episode(((10, 10, set_to(gyro=30_000)), (11, 11, set_to(gyro=-30_000)), (30, 31, set_to(gyro=30_001)))),
        Episode(((30, 30, set_to(gyro=-30_001)),), -1.0),
        Episode(((5, 29, toward("angle", 78_000, 400)), (30, 30, set_to(angle=78_001)),
                  (31, 60, toward("angle", None, 400)))),
        Episode(((10, 24, toward("length", 56_000, 200)), (25, 30, set_to(length=56_000)),
                  (31, 31, set_to(length=56_001)), (32, 60, toward("length", None, 200))), -1.0),
        Episode(((10, 29, toward("load", 5_000, 1000)), (30, 31, set_to(load=5_001)),
                  (32, 60, toward("load", None, 1000)))),
    ]
    points, events, cycles = episode_blocks(episodes)
    return _Run("fault_range", "every input at its plausible limit (no fault) and one LSB beyond it (fault), "
                "during a move or in STANDBY; angle, length and load ramped there below the jump limits; "
                "recovery after each",
                dict(length_m=53.2, payload_kg=250.0, lever=lever_profile(points, "fault_range"),
                     start_angle_deg=70.0, duration_s=cycle_time_s(cycles)), tuple(events))


def _fault_jump() -> _Run:
    episodes = [
        Episode(((10, 10, step_from_previous("angle", 500)), (11, 29, toward("angle", None, 400)),
                  (30, 30, step_from_previous("angle", 501)), (31, 60, toward("angle", None, 400)))),
        Episode(((10, 10, step_from_previous("angle", -500)), (11, 29, toward("angle", None, 400)),
                  (30, 30, step_from_previous("angle", -501)), (31, 60, toward("angle", None, 400))), -1.0),
        Episode(((10, 10, step_from_previous("length", 250)), (11, 29, toward("length", None, 200)),
                  (30, 30, step_from_previous("length", 251)), (31, 60, toward("length", None, 200)))),
        Episode(((10, 10, step_from_previous("length", -250)), (11, 29, toward("length", None, 200)),
                  (30, 30, step_from_previous("length", -251)), (31, 60, toward("length", None, 200))), -1.0),
        Episode(((5, 9, toward("load", 500, 1000)), (10, 10, step_from_previous("load", 4000)),
                  (11, 24, toward("load", 700, 1000)), (25, 29, set_to(load=700)),
                  (30, 30, step_from_previous("load", 4001)), (31, 60, toward("load", None, 1000)))),
        Episode(((5, 9, toward("load", 4900, 1000)), (10, 10, step_from_previous("load", -4000)),
                  (11, 24, toward("load", 4800, 1000)), (25, 29, set_to(load=4800)),
                  (30, 30, step_from_previous("load", -4001)), (31, 60, toward("load", None, 1000))), -1.0),
        Episode(((5, 30, toward("angle", -15_001, 400)), (31, 60, toward("angle", None, 400)))),
    ]
    points, events, cycles = episode_blocks(episodes)
    return _Run("fault_jump", "angle, length and load jumping by exactly their limit (no fault) and one more "
                "(fault), both ways; the angle ramped below its plausible range from -7 deg; recovery after each",
                dict(length_m=40.0, payload_kg=200.0, lever=lever_profile(points, "fault_jump"),
                     start_angle_deg=-7.0, duration_s=cycle_time_s(cycles)), tuple(events))


def _saturation() -> _Run:
    episodes = [
        Episode(((30, 39, set_to(strain=(1 << 23) - 1)), (40, 49, set_to(strain=-(1 << 23))),
                  (50, 59, set_to(gyro=(1 << 15) - 1)), (60, 69, set_to(gyro=-(1 << 15))))),
        Episode(((30, 30, set_to(lever=-(1 << 15))), (31, 31, set_to(lever=(1 << 15) - 1)),
                  (32, 36, set_to(angle=(1 << 19) - 1)), (37, 41, set_to(angle=-(1 << 19))),
                  (42, 46, set_to(length=0, load=(1 << 16) - 1)), (47, 51, set_to(length=(1 << 16) - 1, load=0)))),
    ]
    points, events, cycles = episode_blocks(episodes, 250)
    return _Run("saturation", "extreme raw words during a move: strain at both ends of its word "
                "(strain_deflection saturates every cycle), gyro at both ends, then lever, angle, length and "
                "load at their word limits (schedule clamped); recovery after each",
                dict(length_m=53.2, payload_kg=300.0, lever=lever_profile(points, "saturation"),
                     start_angle_deg=60.0, duration_s=cycle_time_s(cycles)), tuple(events))


def _rest_pressed() -> LeverProfile:
    """The lever at 0, the deadman pressed from 0.5 s on (ACTIVE at rest)."""
    return lever_profile([(0.0, 0.0, False), (0.5, 0.0, False), (0.5, 0.0, True)], "rest_pressed")


def _rate_limit() -> _Run:
    """The strain and gyro words at their plausible limits (no fault) at 72 deg, the deadman
    pressed and the lever at 0: the observer's residual drives the feedback to a full valve
    of either sign, where k_A(72 deg) > max rate / full valve."""
    strain, gyro = 300_000, 30_000  # LADDER_MAX_STRAIN, LADDER_MAX_GYRO: in range
    events = (Event(100, 139, set_to(strain=strain)), Event(140, 179, set_to(strain=-strain)),
              Event(400, 439, set_to(gyro=gyro)), Event(440, 479, set_to(gyro=-gyro)))
    return _Run("rate_limit", "strain, then gyro, at + and - their plausible limits at 72 deg, deadman pressed, "
                "lever at 0: full valve both ways at an angle where |k_A u| exceeds the max rate (rate limit "
                "and its sign)",
                dict(start_angle_deg=72.0, lever=_rest_pressed(), duration_s=8.0), events)


def _fault_deadman_held() -> _Run:
    """A stale strain frame mid-move with the deadman held through and beyond the recovery
    count: FAULT waits for the release, then STANDBY."""
    points = held_steps([(0.0, 0.0, False), (0.5, 0.0, True), (1.0, 1.0, True), (2.0, 0.0, True),
                         (5.0, 0.0, False), (7.0, 0.0, False)])
    stale_from = round(1.5 / cycle_time_s(1))
    return _Run("fault_deadman_held", "a fault mid-move with the deadman held for 3 s after it: the recovery "
                "count completes but FAULT holds until the deadman is released",
                dict(length_m=45.0, payload_kg=200.0, start_angle_deg=40.0, duration_s=7.0,
                     lever=lever_profile(points, "fault_deadman_held")),
                (Event(stale_from, stale_from + 5, set_to(strain_fresh=0)),))


def _reference_pulses() -> _Run:
    """Short lever pulses at 72 deg, where the cruise fraction is 0.9 and the committed
    command w = round(0.9 lever): w = +1, then -1 195 cycles later, makes the reference's
    velocity 0 exactly with its acceleration not 0; w = -2, +7, -11 on three cycles in a
    row (lever -2, 8, -12) makes velocity and acceleration 0 with the jerk not 0. Neither
    is at rest although snap and velocity are 0."""
    first = round(2.0 / cycle_time_s(1))
    second = first + 600  # after the first pair's response (N1 + N2 + N3 cycles) and the re-anchoring
    return _Run("reference_pulses", "lever pulses at 72 deg: the reference velocity exactly 0 with acceleration "
                "not 0, then velocity and acceleration 0 with jerk not 0 (neither at rest)",
                dict(start_angle_deg=72.0, lever=_rest_pressed(), duration_s=10.0),
                (Event(first, first, set_to(lever=1)), Event(first + 195, first + 195, set_to(lever=-1)),
                 Event(second, second, set_to(lever=-2)), Event(second + 1, second + 1, set_to(lever=8)),
                 Event(second + 2, second + 2, set_to(lever=-12))))


def _episodes(name: str, description: str, episodes: list[Episode], **scenario: Any) -> _Run:
    """A case of fault episodes (script.episode_blocks) in the scenario ``scenario``."""
    points, events, cycles = episode_blocks(episodes)
    return _Run(name, description, dict(scenario, lever=lever_profile(points, name), duration_s=cycle_time_s(cycles)),
                tuple(events))


def _when_pressed(change: Change) -> Change:
    """``change`` on the cycle the deadman goes from released to pressed only."""
    def pressed(actual: Inputs, current: Inputs, previous: Inputs) -> Inputs:
        return change(actual, current, previous) if current.deadman and not previous.deadman else current
    return pressed


def _press_edges() -> _Run:
    """Episodes during moves: a cause on the very cycle the deadman is pressed (STANDBY must
    fault, not go ACTIVE); the lever frame stale for 2 cycles with its deadman bit released
    (held: still ACTIVE); one cycle of an extreme strain word in either sign during a move
    either way; the lever word at its maximum for one cycle (the command beyond full scale,
    clipped); the strain at its plausible limit for 32 cycles in the move's direction (the
    feedback saturates with the feedforward of the same sign: their sum saturates)."""
    extreme = ((1 << 23) - 1, -(1 << 23))
    episodes = [Episode(((0, 5, _when_pressed(set_to(strain=300_001))),)),
                Episode(((20, 21, set_to(lever_fresh=0, deadman=0)),), -1.0)]
    episodes += [Episode(((20, 20, set_to(strain=strain)),), direction)
                 for direction in (1.0, -1.0) for strain in extreme]
    episodes += [Episode(((20, 20, set_to(lever=(1 << 15) - 1)),)),
                 Episode(((8, 39, set_to(strain=300_000)),)), Episode(((8, 39, set_to(strain=-300_000)),), -1.0)]
    return _episodes("press_edges", "a cause on the deadman's press cycle, the lever frame stale with its deadman "
                     "bit released, one extreme strain word of either sign while moving either way, the lever word "
                     "at its maximum while moving, the strain at its limit while moving (feedback and feedforward "
                     "saturated)", episodes, length_m=45.0, payload_kg=200.0, start_angle_deg=30.0)


def _valve_clamp() -> _Run:
    """The strain at + and - its plausible limit at 10 deg, deadman pressed, lever at 0: the
    feedback asks for more than a full valve where k_A is small enough that the rate limit
    does not apply, so the valve clamp alone holds the command."""
    events = tuple(Event(first, first + 39, set_to(strain=strain))
                   for first, strain in ((100, 300_000), (200, -300_000)))
    return _Run("valve_clamp", "strain at + and - its plausible limit at 10 deg, deadman pressed, lever at 0: "
                "full valve both ways held by the valve clamp, below the rate limit",
                dict(start_angle_deg=10.0, lever=_rest_pressed(), duration_s=3.0), events)


def _ring_wrap_fault() -> _Run:
    """A long full-lever move: the ring's first slot is written again 512 cycles after the
    press, with the move's command; a fault 40 cycles later resets the reference, which
    must clear every slot, the first included."""
    stale_from = 600
    return _Run("ring_wrap_fault", "a full-lever move past one turn of the trajectory ring, then a fault (stale "
                "strain) that resets the reference: every ring slot cleared",
                dict(length_m=30.0, payload_kg=100.0, start_angle_deg=30.0, duration_s=7.0,
                     lever=lever_move(1.0, 7.0, 1.0, 7.0, "up_6s")),
                (Event(stale_from, stale_from + 4, set_to(strain_fresh=0)),))


def _law_off_edges() -> _Run:
    """Law off at -5 deg, full lever down: a fault mid-move (the restart clears the ramped
    command); the angle brought to exactly the window's lower edge (-11 deg) with the lever
    down (the command stops there)."""
    edge = -11_000  # LADDER_ANGLE_WINDOW[0] / 2^8, mdeg
    episodes = [Episode((_stale("strain", 5),), -1.0),
                Episode(((1, 20, toward("angle", edge, 400)), (21, 35, set_to(angle=edge)),
                         (36, 90, toward("angle", None, 400))), -1.0)]
    return _episodes("law_off_edges", "law off at -5 deg, full lever down: a fault mid-move (the ramped command "
                     "restarted), the angle exactly at the window's lower edge (the command stopped)", episodes,
                     length_m=20.0, payload_kg=100.0, mode="off", start_angle_deg=-5.0)


def _law_off_encoder_low() -> _Run:
    """Law off, full lever down from 72 deg with the encoder's angle brought down to 5 deg
    (490 mdeg a cycle, below the jump limit) while the reference is still high: the ramped
    command is the cruise fraction at the reference (about 0.8) over k_A at the encoder's
    angle (small), more than a full valve, below the rate limit: the valve clamp holds it."""
    return _Run("law_off_encoder_low", "law off, full lever down from 72 deg, the encoder angle brought down "
                "to 5 deg: the ramped command passes a full valve (the clamp), below the rate limit",
                dict(mode="off", start_angle_deg=72.0, duration_s=4.5,
                     lever=lever_move(1.0, 4.0, -1.0, 4.5, "down_3s")),
                (Event(100, 400, toward("angle", 5_000, 490)),))


def _held_angle(first: int, last: int, angle: int) -> tuple[Event, ...]:
    """The encoder angle brought to ``angle`` (mdeg, 400 a cycle) from ``first`` - 20, held
    there from ``first`` to ``last``, then back to the plant's value."""
    return (Event(first - 20, first - 1, toward("angle", angle, 400)), Event(first, last, set_to(angle=angle)),
            Event(last + 1, last + 40, toward("angle", None, 400)))


def _cruise_rounding() -> _Run:
    """Two lever pulses from rest where the command's rounding depends on the last LSB of a
    cruise table entry: at -6.294 deg the cruise fraction is CRUISE[1] interpolated
    (439835122 in Q30) and 592 x it lies within 592 of a half-integer step of 2^30; at
    -10.032 deg the same for -921 (found by searching every angle and lever word)."""
    events = (*_held_angle(100, 105, -6_294), Event(103, 103, set_to(lever=592)),
              *_held_angle(440, 445, -10_032), Event(443, 443, set_to(lever=-921)))
    return _Run("cruise_rounding", "lever pulses from rest at -6.294 and -10.032 deg, where the command's rounding "
                "tells a cruise table entry from its neighbour LSB",
                dict(length_m=20.0, payload_kg=100.0, start_angle_deg=-8.0, lever=_rest_pressed(), duration_s=5.0),
                events)


def _rate_limit_quotient() -> _Run:
    """The rate limit at 72.821 deg (encoder held there), where the limited valve
    LIMIT_NUMERATOR / k_A = 29050 has a remainder below 2^17: a numerator off by 2^17
    gives 29049 (found by searching every angle where a full valve exceeds the max rate)."""
    return _Run("rate_limit_quotient", "the rate limit at 72.821 deg, where the limited valve's quotient is within "
                "2^17 of its integer part: the numerator's exact value",
                dict(start_angle_deg=72.8, lever=_rest_pressed(), duration_s=2.0),
                (*_held_angle(100, 140, 72_821), Event(100, 139, set_to(strain=300_000))))


def _strain_gain_stiff() -> _Run:
    """The strain-gain estimate on a plant twice as stiff as the tables (the strain gauge's
    sensitivity x2): a move up and down drives sum(b b) past the threshold and g to its upper
    clip (1.25); the gyro frame stale for 2 cycles mid-move (the estimate held, then its samples
    taken again); the strain frame stale for 5 cycles (FAULT: held; STANDBY after the release and
    the recovery: restarted, g = 1); then the ladder extends 40 -> 46 m at 2 m/s in STANDBY (the
    scheduled 1/w0^2 moves by 4 %, about 2 % of f0, every few tenths of a second: resets)."""
    from plant_emulator.disturbances import Telescope

    points = held_steps([(0.0, 0.0, False), (0.5, 0.0, True), (1.0, 1.0, True), (2.5, -1.0, True), (3.5, 0.0, True),
                         (3.6, 0.0, False), (6.6, 0.0, False)])
    return _Run("strain_gain_stiff", "plant stiffness x2: the strain-gain estimate past its threshold and at its "
                "upper clip; a gyro frame stale 2 cycles (held, samples taken again), a strain frame stale 5 "
                "(FAULT: held; STANDBY: restarted); the ladder extending 40 -> 46 m (resets)",
                dict(length_m=40.0, payload_kg=100.0, start_angle_deg=40.0, stiffness_factor=2.0, duration_s=6.6,
                     lever=lever_profile(points, "strain_gain_stiff"),
                     disturbances=(Telescope(4_500_000, 46.0, 2.0),)),
                (Event(200, 201, set_to(gyro_fresh=0)), Event(330, 334, set_to(strain_fresh=0))))


def _strain_gain_reset_edge() -> _Run:
    """The load word stepped 1251 -> 763 (125.1 -> 76.3 kg) at 42.7 m, the ladder at rest (deadman
    pressed, lever at 0): the scheduled 1/w0^2 falls from 260125539 to 249720517 (Q31 s^2), so 25
    |change| is 11 LSB above the last reset's value: the reset test at its edge (a test on
    |change| - 1 misses it). Found by searching every load step within the jump limit at every
    100 mm of length (29 such steps from 30 to 45 m)."""
    return _Run("strain_gain_reset_edge", "the load stepped 125.1 -> 76.3 kg at 42.7 m at rest: the scheduled "
                "1/w0^2 moves by 11 LSB more than 1/25 of the last reset's (the reset test's edge)",
                dict(length_m=42.7, payload_kg=125.1, start_angle_deg=40.0, lever=_rest_pressed(), duration_s=1.2),
                (Event(0, 59, set_to(length=42_700, load=1251)), Event(60, 119, set_to(length=42_700, load=763))))


def _runs() -> list[_Run]:
    from plant_emulator.disturbances import LoadStep, Telescope

    grid_length_mm = 30_000
    walk, walk_cycles = schedule_walk(grid_length_mm)
    grid = dict(length_m=grid_length_mm / 1000, payload_kg=100.0, start_angle_deg=50.0, duration_s=cycle_time_s(walk_cycles),
                lever=_rest_pressed())
    both_ways = held_steps([(0.0, 0.0, False), (0.5, 0.0, True), (1.0, 1.0, True), (4.0, -1.0, True), (7.0, 0.0, True),
                        (12.0, 0.0, True)])
    down_up = [(t_s, -position, deadman) for t_s, position, deadman in both_ways]
    return [
        _Run("paper_move_53m", "the paper's move 65 -> 71 deg at 53.2 m, 300 kg: full law, MIMO observer",
             dict(duration_s=12.0)),
        _Run("paper_observer_40m", "full lever up for 6 s at 40 m, 100 kg: full law, the paper's observer",
             dict(length_m=40.0, payload_kg=100.0, observer="paper", start_angle_deg=40.0,
                  lever=lever_move(1.0, 7.0, 1.0, 9.0, "up_6s"))),
        _Run("feedforward_30m", "full lever down for 5 s at 30 m, empty cage: feedforward only",
             dict(length_m=30.0, payload_kg=0.0, mode="feedforward", start_angle_deg=60.0,
                  lever=lever_move(1.0, 6.0, -1.0, 8.0, "down_5s"))),
        _Run("law_off_20m", "half lever up for 3 s at 20 m: law off (the lever's command, ramped)",
             dict(length_m=20.0, payload_kg=150.0, mode="off", start_angle_deg=30.0,
                  lever=lever_move(1.0, 4.0, 0.5, 6.0, "half_up_3s"))),
        _Run("end_stop_upper", "full lever up from 72 deg at 53.2 m: the reference stops at the window's upper edge",
             dict(start_angle_deg=72.0, lever=lever_move(1.0, 8.0, 1.0, 8.0, "up_7s"))),
        _Run("end_stop_lower", "full lever down from -9 deg at 12 m (overtone above Nyquist): the reference stops "
                               "at the window's lower edge",
             dict(length_m=12.0, payload_kg=0.0, start_angle_deg=-9.0, lever=lever_move(1.0, 8.0, -1.0, 8.0, "down_7s"))),
        _Run("end_stop_upper_law_off", "full lever up from 72.5 deg, law off: the command stops at the window's edge",
             dict(mode="off", start_angle_deg=72.5, lever=lever_move(1.0, 6.0, 0.9, 6.0, "up_5s"))),
        _Run("end_stop_lower_law_off", "full lever down from -9 deg, law off: the command stops at the window's "
                                       "lower edge",
             dict(length_m=12.0, payload_kg=0.0, mode="off", start_angle_deg=-9.0,
                  lever=lever_move(1.0, 6.0, -0.9, 6.0, "down_5s"))),
        _Run("full_lever_both_ways", "full lever up for 3 s, straight to full down for 3 s, at 35 m: "
                                     "acceleration-limited reversal",
             dict(length_m=35.0, payload_kg=300.0, start_angle_deg=45.0, lever=lever_profile(both_ways, "both_ways"))),
        _Run("full_lever_down_up", "full lever down for 3 s, straight to full up for 3 s, at 35 m: the upward "
                                   "acceleration limit",
             dict(length_m=35.0, payload_kg=300.0, start_angle_deg=45.0, lever=lever_profile(down_up, "down_up"))),
        _Run("deadman_release", "full lever up at 45 m; the deadman released mid-move (valve ramps to 0, STANDBY) "
                                "and pressed again with the lever still full (ACTIVE, reference from rest)",
             dict(length_m=45.0, payload_kg=200.0, start_angle_deg=40.0,
                  lever=lever_move(1.0, 8.0, 1.0, 11.0, "deadman", release_s=3.0, press_s=5.0))),
        _Run("telescope_and_load", "the ladder extends 36 -> 46 m at 5 m/s while the lever moves (five length "
                                   "breakpoints crossed), then the payload steps 0 -> 300 kg",
             dict(length_m=36.0, payload_kg=0.0, start_angle_deg=50.0, lever=lever_move(1.0, 4.0, 1.0, 8.0, "up_3s"),
                  disturbances=(Telescope(1_000_000, 46.0, 5.0), LoadStep(5_000_000, 300.0)))),
        _Run("schedule_grid_mimo", "length at every schedule breakpoint, 1 mm either side, half-way, below and "
                                   "beyond the grid; load at, between and beyond its breakpoints (MIMO tables)",
             grid, tuple(walk)),
        _Run("schedule_grid_paper", "the same walk through the grid with the paper observer's tables",
             {**grid, "observer": "paper"}, tuple(walk)),
        _fault_stale(),
        _fault_range(),
        _fault_jump(),
        _saturation(),
        _rate_limit(),
        _fault_deadman_held(),
        _reference_pulses(),
        _press_edges(),
        _valve_clamp(),
        _ring_wrap_fault(),
        _law_off_edges(),
        _law_off_encoder_low(),
        _cruise_rounding(),
        _rate_limit_quotient(),
        _strain_gain_stiff(),
        _strain_gain_reset_edge(),
    ]


def cases(seed: int) -> list[Case]:
    """The controller's vector cases (docs/c_twin.md); ``seed`` seeds every plant's noise."""
    return [run.case(seed) for run in _runs()]
