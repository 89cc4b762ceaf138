"""The fixed-point cycle against the float design model, compared fairly: the gap and its bound.

Both controllers run the same scenario (plant, seed, timing: tools/core/loop.py); the
design model is gated by the firmware's mode logic (firmware_ref/design/modes.py), so
both start to feed back in the same cycle and the gap left is the fixed-point
arithmetic's. The gap of a run is the largest |v_fixed - v_design| of the tip deflection
(truth) and |v0_hat_fixed - v0_hat_design| of the observer's estimate over the run; the
estimate's bound adds a share of its peak (:data:`ESTIMATE_GAIN_SHARE`: the strain-gain
estimate g of the two).

``python -m tools.core.fixed_vs_float [--seeds N]`` measures it on the paper scenario and
the workspace grid for seeds 0..N-1 (default 20) and prints the largest gap of each
scenario and of all (docs/fixed_point.md "Against the design controller"; about 8 min
interpreted on the shared 2-core machine: 502 s).
"""
from __future__ import annotations

import argparse
import itertools
import sys
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from firmware_ref.fixed.state_machine import MODE_NAMES
from plant_emulator.lever import LeverPoint, LeverProfile
from tools.core.loop import FixedRunResult, RunResult, simulate, simulate_fixed
from tools.core.scenario import Scenario, with_changes

PAPER = Scenario(length_m=53.2, payload_kg=300.0, lever="paper_raise_65_71")
#: the gap's bound (m), deflection and estimate alike, with the law feeding back (feedforward,
#: full) and in law off (open loop: the sensors never reach the valve, so the gap is the
#: valve command's rounding, integrated by the plant): the largest measured (the paper move
#: and the workspace x 20 seeds by ``main``; the 12 scenarios of test_cycle_closed_loop.py
#: x 20 seeds, the largest ones x 60), with a margin for the seeds not run
#: (docs/fixed_point.md "Against the design controller")
GAP_BOUND_M = 0.15e-3
GAP_BOUND_OFF_M = 0.35e-3
#: the strain-gain estimate g (firmware_ref/design/adaptation.py) of the two controllers leaves 1
#: where sum(b b) crosses its threshold, in cycles a few apart (float against integer sums): on the
#: paper move g differs by up to 1.8 % for a few cycles then, 1e-5 from 8 s on; v0_hat, which takes the
#: strain gauge divided by g, differs by up to that share of itself. The estimate's gap may add this
#: share of its peak: the largest measured with the law feeding back is 4.2e-3 (``main``, 4 seeds; two
#: overtone-rich runs with a full cage exceed the bounds: docs/fixed_point.md)
ESTIMATE_GAIN_SHARE = 5e-3


def reversal(start_angle_deg: float) -> LeverProfile:
    """Full lever up 3 s, straight to full down for 3 s, rest: the largest reference
    derivatives (a reversal within the windows) and both end-stop windows from the
    outer start angles."""
    seconds = [(0.0, 0.0), (0.5, 0.0), (1.0, 1.0), (4.0, 1.0), (4.0, -1.0), (7.0, -1.0), (7.0, 0.0)]
    points = [LeverPoint(int(t * 1e6), position, True) for t, position in seconds]
    return LeverProfile("reversal", points, 10_000_000, start_angle_deg)


#: the workspace: length x cage mass x start angle x lever (reversal, overtone-rich), and
#: the stiffness +-10 % pair
WORKSPACE = [Scenario(length_m=length, payload_kg=payload, lever=lever(angle), start_angle_deg=angle)
             for length, payload, angle, lever in itertools.product(
                 (12.0, 20.0, 30.0, 40.0, 53.2), (0.0, 300.0), (-8.0, 30.0, 70.0),
                 (reversal, lambda angle: "overtone_rich"))]
WORKSPACE += [Scenario(length_m=53.2, payload_kg=300.0, lever=reversal(30.0), start_angle_deg=30.0,
                       stiffness_factor=f) for f in (0.9, 1.1)]


def scenario_name(scenario: Scenario) -> str:
    """A short name: length, cage load, start angle, lever, stiffness when not nominal."""
    lever = scenario.lever if isinstance(scenario.lever, str) else scenario.lever.name
    start = "" if scenario.start_angle_deg is None else f"-{scenario.start_angle_deg:g}deg"
    return (f"{scenario.length_m:g}m-{scenario.payload_kg:.0f}kg{start}-{lever}"
            f"{'' if scenario.stiffness_factor == 1.0 else f'-stiff{scenario.stiffness_factor:g}'}")


