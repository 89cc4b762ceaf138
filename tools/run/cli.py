"""Run the paper's experiment (or a scenario) uncontrolled and controlled.

Default: IVECO Magirus DLK 55 CS at L = 53.2 m with a full cage (300 kg payload),
raised from 65 to 71 deg. Runs the experiments, then the controlled move over the CAN
bus (plant and fixed-point ECU nodes in lock-step on python-can's virtual bus,
tools/hil/over_bus.py), and prints the scenario that ran, a table of figures with their
acceptance bounds (each judged where it is defined, "n/a" elsewhere: docs/controller.md,
section 8) and one line of the bus run. Writes into the output folder it names
metrics.json, trace.log and (unless --no-plots) PNG plots like the paper's Fig. 2, 6, 7
and 8, the trace's report and report.html, one page with all of them. With --check the
exit code is 1 when a figure misses its bound or the bus run differs from the direct one.
A scenario with bus faults (``[[frame_fault]]``, ``jitter_us``, ``error_frames_per_s``) also
runs its controlled move over the lock-step bus with them, by the run's controller, and its
table gets the campaign's figures ``bus.peak_ratio.full`` and ``bus.residual_m.full``.

Everything is written into a hidden folder beside the output folder, which replaces it
(an earlier run's) only when the run is complete: a run that fails or is stopped
(SIGINT, SIGTERM: exit 130, 143) leaves no folder that looks complete.
"""
from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from can_io.files import check_output_location, staged_folder, write_file, write_files
from firmware_ref.design.choices import OBSERVER_VARIANTS
from tools import argtypes, progress
from tools.core import LOOP_CONTROLLERS
from tools.errors import UserError

METRICS_NAME = "metrics.json"
PAGE_NAME = "report.html"
#: the scenario's name when neither --scenario nor an option changes the paper's experiment
PAPER = "paper"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=argtypes.existing_file, metavar="FILE",
                        help="scenario file (TOML, see docs/controller.md); options below override it")
    parser.add_argument("--length", type=float, metavar="M", help="ladder length L in m (default 53.2)")
    parser.add_argument("--payload", type=float, metavar="KG", help="cage payload in kg, 0..300 (default 300)")
    argtypes.add_profile_argument(parser)
    parser.add_argument("--observer", choices=OBSERVER_VARIANTS, help="disturbance observer variant (default mimo)")
    parser.add_argument("--controller", choices=LOOP_CONTROLLERS,
                        help="the controller of the experiments without a bus: the design model (default), the "
                             "fixed-point cycle or its C twin (a campaign's worst case names its own); the run over "
                             "the CAN bus is always the fixed-point ECU node")
    parser.add_argument("--seed", type=argtypes.seed, metavar="N", help="seed of the sensor noise (default 0)")
    parser.add_argument("--params", type=argtypes.existing_file, metavar="FILE", help="plant parameter file (TOML)")
    parser.add_argument("--tables", type=argtypes.tables_choice, metavar="params|committed|FILE",
                        help=argtypes.TABLES_HELP)
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default out/run-L<length>-p<payload>-<profile>-s<seed>)")
    parser.add_argument("--no-plots", action="store_true",
                        help="no PNG plots, no trace report and no report.html: "
                             "print, write metrics.json and trace.log only")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when a figure misses its acceptance bound (where the bound is defined)")
    progress.add_quiet_argument(parser)
    # every option as (dest, flag): the command line recorded in metrics.json
    parser.set_defaults(run_options=tuple((action.dest, action.option_strings[-1]) for action in parser._actions
                                          if action.option_strings and action.dest != "help"))


def _scenario(args: argparse.Namespace):
    """(name, Scenario): the scenario file's (or the paper's) with the options, the name
    followed by the options that changed it (``paper with --length 40``)."""
    from tools.core.scenario import Scenario
    from tools.core.scenario_file import load_scenario, with_options

    name, base = load_scenario(args.scenario) if args.scenario else (PAPER, Scenario())
    options = {"--length": ("length_m", args.length), "--payload": ("payload_kg", args.payload),
               "--profile": ("lever", args.profile), "--observer": ("observer", args.observer),
               "--seed": ("seed", args.seed)}
    scenario = with_options(base, options, args.params, args.tables)
    changed = [f"{option} {value:g}" if isinstance(value, float) else f"{option} {value}"
               for option, (key, value) in options.items() if value is not None and getattr(base, key) != value]
    changed += [f"{option} {value}" for option, value in (("--params", args.params), ("--tables", args.tables),
                                                          ("--controller", args.controller)) if value is not None]
    return (f"{name} with {' '.join(changed)}" if changed else name), scenario


