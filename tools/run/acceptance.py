"""The figures of ``ladder run`` and their acceptance bounds, each with the lengths and
loads where it is defined and why (measured on the nominal plant: docs/controller.md,
section 8, "`ladder run`: its table, where each bound applies")."""
from __future__ import annotations

import dataclasses
import math

from tools.core import metrics
from tools.run.experiments import BusMoveFigures, MoveFigures, ObserverFigures, PushFigures, SpectrumFigures
from tools.run.table import Bound, Domain, Figure

#: where the paper's observer experiment (Fig. 6) is run and bounded, m
OBSERVER_MIN_LENGTH_M = 40.0

#: the residual bound: the controlled residual at most this share of the uncontrolled one (where that
#: ratio is judged: RESIDUAL_DOMAIN) or at most RESIDUAL_MAX_M, whichever holds
RESIDUAL_MAX_RATIO = 0.03
RESIDUAL_MAX_M = 0.005
#: the uncontrolled residual, as a share of the uncontrolled peak, from which on the residual ratio is judged
RESIDUAL_MIN_SHARE = 0.35
RESIDUAL_DOMAIN = Domain(
    "at 12-13 m the controlled loop's noise floor (about 0.5 mm: sensor noise through the capped feedback) "
    "is over 3 % of the little the move leaves (11-15 mm); and where the lever's stop cancels most of the swing "
    "its start excited (notches where the 2.31 s move lasts 3, 2 or 1 T0: 15-17.5 m, 24-25.5 m, 42-48 m), "
    "the ratio to that small residual says nothing of the controller, whose own residual (0.6 mm, 4-5 mm "
    "there) is no larger than its neighbours'",
    min_length_m=13.0, condition=f"uncontrolled residual >= {RESIDUAL_MIN_SHARE:.0%} of its peak")
OBSERVER_DOMAIN = Domain(
    "the experiment drives the lever at f1, which below 40 m is above the valve's 3 Hz bandwidth",
    min_length_m=OBSERVER_MIN_LENGTH_M)
F1_DOMAIN = Domain(
    "below 35 m mode 1 (f1 above 4 Hz) rings down in under 0.5 s, fewer than 50 samples at 100 Hz, and the "
    "step excites it weakly (gyro ratio under 0.1): its peak is not resolved to 2 % (2.0 % at 30 m)",
    min_length_m=35.0)
GYRO_RATIO_DOMAIN = Domain(
    "the paper's Fig. 2 (53.2 m); the valve's lag filters the step, so the higher f1 of a shorter ladder is "
    "excited less (0.21 at 45 m, 0.06 at 30 m)", min_length_m=50.0)
STRAIN_RATIO_DOMAIN = dataclasses.replace(
    GYRO_RATIO_DOMAIN, reason="a bound relative to the gyro's ratio, judged where that one is; below 50 m "
    "both are a few hundredths, down to the sensors' noise (0.02x strain against 0.06x gyro at 13 m, seed 4)")


#: the residual bound as printed
RESIDUAL_EITHER = f"<= {RESIDUAL_MAX_RATIO:.0%} or <= {RESIDUAL_MAX_M * 1000:g} mm"


def _residual_domain(move: MoveFigures) -> Domain:
    """Where this move's residual ratio is judged (RESIDUAL_DOMAIN with the move's own condition)."""
    return dataclasses.replace(
        RESIDUAL_DOMAIN, condition_met=move.residual["off"] >= RESIDUAL_MIN_SHARE * move.peak["off"])


def _ratio_met(move: MoveFigures, ratio: float) -> bool:
    """The residual ratio's half of the residual bound: judged here and at most RESIDUAL_MAX_RATIO."""
    scenario = move.runs["full"].scenario
    return _residual_domain(move).holds(scenario.length_m, scenario.payload_kg) and ratio <= RESIDUAL_MAX_RATIO


def bus_figures(move: MoveFigures, bus: BusMoveFigures | None) -> list[Figure]:
    """The controlled move over the bus (with frame faults) against the same move without a bus:
    its peak over the uncontrolled peak and its residual from the reference's stop there, with the
    move's bounds (peak <= 35 %; residual <= 3 % of the uncontrolled or <= 5 mm); ``bus``: None when
    it did not run (nan)."""
    if bus is None:
        peak_ratio = residual_m = residual_ratio = math.nan
    else:
        peak_ratio = metrics.peak_of(bus.v) / move.peak["off"]
        residual_m = metrics.residual_of(bus.t, bus.v, metrics.reference_stop_time(move.runs["full"]))
        residual_ratio = residual_m / move.residual["off"]
    return [
        Figure("bus.peak_ratio.full", "over the bus with frame faults: peak |v|, controlled / uncontrolled",
               peak_ratio, "", Bound("<=", 0.35)),
        Figure("bus.residual_m.full", "over the bus with frame faults: sway left once the reference stops",
               residual_m, "m", Bound("<=", RESIDUAL_MAX_M, shown=RESIDUAL_EITHER,
                                      alternative_met=_ratio_met(move, residual_ratio))),
    ]


