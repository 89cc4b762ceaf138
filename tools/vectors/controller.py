"""The controller's vector target: the fixed-point cycle (firmware_ref.fixed.cycle).

Columns come from the Q-format table (firmware_ref/fixed/qformats.py):

- parameters (given at RESET): ``law`` (0 off, 1 feedforward, 2 full) and ``observer``
  (0 mimo, 1 paper);
- inputs: the raw bus integers and freshness flags of ``qformats.INPUTS``, declared
  over their whole word (values beyond the plausible range are fault test cases);
- outputs: ``qformats.OUTPUTS`` (valve, status, fault bits, saturation counts,
  reference, estimates), then the internal state after the cycle in ``qformats.STATES``
  order. Left out: ``law`` and ``observer`` (the parameters) and the states that equal
  an output of the same name. The 256-entry trajectory ring is checked through
  ``history_newest`` (the entry written this cycle): every entry is compared the cycle
  it is written.

The cases (``cases(seed)``, listed in docs/c_twin.md) are closed-loop runs of the plant
emulator with the Python fixed-point cycle (tools/core/loop.py), recorded as the
raw inputs the cycle saw, with scripted changes on top for faults, schedule breakpoints
and saturation. The seed sets the plant's sensor noise; same seed, same bytes.
"""
from __future__ import annotations

import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from firmware_ref.fixed import cycle
from firmware_ref.fixed.cycle import Inputs, State
from firmware_ref.fixed.qformats import COEFFICIENTS, INPUTS, OUTPUTS, STATES, QFormat
from tools.vectors.format import Case, Column, CycleSpec

if TYPE_CHECKING:  # the closed-loop modules take a second to import: only cases() needs them
    from plant_emulator.lever import LeverProfile

VERSION = "1"
TS_US = 10_000  # the control cycle (docs/architecture.md)
#: the state column that stands for the trajectory ring (``history[head]``)
HISTORY_NEWEST = "history_newest"


def _column(entry: QFormat, name: str | None = None) -> Column:
    """``entry`` as a column over its whole word; its declared range goes into the text."""
    return Column(name or entry.name, entry.word_length, entry.fraction_length, entry.signed,
                  description=f"{entry.description} ({entry.group}, {entry.unit}, "
                              f"declared range {entry.minimum}..{entry.maximum})")


_OUTPUT_NAMES = {entry.name for entry in OUTPUTS}
_STATE_ENTRIES = tuple(entry for entry in STATES
                       if entry.name not in _OUTPUT_NAMES and entry.name not in ("law", "observer"))
_STATE_COLUMNS = tuple(_column(entry, HISTORY_NEWEST if entry.name == "history" else None)
                       for entry in _STATE_ENTRIES)

SPEC = CycleSpec(
    parameters=(
        Column("law", 2, signed=False, minimum=0, maximum=2,
               description="control law: 0 off, 1 feedforward, 2 full (cycle.LAW_*)"),
        Column("observer", 1, signed=False, description="observer variant: 0 mimo, 1 paper"),
    ),
    inputs=tuple(_column(entry) for entry in INPUTS),
    outputs=(*(_column(entry) for entry in OUTPUTS), *_STATE_COLUMNS),
    ts_us=TS_US,
    rounding=("firmware_ref/fixed/cycle.py, only the operators of firmware_ref/fixed/ops.py "
              "(C: firmware_ref/c/fxp_ops.h): right shifts floor; rounding adds half an LSB "
              "then shifts (ties toward +inf, never ties-to-even); every requantization "
              "saturates to its word and counts one saturation; divisions truncate toward "
              "zero; coefficients are the integer tables of "
              "firmware_ref/generated/fixed_schedule.py, interpolated with interp on "
              "power-of-two breakpoints"),
)


def _state_reader() -> Callable[[State], tuple[int, ...]]:
    """state -> the values of the state columns, in their order."""
    coef_index = {f"sched_{entry.name}": index for index, entry in enumerate(COEFFICIENTS)}

    def getter(name: str) -> Callable[[State], int]:
        if name in coef_index:
            index = coef_index[name]
            return lambda state: state.coef[index]
        if name == "history":
            return lambda state: state.history[state.head]
        return operator.attrgetter(name)

    getters = tuple(getter(entry.name) for entry in _STATE_ENTRIES)
    return lambda state: tuple(get(state) for get in getters)