def command_line(args: argparse.Namespace) -> str:
    """The ``ladder run`` command line that repeats this run (the options given)."""
    words = ["ladder", "run"]
    for dest, flag in args.run_options:
        value = getattr(args, dest)
        if value is True:
            words.append(flag)
        elif value not in (None, False):
            words += [flag, str(value)]
    return shlex.join(words)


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
    from tools.core.loop import SIMULATORS
    from tools.core.scenario import with_changes
    from tools.hil.over_bus import bus_line, run_over_bus
    from tools.run import acceptance, experiments, metrics_file
    from tools.run.table import judge, table_text

    with_observer = scenario.length_m >= acceptance.OBSERVER_MIN_LENGTH_M
    with_bus_faults = experiments.on_bus(scenario)
    # move, push, observer, step response, the move over the bus with its faults, bus
    steps = 3 + 2 + (2 if with_observer else 0) + 1 + (1 if with_bus_faults else 0) + 1
    with progress.bar(total=steps, desc="ladder run", unit="run", quiet=progress.is_quiet(args)) as shown:
        steps_done = _Steps(shown)
        simulator = SIMULATORS[args.controller or "design"]
        move = experiments.lever_move(scenario, progress=steps_done, simulator=simulator)
        push = experiments.tip_push(scenario, progress=steps_done, simulator=simulator)
        observer = (experiments.observer_separation(scenario, progress=steps_done, simulator=simulator)
                    if with_observer else None)
        spectrum = experiments.step_spectrum(scenario, progress=steps_done)
        # the campaign's bus figures (its frame faults, jitter, error frames), by this run's controller
        faulted = (experiments.bus_move(with_changes(scenario, controller=args.controller or "design"),
                                        progress=steps_done) if with_bus_faults else None)
        steps_done("the controlled move over the CAN bus")
        bus = run_over_bus(scenario, staging)
        shown.update(1)
    figures = acceptance.run_figures(move, push, observer, spectrum, scenario.observer)
    if faulted is not None:
        figures += acceptance.bus_figures(move, faulted)
    rows = [judge(figure, scenario.length_m, scenario.payload_kg) for figure in figures]
    table = table_text(rows)
    summary = _summary(name, scenario, move)
    print(summary + "\n\n" + table)
    written = [staging / METRICS_NAME]
    write_file(written[0], metrics_file.document_text(rows, scenario, command_line(args)))
    print("\n" + bus_line(bus, move.peak["off"]))
    written.append(bus.trace)
    if not args.no_plots:
        written += _write_plots_and_page(staging, out, scenario, summary + "\n\n" + table, move, observer, spectrum,
                                         bus.trace)
    print(f"\nwrote {len(written)} files to {out}/: " + ", ".join(path.name for path in written))
    failed = [row.figure.label for row in rows if row.failed]
    if not bus.identical:
        failed.append("the run over the CAN bus differs from the direct lock-step run")
    if failed:
        print("outside the acceptance bounds: " + "; ".join(failed))
    return 1 if (args.check and failed) else 0


class _Steps:
    """The experiments' progress callback on a tqdm bar: a call names the step that
    starts, so the step before it is done."""

    def __init__(self, shown) -> None:
        self._shown = shown
        self._started = False

    def __call__(self, message: str) -> None:
        if self._started:
            self._shown.update(1)
        self._started = True
        self._shown.set_postfix_str(message)


def _write_plots_and_page(staging: Path, out: Path, scenario, table: str, move, observer, spectrum,
                          trace: Path) -> list[Path]:
    """The PNG plots, the trace's report files and the run's page (PAGE_NAME); the paths written."""
    from tools.run import page, plots
    from tools.trace.outputs import write_trace_report

    runs = move.runs
    figures = {
        staging / "fig7_cage_angle.png": plots.plot_cage_angle(
            [("uncontrolled (mode off)", runs["off"]), ("controlled (full)", runs["full"])]),
        staging / "fig8_tip_deflection.png": plots.plot_tip_deflection(
            [("uncontrolled", runs["off"]), ("feedforward only", runs["feedforward"]), ("controlled", runs["full"])]),
        staging / "fig6_observer.png": plots.plot_observer(
            observer.runs[scenario.observer] if observer else runs["full"]),
        staging / "fig2_spectrum.png": plots.plot_spectrum(spectrum),
    }
    written, report = write_trace_report(trace, staging, html=True, shown_as=str(out / trace.name))
    files: dict[Path, str | bytes] = {**figures, staging / PAGE_NAME: page.run_page(
        f"ladder run: {out.name}", table, figures, report)}
    write_files(files)
    return [*figures, *written, staging / PAGE_NAME]


def _summary(name: str, scenario, move) -> str:
    """The banner: the scenario that ran, and the sway of the move uncontrolled and controlled."""
    lever = scenario.lever if isinstance(scenario.lever, str) else scenario.lever.name
    return (f"scenario {name}: L = {scenario.length_m:g} m, payload {scenario.payload_kg:g} kg, profile {lever}, "
            f"observer {scenario.observer}, seed {scenario.seed}\n"
            f"uncontrolled: peak |v| {move.peak['off']:.3f} m, residual {move.residual['off']:.3f} m; "
            f"controlled: peak {move.peak['full']:.3f} m, residual {move.residual['full'] * 1000:.1f} mm")
