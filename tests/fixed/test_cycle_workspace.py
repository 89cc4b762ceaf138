"""No saturation and no overflow across the workspace (issue 3, §2).

Closed loop over a grid of ladder length x cage mass x start angle x lever profile
(plus a stiffness +-10 % pair): the saturation and division-by-zero counts stay 0, no
int64 accumulator overflows (ops.mac would raise), no fault cause after INIT, and every
state and output stays inside the range qformats.py declares for it. The counter's
positive case (saturation provoked on purpose) is in test_cycle_steps.py and
test_cycle_closed_loop.py. The smallest headroom per quantity prints with -rP.
"""
from __future__ import annotations

import itertools

import pytest

from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.cycle import Outputs, State, state_values
from firmware_ref.fixed.qformats import OUTPUTS, STATES
from plant_emulator.lever import LeverPoint, LeverProfile
from tools.core.loop import simulate_fixed
from tools.core.scenario import Scenario


def reversal(start_angle_deg: float) -> LeverProfile:
    """Full lever up 3 s, straight to full down for 3 s, rest: the largest reference
    derivatives (a reversal within the windows) and both end-stop windows from the
    outer start angles."""
    seconds = [(0.0, 0.0), (0.5, 0.0), (1.0, 1.0), (4.0, 1.0), (4.0, -1.0), (7.0, -1.0), (7.0, 0.0)]
    points = [LeverPoint(int(t * 1e6), position, True) for t, position in seconds]
    return LeverProfile("reversal", points, 10_000_000, start_angle_deg)


GRID = [Scenario(length_m=length, payload_kg=payload, lever=lever(angle), start_angle_deg=angle)
        for length, payload, angle, lever in itertools.product(
            (12.0, 20.0, 30.0, 40.0, 53.2), (0.0, 300.0), (-8.0, 30.0, 70.0),
            (reversal, lambda angle: "overtone_rich"))]
GRID += [Scenario(length_m=53.2, payload_kg=300.0, lever=reversal(30.0), start_angle_deg=30.0, stiffness_factor=f)
         for f in (0.9, 1.1)]


class RangeTracker:
    """Smallest and largest value of every state and output word over a run."""

    def __init__(self) -> None:
        self.states = [[None, None] for _ in range(sum(entry.count for entry in STATES))]
        self.outputs = [[None, None] for _ in OUTPUTS]

    def __call__(self, state: State, outputs: Outputs) -> None:
        for bounds, values in ((self.states, state_values(state)), (self.outputs, outputs)):
            for pair, value in zip(bounds, values):
                if pair[0] is None or value < pair[0]:
                    pair[0] = value
                if pair[1] is None or value > pair[1]:
                    pair[1] = value

    def outside(self) -> list[str]:
        """Entries whose observed range leaves the declared one."""
        found = []
        flat_states = [entry for entry in STATES for _ in range(entry.count)]
        for entries, bounds in ((flat_states, self.states), (OUTPUTS, self.outputs)):
            for entry, (low, high) in zip(entries, bounds):
                if low < entry.minimum or high > entry.maximum:
                    found.append(f"{entry.group} {entry.name}: {low}..{high} outside {entry.minimum}..{entry.maximum}")
        return found

    def headroom(self, names: tuple[str, ...]) -> dict[str, float]:
        """max |observed| / declared maximum per output name."""
        index = {entry.name: k for k, entry in enumerate(OUTPUTS)}
        return {name: max(abs(self.outputs[index[name]][0]), abs(self.outputs[index[name]][1]))
                / OUTPUTS[index[name]].maximum for name in names}


def grid_id(scenario: Scenario) -> str:
    lever = scenario.lever if isinstance(scenario.lever, str) else scenario.lever.name
    return (f"{scenario.length_m:g}m-{scenario.payload_kg:.0f}kg-{scenario.start_angle_deg:g}deg-{lever}"
            f"{'' if scenario.stiffness_factor == 1.0 else f'-stiff{scenario.stiffness_factor:g}'}")


@pytest.mark.parametrize("scenario", GRID, ids=grid_id)
def test_no_saturation_and_every_word_inside_its_declared_range(scenario: Scenario) -> None:
    tracker = RangeTracker()
    run = simulate_fixed(scenario, observe=tracker)  # an int64 overflow would raise OverflowError
    active = run.mode == sm.ACTIVE
    usage = tracker.headroom(("v0_hat", "v1_hat", "offset_hat", "z3_ref", "nu_ref", "u_ff"))
    print(f"{grid_id(scenario)}: used of the declared range " + ", ".join(f"{k} {v:.1%}" for k, v in usage.items()))
    assert run.saturations[-1] == 0 and run.div_by_zero[-1] == 0
    assert active.any() and not (run.mode == sm.FAULT).any()
    assert not run.causes[sm.INIT_CYCLES:].any()
    assert tracker.outside() == []