class ControllerCycle:
    """The Python fixed-point cycle as a vector implementation (``reset``, ``step``)."""

    _read_state = staticmethod(_state_reader())

    def __init__(self) -> None:
        self._state = cycle.initial_state()

    def reset(self, params: Mapping[str, int]) -> None:
        """Power-up state for the case's ``law`` and ``observer``."""
        self._state = cycle.initial_state(params["law"], params["observer"])

    def step(self, inputs: tuple[int, ...]) -> tuple[int, ...]:
        """One cycle on the raw inputs (qformats.INPUTS order): the outputs, then the
        state columns."""
        self._state, outputs = cycle.step(self._state, cycle.make_inputs(*inputs))
        return (*outputs, *self._read_state(self._state))


# --- scripted changes on top of a closed-loop recording -----------------------------------

#: (actual inputs from the plant, inputs so far this cycle, inputs given last cycle) -> inputs
Change = Callable[[Inputs, Inputs, Inputs], Inputs]


def _set(**values: int) -> Change:
    """The given inputs set to fixed values."""
    return lambda actual, current, previous: current._replace(**values)


def _step_from_previous(name: str, delta: int) -> Change:
    """``name`` = last cycle's value + ``delta`` (a jump of exactly ``delta``)."""
    return lambda actual, current, previous: current._replace(**{name: getattr(previous, name) + delta})


def _toward(name: str, target: int | None, max_step: int) -> Change:
    """``name`` moves from last cycle's value toward ``target`` (None: the plant's value)
    by at most ``max_step`` per cycle (below the jump limits)."""
    def change(actual: Inputs, current: Inputs, previous: Inputs) -> Inputs:
        goal = getattr(actual, name) if target is None else target
        last = getattr(previous, name)
        return current._replace(**{name: last + max(-max_step, min(max_step, goal - last))})
    return change


@dataclass(frozen=True)
class _Event:
    """A change applied from cycle ``first`` to ``last`` (inclusive)."""

    first: int
    last: int
    change: Change


class _Script:
    """Applies the events to each recorded cycle, in list order."""

    def __init__(self, events: Sequence[_Event]) -> None:
        self.events = tuple(events)
        self.previous: Inputs | None = None

    def __call__(self, k: int, actual: Inputs) -> Inputs:
        current = actual
        for event in self.events:
            if event.first <= k <= event.last:
                current = event.change(actual, current, self.previous or actual)
        self.previous = current
        return current


@dataclass(frozen=True)
class _Episode:
    """One fault episode of BLOCK_CYCLES cycles: deadman pressed at its start, the lever
    at ``lever`` from +5 to +40, the deadman released at +45 (``lever`` 0: the deadman
    stays released, the episode runs in STANDBY); ``events`` at cycles relative to the
    start. The cycle recovers (100 clean cycles, valve at 0) before the next episode."""

    events: tuple[tuple[int, int, Change], ...]
    lever: float = 1.0


BLOCK_CYCLES = 170
LEAD_CYCLES = 60  # deadman released: INIT -> STANDBY before the first episode


def _episodes(episodes: Sequence[_Episode], block_cycles: int = BLOCK_CYCLES
              ) -> tuple[list[tuple[float, float, bool]], list[_Event], int]:
    """Lever breakpoints (t_s, position, deadman), events and the cycle count."""
    points = [(0.0, 0.0, False)]
    events: list[_Event] = []
    for index, episode in enumerate(episodes):
        start = LEAD_CYCLES + index * block_cycles
        pressed = episode.lever != 0.0
        points += [(_t(start), 0.0, pressed), (_t(start + 5), episode.lever, pressed),
                   (_t(start + 40), 0.0, pressed), (_t(start + 45), 0.0, False)]
        events += [_Event(start + first, start + last, change) for first, last, change in episode.events]
    return _steps(points), events, LEAD_CYCLES + len(episodes) * block_cycles


def _t(k: int) -> float:
    """Time of cycle ``k`` in s."""
    return k * TS_US * 1e-6


def _steps(points: Sequence[tuple[float, float, bool]]) -> list[tuple[float, float, bool]]:
    """Breakpoints held until the next one (steps, not ramps)."""
    held = [points[0]]
    for t_s, position, deadman in points[1:]:
        held += [(t_s, held[-1][1], held[-1][2]), (t_s, position, deadman)]
    return held


