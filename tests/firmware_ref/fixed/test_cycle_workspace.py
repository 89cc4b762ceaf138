"""No saturation and no overflow across the workspace (issue 3, §2).

Closed loop over a grid of ladder length x cage mass x start angle x lever profile
(plus a stiffness +-10 % pair): the saturation and division-by-zero counts stay 0, no
int64 accumulator overflows (ops.mac would raise), no fault cause after INIT, every
state and output stays inside the range qformats.py declares for it, and the tip
deflection and v0 estimate stay within fixed_vs_float's bounds (Gap.within) of the design run
gated by the firmware's mode logic (seed 0; `python -m tools.core.fixed_vs_float` runs
the grid over 20 seeds). The counter's
positive case (saturation provoked on purpose) is in test_cycle_steps.py and
test_cycle_closed_loop.py. The smallest headroom per quantity prints with -rP.
"""
from __future__ import annotations

import pytest

from firmware_ref.fixed import state_machine as sm
from firmware_ref.fixed.cycle import Outputs, State, state_values
from firmware_ref.fixed.qformats import OUTPUTS, STATES
from tools.core.fixed_vs_float import WORKSPACE, gap_of, scenario_name
from tools.core.loop import simulate, simulate_fixed
from tools.core.scenario import Scenario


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


@pytest.mark.parametrize("scenario", WORKSPACE, ids=scenario_name)
def test_no_saturation_every_word_inside_its_declared_range_and_the_gap_bounded(scenario: Scenario) -> None:
    tracker = RangeTracker()
    run = simulate_fixed(scenario, observe=tracker)  # an int64 overflow would raise OverflowError
    active = run.mode == sm.ACTIVE
    usage = tracker.headroom(("v0_hat", "v1_hat", "offset_hat", "z3_ref", "nu_ref", "u_ff"))
    found = gap_of(simulate(scenario, state_machine=True), run)
    used = ", ".join(f"{k} {v:.1%}" for k, v in usage.items())
    print(f"{scenario_name(scenario)}: used of the declared range {used}; gap to the gated design: deflection "
          f"{found.deflection_m * 1e3:.4f} mm, estimate {found.estimate_m * 1e3:.4f} mm")
    assert run.saturations[-1] == 0 and run.div_by_zero[-1] == 0
    assert active.any() and not (run.mode == sm.FAULT).any()
    assert not run.causes[sm.INIT_CYCLES:].any()
    assert tracker.outside() == []
    assert found.within(scenario)