def run_figures(move: MoveFigures, push: PushFigures | None, observer: ObserverFigures | None,
                spectrum: SpectrumFigures | None, observer_variant: str) -> list[Figure]:
    """Every figure of one run, in the printed order; ``push``, ``observer``, ``spectrum``: None
    when that experiment did not run (then its rows have no value, nan); ``observer_variant``:
    the observer of this run (its row comes first)."""
    # the residual bound: ratio <= 3 % where the ratio is judged, or <= 5 mm anywhere (either suffices)
    residual_m, residual_ratio = move.residual["full"], move.residual_ratio("full")
    figures = [
        Figure("move.peak_ratio.full", "peak |v| over the move, controlled / uncontrolled",
               move.peak_ratio("full"), "", Bound("<=", 0.35)),
        Figure("move.peak_ratio.feedforward", "peak |v| over the move, feedforward only / uncontrolled",
               move.peak_ratio("feedforward"), ""),
        Figure("move.residual_ratio.full", "sway left once the reference stops, controlled / uncontrolled",
               residual_ratio, "", Bound("<=", RESIDUAL_MAX_RATIO, shown=RESIDUAL_EITHER,
                                         defined_for=_residual_domain(move),
                                         alternative_met=residual_m <= RESIDUAL_MAX_M)),
        Figure("move.residual_m.full", "sway left once the reference stops, controlled", residual_m, "m",
               Bound("<=", RESIDUAL_MAX_M, shown=RESIDUAL_EITHER, alternative_met=_ratio_met(move, residual_ratio))),
        Figure("move.residual_ratio.feedforward", "sway left once the reference stops, feedforward only / uncontrolled",
               move.residual_ratio("feedforward"), ""),
        Figure("move.tracking_delay_s.full", "tracking delay of the cage angle behind its reference (controlled)",
               move.tracking_delay_s["full"], "s"),
        Figure("move.lever_delay_s.full", "delay of the cage angle behind the lever's ideal angle (controlled)",
               move.lever_delay_s["full"], "s"),
        Figure("push.settle_periods", "tip push: time to stay below 10 % of the uncontrolled peak",
               push.settle_periods if push is not None else math.nan, "T0", Bound("<=", 1.0)),
    ]
    for variant in sorted(("mimo", "paper"), key=lambda name: name != observer_variant):
        value = observer.improvement(variant) if observer is not None else math.nan
        label = {"mimo": "observer mimo: RMS error of v0_hat, strain gauge / observer",
                 "paper": "observer paper (structured): strain gauge / observer"}[variant]
        # the structured gain cannot reach 5x by construction (docs/controller.md, section 5)
        bound = Bound(">=", 5.0, defined_for=OBSERVER_DOMAIN) if variant == "mimo" else None
        figures.append(Figure(f"observer.improvement.{variant}", label, value, "x", bound))
    for index in (0, 1):
        model = float(spectrum.freq_hz[index]) if spectrum is not None else math.nan
        found = spectrum.gyro_peaks[index][0] if spectrum is not None else math.nan
        figures.append(Figure(f"spectrum.f{index}_error", f"spectrum: f{index} peak {found:.3f} Hz vs beam model "
                              f"{model:.3f} Hz", abs(found - model) / model, "",
                              Bound("<=", 0.02, defined_for=F1_DOMAIN if index else None)))
    gyro_ratio = spectrum.gyro_ratio if spectrum is not None else math.nan
    figures += [
        Figure("spectrum.gyro_ratio", "step response: mode 1 / mode 0 amplitude in the gyro", gyro_ratio,
               "x", Bound(">=", 0.25, defined_for=GYRO_RATIO_DOMAIN)),
        Figure("spectrum.strain_ratio", "step response: mode 1 / mode 0 amplitude in the strain gauge",
               spectrum.strain_ratio if spectrum is not None else math.nan, "x",
               Bound("<=", gyro_ratio / 4.0, shown="<= gyro/4", defined_for=STRAIN_RATIO_DOMAIN)),
    ]
    return figures