def _lever(points: Sequence[tuple[float, float, bool]], name: str, duration_s: float | None = None) -> LeverProfile:
    """A lever profile through ``points`` (t_s, position, deadman)."""
    from plant_emulator.lever import LeverPoint, LeverProfile

    return LeverProfile(name, [LeverPoint(round(t_s * 1e6), position, deadman) for t_s, position, deadman in points],
                        None if duration_s is None else round(duration_s * 1e6))


# --- recording and the case list ---------------------------------------------------------

@dataclass(frozen=True)
class _Run:
    """A case: a closed-loop scenario (tools.core.scenario.Scenario's fields but the seed),
    optionally with scripted changes."""

    name: str
    description: str
    scenario: Mapping[str, object]
    events: tuple[_Event, ...] = ()

    def case(self, seed: int) -> Case:
        from tools.core.loop import LAWS, OBSERVERS, simulate_fixed
        from tools.core.scenario import Scenario

        scenario = Scenario(**self.scenario, seed=seed)
        script = _Script(self.events)
        recorded: list[tuple[int, ...]] = []

        def record(k: int, actual: Inputs) -> Inputs:
            inputs = script(k, actual)
            recorded.append(tuple(inputs))
            return inputs

        simulate_fixed(scenario, tamper=record)
        return Case(self.name, self.description,
                    {"law": LAWS[scenario.mode], "observer": OBSERVERS[scenario.observer]}, recorded)


def _move(t_on: float, t_off: float, position: float, duration_s: float, name: str,
          release_s: float | None = None, press_s: float | None = None) -> LeverProfile:
    """Deadman pressed from 0.5 s, the lever at ``position`` from ``t_on`` to ``t_off``;
    optionally the deadman released at ``release_s`` and pressed again at ``press_s``."""
    points = [(0.0, 0.0, False), (0.5, 0.0, True), (t_on, position, True), (t_off, 0.0, True)]
    if release_s is not None:
        points.append((release_s, position if release_s < t_off else 0.0, False))
    if press_s is not None:
        points.append((press_s, position if press_s < t_off else 0.0, True))
    return _lever(_steps(sorted(points, key=lambda point: point[0])), name, duration_s)


