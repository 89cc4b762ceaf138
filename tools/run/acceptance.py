"""The figures of ``ladder run`` and their acceptance bounds, each with the lengths and
loads where it is defined and why (measured on the nominal plant: docs/controller.md,
section 8, "Where each bound applies")."""
from __future__ import annotations

import math

from tools.run.experiments import MoveFigures, ObserverFigures, PushFigures, SpectrumFigures
from tools.run.table import Bound, Domain, Figure

#: where the paper's observer experiment (Fig. 6) is run and bounded, m
OBSERVER_MIN_LENGTH_M = 40.0

#: the controlled peak is set by the reference's acceleration (fixed trajectory windows),
#: the uncontrolled one by how the lever move meets T0
PEAK_KNOWN_LIMIT = Domain(
    "the trajectory generator's windows are fixed (tuned at 53.2 m with a full cage, 27 %); an empty cage "
    "shortens T0 to 2.78 s against the 2.31 s lever move, the uncontrolled swing drops and the controlled "
    "peak does not: 35.7 %", min_length_m=52.0, max_payload_kg=50.0)
RESIDUAL_DOMAIN = Domain(
    "at 12 m the uncontrolled move leaves only 11-15 mm after the stop (the move spans 4 T0), and 3 % of "
    "it is under the controlled loop's noise floor, about 0.6 mm (sensor noise through the capped feedback)",
    min_length_m=13.0)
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


def run_figures(move: MoveFigures, push: PushFigures, observer: ObserverFigures | None,
                spectrum: SpectrumFigures, observer_variant: str) -> list[Figure]:
    """Every figure of one run, in the printed order; ``observer``: None when the
    observer experiment did not run (then its rows have no value); ``observer_variant``:
    the observer of this run (its row comes first)."""
    figures = [
        Figure("move.peak_ratio.full", "peak |v| over the move, controlled / uncontrolled",
               move.peak_ratio("full"), "", Bound("<=", 0.35, known_limit=PEAK_KNOWN_LIMIT)),
        Figure("move.peak_ratio.feedforward", "peak |v| over the move, feedforward only / uncontrolled",
               move.peak_ratio("feedforward"), ""),
        Figure("move.residual_ratio.full", "sway left once the reference stops, controlled / uncontrolled",
               move.residual_ratio("full"), "", Bound("<=", 0.03, defined_for=RESIDUAL_DOMAIN)),
        Figure("move.residual_ratio.feedforward", "sway left once the reference stops, feedforward only / uncontrolled",
               move.residual_ratio("feedforward"), ""),
        Figure("move.tracking_delay_s.full", "tracking delay of the cage angle behind its reference (controlled)",
               move.tracking_delay_s["full"], "s"),
        Figure("move.lever_delay_s.full", "delay of the cage angle behind the lever's ideal angle (controlled)",
               move.lever_delay_s["full"], "s"),
        Figure("push.settle_periods", "tip push: time to stay below 10 % of the uncontrolled peak",
               push.settle_periods, "T0", Bound("<=", 1.0)),
    ]
    for variant in sorted(("mimo", "paper"), key=lambda name: name != observer_variant):
        value = observer.improvement(variant) if observer is not None else math.nan
        label = {"mimo": "observer mimo: RMS error of v0_hat, strain gauge / observer",
                 "paper": "observer paper (structured): strain gauge / observer"}[variant]
        # the structured gain cannot reach 5x by construction (docs/controller.md, section 5)
        bound = Bound(">=", 5.0, defined_for=OBSERVER_DOMAIN) if variant == "mimo" else None
        figures.append(Figure(f"observer.improvement.{variant}", label, value, "x", bound))
    for index in (0, 1):
        model = float(spectrum.freq_hz[index])
        found = spectrum.gyro_peaks[index][0]
        figures.append(Figure(f"spectrum.f{index}_error", f"spectrum: f{index} peak {found:.3f} Hz vs beam model "
                              f"{model:.3f} Hz", abs(found - model) / model, "",
                              Bound("<=", 0.02, defined_for=F1_DOMAIN if index else None)))
    figures += [
        Figure("spectrum.gyro_ratio", "step response: mode 1 / mode 0 amplitude in the gyro", spectrum.gyro_ratio,
               "x", Bound(">=", 0.25, defined_for=GYRO_RATIO_DOMAIN)),
        Figure("spectrum.strain_ratio", "step response: mode 1 / mode 0 amplitude in the strain gauge",
               spectrum.strain_ratio, "x", Bound("<=", spectrum.gyro_ratio / 4.0, shown="<= gyro/4")),
    ]
    return figures
