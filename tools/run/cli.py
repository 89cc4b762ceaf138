"""Run the paper's experiment (or a scenario) uncontrolled and controlled.

Default: IVECO Magirus DLK 55 CS at L = 53.2 m with a full cage (300 kg payload),
raised from 65 to 71 deg. Prints a table of metrics, writes metrics.json and PNG plots
like the paper's Fig. 2, 6, 7 and 8 into the output folder it names. Then runs the
controlled move over the CAN bus (plant and fixed-point ECU nodes in lock-step on
python-can's virtual bus, tools/hil/over_bus.py), writes its trace.log and the trace's
report beside the plots, and prints one line of its figures. With --check the exit code
is 1 when a figure misses its acceptance bound or the bus run differs from the direct one.

Everything is written into a hidden folder beside the output folder, which replaces it
(an earlier run's) only when the run is complete: a run that fails or is stopped
(SIGINT, SIGTERM: exit 130, 143) leaves no folder that looks complete.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from can_io.files import check_output_location, staged_folder, write_file, write_files
from firmware_ref.design.choices import OBSERVER_VARIANTS
from plant_emulator.lever import NAMED_PROFILES
from tools import argtypes
from tools.core import TABLES
from tools.errors import UserError

METRICS_NAME = "metrics.json"

@dataclass(frozen=True)
class Check:
    """One printed figure with its acceptance bound (None: reported only)."""

    label: str
    value: float
    unit: str
    bound: str | None = None
    passed: bool | None = None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=argtypes.existing_file, metavar="FILE",
                        help="scenario file (TOML, see docs/controller.md); options below override it")
    parser.add_argument("--length", type=float, metavar="M", help="ladder length L in m (default 53.2)")
    parser.add_argument("--payload", type=float, metavar="KG", help="cage payload in kg, 0..300 (default 300)")
    parser.add_argument("--profile", metavar="NAME", choices=tuple(NAMED_PROFILES),
                        help="lever profile: paper_raise_65_71 (default), raise_full, lower_full, ...")
    parser.add_argument("--observer", choices=OBSERVER_VARIANTS, help="disturbance observer variant (default mimo)")
    parser.add_argument("--seed", type=argtypes.seed, metavar="N", help="seed of the sensor noise (default 0)")
    parser.add_argument("--params", type=argtypes.existing_file, metavar="FILE", help="plant parameter file (TOML)")
    parser.add_argument("--tables", choices=TABLES,
                        help="the controller's tables: generated from --params (default) or the committed ones")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default out/run-L<length>-p<payload>-<profile>-s<seed>)")
    parser.add_argument("--no-plots", action="store_true",
                        help="no PNG plots and no trace report: print, write metrics.json and trace.log only")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when a figure misses its acceptance bound")


def _scenario(args: argparse.Namespace):
    from tools.core.scenario import Scenario
    from tools.core.scenario_file import load_scenario, with_options

    name, scenario = load_scenario(args.scenario) if args.scenario else ("paper", Scenario())
    return name, with_options(scenario, {
        "--length": ("length_m", args.length), "--payload": ("payload_kg", args.payload),
        "--profile": ("lever", args.profile), "--observer": ("observer", args.observer),
        "--seed": ("seed", args.seed)}, args.params, args.tables)


def _progress(message: str) -> None:
    print(f"  running: {message}", file=sys.stderr, flush=True)


def main(args: argparse.Namespace) -> int:
    from tools.core.loop import simulate
    from tools.core.scenario import with_changes

    name, scenario = _scenario(args)
    simulate(with_changes(scenario, duration_s=0.01))  # refuses a bad scenario before any output
    lever_name = scenario.lever if isinstance(scenario.lever, str) else name
    out = args.out or Path("out") / f"run-L{scenario.length_m:g}-p{scenario.payload_kg:g}-{lever_name}-s{scenario.seed}"
    check_output_location(out, "--out", folder=True)
    if out.is_dir() and any(out.iterdir()) and not (out / METRICS_NAME).is_file():
        raise UserError(f"--out {out}: is a folder that holds no earlier run (no {METRICS_NAME}), and a run replaces "
                        "its folder; choose a new or empty folder")
    with staged_folder(out) as staging:  # an interrupted or failed run leaves no folder that looks complete
        return _run(args, name, scenario, staging, out)


def _run(args: argparse.Namespace, name: str, scenario, staging: Path, out: Path) -> int:
    """The experiments, figures and bus run of ``main``, written into ``staging``
    (renamed to ``out`` when it returns)."""
    from tools.run import experiments, plots
    from tools.hil.over_bus import bus_line, run_over_bus
    from tools.trace.outputs import write_trace_report

    move = experiments.lever_move(scenario, progress=_progress)
    push = experiments.tip_push(scenario, progress=_progress)
    observer = experiments.observer_separation(scenario, progress=_progress) if scenario.length_m >= 40.0 else None
    spectrum = experiments.step_spectrum(scenario, progress=_progress)

    checks = _checks(move, push, observer, spectrum, scenario.length_m)
    _print_table(name, scenario, move, checks)
    written = [_write_json(staging / METRICS_NAME, scenario, checks)]
    if not args.no_plots:
        runs = move.runs
        figures = {
            staging / "fig7_cage_angle.png": plots.plot_cage_angle(
                [("uncontrolled (mode off)", runs["off"]), ("controlled (full)", runs["full"])]),
            staging / "fig8_tip_deflection.png": plots.plot_tip_deflection(
                [("uncontrolled", runs["off"]), ("feedforward only", runs["feedforward"]), ("controlled", runs["full"])]),
            staging / "fig6_observer.png": plots.plot_observer(observer.runs["mimo"] if observer else runs["full"]),
            staging / "fig2_spectrum.png": plots.plot_spectrum(spectrum),
        }
        write_files(figures)
        written += list(figures)
    _progress("the controlled move over the CAN bus")
    bus = run_over_bus(scenario, staging)
    print("\n" + bus_line(bus, move.peak["off"]))
    written.append(bus.trace)
    if not args.no_plots:
        written += write_trace_report(bus.trace, staging, html=True, shown_as=str(out / bus.trace.name))
    print(f"\nwrote {len(written)} files to {out}/: " + ", ".join(path.name for path in written))
    failed = [check.label for check in checks if check.passed is False]
    if not bus.identical:
        failed.append("the run over the CAN bus differs from the direct lock-step run")
    if failed:
        print("outside the acceptance bounds: " + "; ".join(failed))
    return 1 if (args.check and failed) else 0


def _checks(move, push, observer, spectrum, length_m: float) -> list[Check]:
    ratio = lambda value, bound: (f"<= {bound:.0%}", value <= bound)  # noqa: E731
    checks = [
        Check("peak |v| over the move, controlled / uncontrolled", move.peak_ratio("full"), "",
              *ratio(move.peak_ratio("full"), 0.35)),
        Check("peak |v| over the move, feedforward only / uncontrolled", move.peak_ratio("feedforward"), ""),
        Check("sway left once the reference stops, controlled / uncontrolled",
              move.residual_ratio("full"), "", *ratio(move.residual_ratio("full"), 0.03)),
        Check("sway left once the reference stops, feedforward only / uncontrolled",
              move.residual_ratio("feedforward"), ""),
        Check("tracking delay of the cage angle behind its reference (controlled)",
              move.tracking_delay_s["full"], "s"),
        Check("delay of the cage angle behind the lever's ideal angle (controlled)",
              move.lever_delay_s["full"], "s"),
    ]
    push_bound = ("<= 1 T0", push.settle_periods <= 1.0) if length_m >= 40.0 else (None, None)
    checks.append(Check("tip push: time to stay below 10 % of the uncontrolled peak",
                        push.settle_periods, "T0", *push_bound))
    if observer is not None:
        checks += [
            Check("observer mimo: RMS error of v0_hat, strain gauge / observer",
                  observer.improvement("mimo"), "x", ">= 5x", observer.improvement("mimo") >= 5.0),
            Check("observer paper (structured): strain gauge / observer", observer.improvement("paper"), "x"),
        ]
    for index in (0, 1):
        model = float(spectrum.freq_hz[index])
        found = spectrum.gyro_peaks[index][0]
        error = abs(found - model) / model
        checks.append(Check(f"spectrum: f{index} peak {found:.3f} Hz vs beam model {model:.3f} Hz",
                            error, "", "<= 2%", error <= 0.02))
    checks.append(Check("step response: mode 1 / mode 0 amplitude in the gyro", spectrum.gyro_ratio, "x",
                        ">= 0.25x", spectrum.gyro_ratio >= 0.25))
    checks.append(Check("step response: mode 1 / mode 0 amplitude in the strain gauge", spectrum.strain_ratio, "x",
                        "<= gyro/4", spectrum.strain_ratio <= spectrum.gyro_ratio / 4.0))
    return checks


def _format(check: Check) -> str:
    if check.unit == "":
        return f"{check.value:8.1%}"
    if check.unit == "x":
        return f"{check.value:8.2f}x"
    return f"{round(check.value, 2) + 0.0:8.2f} {check.unit}"


def _print_table(name: str, scenario, move, checks: list[Check]) -> None:
    print(f"scenario {name}: L = {scenario.length_m:g} m, payload {scenario.payload_kg:g} kg, "
          f"observer {scenario.observer}, seed {scenario.seed}")
    print(f"uncontrolled: peak |v| {move.peak['off']:.3f} m, residual {move.residual['off']:.3f} m; "
          f"controlled: peak {move.peak['full']:.3f} m, residual {move.residual['full'] * 1000:.1f} mm")
    width = max(len(check.label) for check in checks)
    print(f"\n{'figure':<{width}}  {'value':>10}  {'bound':<9} result")
    for check in checks:
        result = "" if check.passed is None else ("pass" if check.passed else "FAIL")
        print(f"{check.label:<{width}}  {_format(check):>10}  {check.bound or '':<9} {result}")


def _write_json(path: Path, scenario, checks: list[Check]) -> Path:
    document = {
        "scenario": {"length_m": scenario.length_m, "payload_kg": scenario.payload_kg,
                     "lever": scenario.lever if isinstance(scenario.lever, str) else scenario.lever.name,
                     "observer": scenario.observer, "seed": scenario.seed},
        "figures": [{"label": c.label, "value": None if not math.isfinite(c.value) else c.value,
                     "unit": c.unit, "bound": c.bound, "passed": c.passed} for c in checks],
    }
    write_file(path, json.dumps(document, indent=2))
    return path