def _schedule_walk(start_length: int) -> tuple[list[_Event], int]:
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
        events += [_Event(k, k + cycles - 1, _toward("length", target, 250)),
                   _Event(k, k + cycles - 1, _set(load=loads[index % len(loads)]))]
        k, length = k + cycles, target
    back = -(-abs(start_length - length) // 250) + 10
    events += [_Event(k, k + back, _toward("length", None, 250)), _Event(k, k + back, _toward("load", None, 1000))]
    return events, k + back + 1


def _stale(name: str, cycles: int) -> tuple[int, int, Change]:
    """The frame ``name`` not fresh for ``cycles`` cycles from +30 (fault if > 3)."""
    return (30, 29 + cycles, _set(**{f"{name}_fresh": 0}))


def _fault_stale() -> _Run:
    frames = ("lever", "angle", "strain", "gyro", "length_load")
    episodes = [_Episode(((10, 12, _set(**{f"{frame}_fresh": 0})),  # 3 cycles: held, no fault
                          _stale(frame, 5)), 1.0 if index % 2 == 0 else -1.0)
                for index, frame in enumerate(frames)]
    episodes += [
        # a second cause while in FAULT joins fault_code; a stale frame during the
        # recovery count restarts it
        _Episode((_stale("gyro", 6), (33, 40, _set(strain_fresh=0)), (60, 64, _set(angle_fresh=0)))),
        _Episode((_stale("strain", 4),), 0.0),  # in STANDBY
    ]
    points, events, cycles = _episodes(episodes)
    power_up = [_Event(0, 5, _set(length_load_fresh=0)), _Event(0, 2, _set(lever_fresh=0)),
                _Event(3, 8, _set(gyro_fresh=0))]  # INIT with causes: estimators restart
    return _Run("fault_stale", "every frame stale below the limit (3 cycles, held) and beyond it (fault), "
                "during a move; a second cause in FAULT, a stale frame during recovery, a fault in STANDBY; "
                "frames missing at power-up (INIT); recovery to STANDBY after each",
                dict(length_m=53.2, payload_kg=300.0, lever=_lever(points, "fault_stale"),
                     start_angle_deg=60.0, duration_s=_t(cycles)), tuple(power_up + events))


def _fault_range() -> _Run:
    episodes = [
        _Episode(((10, 10, _set(lever=1000)), (30, 31, _set(lever=1001)))),
        _Episode(((10, 10, _set(lever=-1000)), (30, 31, _set(lever=-1001))), -1.0),
        _Episode(((10, 10, _set(strain=300_000)), (11, 11, _set(strain=-300_000)), (30, 30, _set(strain=300_001)))),
        _Episode(((30, 30, _set(strain=-300_001)),), 0.0),  # in STANDBY
        _Episode(((10, 10, _set(gyro=30_000)), (11, 11, _set(gyro=-30_000)), (30, 31, _set(gyro=30_001)))),
        _Episode(((30, 30, _set(gyro=-30_001)),), -1.0),
        _Episode(((5, 29, _toward("angle", 78_000, 400)), (30, 30, _set(angle=78_001)),
                  (31, 60, _toward("angle", None, 400)))),
        _Episode(((10, 24, _toward("length", 56_000, 200)), (25, 30, _set(length=56_000)),
                  (31, 31, _set(length=56_001)), (32, 60, _toward("length", None, 200))), -1.0),
        _Episode(((10, 29, _toward("load", 5_000, 1000)), (30, 31, _set(load=5_001)),
                  (32, 60, _toward("load", None, 1000)))),
    ]
    points, events, cycles = _episodes(episodes)
    return _Run("fault_range", "every input at its plausible limit (no fault) and one LSB beyond it (fault), "
                "during a move or in STANDBY; angle, length and load ramped there below the jump limits; "
                "recovery after each",
                dict(length_m=53.2, payload_kg=250.0, lever=_lever(points, "fault_range"),
                     start_angle_deg=70.0, duration_s=_t(cycles)), tuple(events))


def _fault_jump() -> _Run:
    episodes = [
        _Episode(((10, 10, _step_from_previous("angle", 500)), (11, 29, _toward("angle", None, 400)),
                  (30, 30, _step_from_previous("angle", 501)), (31, 60, _toward("angle", None, 400)))),
        _Episode(((10, 10, _step_from_previous("angle", -500)), (11, 29, _toward("angle", None, 400)),
                  (30, 30, _step_from_previous("angle", -501)), (31, 60, _toward("angle", None, 400))), -1.0),
        _Episode(((10, 10, _step_from_previous("length", 250)), (11, 29, _toward("length", None, 200)),
                  (30, 30, _step_from_previous("length", 251)), (31, 60, _toward("length", None, 200)))),
        _Episode(((10, 10, _step_from_previous("length", -250)), (11, 29, _toward("length", None, 200)),
                  (30, 30, _step_from_previous("length", -251)), (31, 60, _toward("length", None, 200))), -1.0),
        _Episode(((5, 9, _toward("load", 500, 1000)), (10, 10, _step_from_previous("load", 4000)),
                  (11, 24, _toward("load", 700, 1000)), (25, 29, _set(load=700)),
                  (30, 30, _step_from_previous("load", 4001)), (31, 60, _toward("load", None, 1000)))),
        _Episode(((5, 9, _toward("load", 4900, 1000)), (10, 10, _step_from_previous("load", -4000)),
                  (11, 24, _toward("load", 4800, 1000)), (25, 29, _set(load=4800)),
                  (30, 30, _step_from_previous("load", -4001)), (31, 60, _toward("load", None, 1000))), -1.0),
        _Episode(((5, 30, _toward("angle", -15_001, 400)), (31, 60, _toward("angle", None, 400)))),
    ]
    points, events, cycles = _episodes(episodes)
    return _Run("fault_jump", "angle, length and load jumping by exactly their limit (no fault) and one more "
                "(fault), both ways; the angle ramped below its plausible range from -7 deg; recovery after each",
                dict(length_m=40.0, payload_kg=200.0, lever=_lever(points, "fault_jump"),
                     start_angle_deg=-7.0, duration_s=_t(cycles)), tuple(events))


def _saturation() -> _Run:
    episodes = [
        _Episode(((30, 39, _set(strain=(1 << 23) - 1)), (40, 49, _set(strain=-(1 << 23))),
                  (50, 59, _set(gyro=(1 << 15) - 1)), (60, 69, _set(gyro=-(1 << 15))))),
        _Episode(((30, 30, _set(lever=-(1 << 15))), (31, 31, _set(lever=(1 << 15) - 1)),
                  (32, 36, _set(angle=(1 << 19) - 1)), (37, 41, _set(angle=-(1 << 19))),
                  (42, 46, _set(length=0, load=(1 << 16) - 1)), (47, 51, _set(length=(1 << 16) - 1, load=0)))),
    ]
    points, events, cycles = _episodes(episodes, 250)
    return _Run("saturation", "extreme raw words during a move: strain at both ends of its word "
                "(strain_deflection saturates every cycle), gyro at both ends, then lever, angle, length and "
                "load at their word limits (schedule clamped); recovery after each",
                dict(length_m=53.2, payload_kg=300.0, lever=_lever(points, "saturation"),
                     start_angle_deg=60.0, duration_s=_t(cycles)), tuple(events))


def _runs() -> list[_Run]:
    from plant_emulator.plant import LoadStep, Telescope

    grid_length_mm = 30_000
    walk, walk_cycles = _schedule_walk(grid_length_mm)
    grid = dict(length_m=grid_length_mm / 1000, payload_kg=100.0, start_angle_deg=50.0, duration_s=_t(walk_cycles),
                lever=_lever([(0.0, 0.0, False), (0.5, 0.0, False), (0.5, 0.0, True)], "rest_pressed"))
    both_ways = _steps([(0.0, 0.0, False), (0.5, 0.0, True), (1.0, 1.0, True), (4.0, -1.0, True), (7.0, 0.0, True),
                        (12.0, 0.0, True)])
    return [
        _Run("paper_move_53m", "the paper's move 65 -> 71 deg at 53.2 m, 300 kg: full law, MIMO observer",
             dict(duration_s=12.0)),
        _Run("paper_observer_40m", "full lever up for 6 s at 40 m, 100 kg: full law, the paper's observer",
             dict(length_m=40.0, payload_kg=100.0, observer="paper", start_angle_deg=40.0,
                  lever=_move(1.0, 7.0, 1.0, 9.0, "up_6s"))),
        _Run("feedforward_30m", "full lever down for 5 s at 30 m, empty cage: feedforward only",
             dict(length_m=30.0, payload_kg=0.0, mode="feedforward", start_angle_deg=60.0,
                  lever=_move(1.0, 6.0, -1.0, 8.0, "down_5s"))),
        _Run("law_off_20m", "half lever up for 3 s at 20 m: law off (the lever's command, ramped)",
             dict(length_m=20.0, payload_kg=150.0, mode="off", start_angle_deg=30.0,
                  lever=_move(1.0, 4.0, 0.5, 6.0, "half_up_3s"))),
        _Run("end_stop_upper", "full lever up from 72 deg at 53.2 m: the reference stops at the window's upper edge",
             dict(start_angle_deg=72.0, lever=_move(1.0, 8.0, 1.0, 8.0, "up_7s"))),
        _Run("end_stop_lower", "full lever down from -9 deg at 12 m (overtone above Nyquist): the reference stops "
                               "at the window's lower edge",
             dict(length_m=12.0, payload_kg=0.0, start_angle_deg=-9.0, lever=_move(1.0, 8.0, -1.0, 8.0, "down_7s"))),
        _Run("end_stop_upper_law_off", "full lever up from 72.5 deg, law off: the command stops at the window's edge",
             dict(mode="off", start_angle_deg=72.5, lever=_move(1.0, 6.0, 0.9, 6.0, "up_5s"))),
        _Run("full_lever_both_ways", "full lever up for 3 s, straight to full down for 3 s, at 35 m: "
                                     "acceleration-limited reversal",
             dict(length_m=35.0, payload_kg=300.0, start_angle_deg=45.0, lever=_lever(both_ways, "both_ways"))),
        _Run("deadman_release", "full lever up at 45 m; the deadman released mid-move (valve ramps to 0, STANDBY) "
                                "and pressed again with the lever still full (ACTIVE, reference from rest)",
             dict(length_m=45.0, payload_kg=200.0, start_angle_deg=40.0,
                  lever=_move(1.0, 8.0, 1.0, 11.0, "deadman", release_s=3.0, press_s=5.0))),
        _Run("telescope_and_load", "the ladder extends 36 -> 46 m at 5 m/s while the lever moves (five length "
                                   "breakpoints crossed), then the payload steps 0 -> 300 kg",
             dict(length_m=36.0, payload_kg=0.0, start_angle_deg=50.0, lever=_move(1.0, 4.0, 1.0, 8.0, "up_3s"),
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
    ]


def cases(seed: int) -> list[Case]:
    """The controller's vector cases (docs/c_twin.md); ``seed`` seeds every plant's noise."""
    return [run.case(seed) for run in _runs()]