class Gap(NamedTuple):
    """One run's gap: deflection_m, estimate_m (largest |fixed - design|, m); peak_s (s)
    and peak_mode (the fixed cycle's mode there) where the deflection gap peaks;
    estimate_peak_m: the design run's largest |v0_hat| (m)."""

    deflection_m: float
    estimate_m: float
    peak_s: float
    peak_mode: str
    estimate_peak_m: float

    @property
    def estimate_share(self) -> float:
        """The estimate's gap beyond GAP_BOUND_M, as a share of its peak (0 within GAP_BOUND_M)."""
        return max(0.0, self.estimate_m - GAP_BOUND_M) / max(self.estimate_peak_m, 1e-9)

    def within(self, scenario: Scenario) -> bool:
        """Whether the deflection gap is within gap_bound_m and the estimate's within
        estimate_bound_m."""
        return self.deflection_m <= gap_bound_m(scenario) and self.estimate_m <= estimate_bound_m(scenario, self)


def gap(scenario: Scenario) -> Gap:
    """Run ``scenario`` with both controllers (the design one gated) and measure the gap."""
    return gap_of(simulate(scenario, state_machine=True), simulate_fixed(scenario))


def gap_bound_m(scenario: Scenario) -> float:
    """The bound (m) the gap of ``scenario`` must stay within: GAP_BOUND_OFF_M in law off."""
    return GAP_BOUND_OFF_M if scenario.mode == "off" else GAP_BOUND_M


def estimate_bound_m(scenario: Scenario, found: Gap) -> float:
    """The bound (m) of the estimate's gap: gap_bound_m and ESTIMATE_GAIN_SHARE of the estimate's peak."""
    return gap_bound_m(scenario) + ESTIMATE_GAIN_SHARE * found.estimate_peak_m


def gap_of(design: RunResult, fixed: FixedRunResult) -> Gap:
    """The gap between a design run and a fixed-point run of the same scenario."""
    deflection = np.abs(design.v - fixed.v)
    peak = int(np.argmax(deflection))
    return Gap(float(deflection[peak]), float(np.max(np.abs(design.v0_hat - fixed.v0_hat))),
               float(fixed.t[peak]), MODE_NAMES[int(fixed.mode[peak])], float(np.max(np.abs(design.v0_hat))))


def largest_gap(scenario: Scenario, seeds: Iterable[int]) -> tuple[Gap, Gap]:
    """The runs of ``scenario`` at ``seeds`` with the largest deflection gap and the
    largest estimate gap share (Gap.estimate_share; in that order)."""
    gaps = [gap(with_changes(scenario, seed=seed)) for seed in seeds]
    return max(gaps, key=lambda g: g.deflection_m), max(gaps, key=lambda g: (g.estimate_share, g.estimate_m))


def main(argv: Sequence[str] | None = None) -> int:
    """Print the largest gap per scenario and over all (mm); exit 1 when one is over its bound."""
    parser = argparse.ArgumentParser(prog="python -m tools.core.fixed_vs_float", description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 (default 20)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds {args.seeds}: give at least 1 seed")
    worst_deflection = worst_estimate = worst_share = 0.0
    over = []
    for scenario in [PAPER, *WORKSPACE]:
        deflection, estimate = largest_gap(scenario, range(args.seeds))
        worst_deflection = max(worst_deflection, deflection.deflection_m)
        worst_estimate = max(worst_estimate, estimate.estimate_m)
        worst_share = max(worst_share, estimate.estimate_share)
        if not (deflection.within(scenario) and estimate.within(scenario)):
            over.append(scenario_name(scenario))
        print(f"{scenario_name(scenario)}: deflection {deflection.deflection_m * 1e3:.4f} mm at "
              f"{deflection.peak_s:.2f} s ({deflection.peak_mode}), estimate {estimate.estimate_m * 1e3:.4f} mm "
              f"({estimate.estimate_share:.2e} of its peak {estimate.estimate_peak_m * 1e3:.1f} mm beyond the bound)",
              flush=True)
    print(f"largest over {1 + len(WORKSPACE)} scenarios x {args.seeds} seeds: deflection "
          f"{worst_deflection * 1e3:.4f} mm, estimate {worst_estimate * 1e3:.4f} mm, {worst_share:.2e} of its peak; "
          + (f"OVER the bounds (deflection {GAP_BOUND_M * 1e3:g} mm, estimate + {ESTIMATE_GAIN_SHARE:g} of its "
             f"peak): {', '.join(over)}" if over else
             f"within the bounds {GAP_BOUND_M * 1e3:g} mm and + {ESTIMATE_GAIN_SHARE:g} of the estimate's peak"))
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
