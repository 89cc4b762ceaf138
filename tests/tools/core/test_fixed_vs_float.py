"""tools/core/fixed_vs_float.py: its command line, bounds and names (the gaps themselves are
asserted by tests/firmware_ref/fixed/test_cycle_closed_loop.py and test_cycle_workspace.py)."""
from __future__ import annotations

import pytest

from tools.core import fixed_vs_float
from tools.core.scenario import with_changes


@pytest.mark.parametrize("seeds", ["0", "-3", "many"])
def test_a_bad_seed_count_is_refused_with_exit_2_and_one_line(seeds: str, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        fixed_vs_float.main(["--seeds", seeds])
    assert stop.value.code == 2
    assert "--seeds" in capsys.readouterr().err.strip().splitlines()[-1]


def test_law_off_has_its_own_wider_bound() -> None:
    full = fixed_vs_float.PAPER
    assert fixed_vs_float.gap_bound_m(full) == fixed_vs_float.GAP_BOUND_M
    assert fixed_vs_float.gap_bound_m(with_changes(full, mode="off")) == fixed_vs_float.GAP_BOUND_OFF_M
    assert fixed_vs_float.GAP_BOUND_M < fixed_vs_float.GAP_BOUND_OFF_M


def test_every_workspace_run_has_its_own_name() -> None:
    names = [fixed_vs_float.scenario_name(scenario) for scenario in fixed_vs_float.WORKSPACE]
    assert len(names) == len(set(names)) == 62
    assert fixed_vs_float.scenario_name(fixed_vs_float.PAPER) == "53.2m-300kg-paper_raise_65_71"
