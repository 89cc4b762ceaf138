"""Identify the ladder's parameters from CAN traces and write a parameter file.

  ladder identify TRACE [TRACE...] --out params.toml [--plots DIR] [--prior FILE] [--quiet]

Each TRACE is one recording of the identification experiment at one ladder length and one
cage load (candump -L .log, ASC, BLF, MF4, TRC, CSV, as `ladder trace` reads them; the DBC
signals only: the valve command, angle encoder, strain gauge, tip gyro, length and load).
For each it prints f0, f1, D0, D1, the modal gains of both modes in strain and gyro, the gyro
bias, k_A per excitation and tau_A, each with its 95 % interval (values whose interval is
wider than 10 % are marked "not determined" and left out of the file's fit), and the
fit's residual RMS in the sensors' units. Then it fits the parameter file to all recordings
(at least two cage loads: empty and full) and writes it atomically: a copy of the prior
(default: the committed plant_emulator/params/dlk55cs.toml) with the fitted values marked
identified and the traces named with their sha256 in [sources] recordings; `ladder tables
generate --params FILE` and `ladder run --params FILE` take it. With --plots DIR: per trace
the measured vs model response and the spectra, as PNG. Method: docs/identify.md.

Exit codes: 0 written, 2 bad input (a trace that cannot be identified says what to record).
"""
from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from tools import progress
from tools.argtypes import existing_file

if TYPE_CHECKING:
    from plant_emulator.params import PlantParams
    from tools.identify.core import Identification
    from tools.identify.estimate import Estimate

#: an interval wider than this share of its value: "not determined" (the file keeps the prior's value)
DETERMINED_WITHIN = 0.1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The traces, --out, --plots, --prior and --quiet."""
    parser.add_argument("traces", nargs="+", type=existing_file, metavar="TRACE",
                        help="a CAN trace of the identification experiment at one length and load")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE",
                        help="the parameter file to write (TOML, the project's format)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="also write per trace TRACE.response.png and TRACE.spectra.png into DIR")
    parser.add_argument("--prior", type=existing_file, default=None, metavar="FILE",
                        help="the parameter file the fit starts from and copies (default: the committed dlk55cs.toml)")
    progress.add_quiet_argument(parser)


def main(args: argparse.Namespace) -> int:
    from can_io.files import check_output_location, write_files
    from plant_emulator.params import load_params
    from tools.identify.core import identify
    from tools.identify.params_fit import fit_params, write_params
    from tools.identify.signals import IdentifyError, recording_from_trace

    check_output_location(args.out, "--out")
    if args.plots is not None:
        check_output_location(args.plots, "--plots", folder=True)
    prior = load_params(args.prior)
    names = [Path(trace).name for trace in args.traces]
    if args.plots is not None and len(set(names)) < len(names):
        twice = next(name for name in names if names.count(name) > 1)
        raise IdentifyError(f"two traces are named {twice}: --plots names its files after the traces; "
                            "rename one (or leave --plots out)")
    found: list[Identification] = []
    figures: dict[Path, str | bytes] = {}
    read: dict[str, Path] = {}  # sha256 -> trace
    with progress.bar(total=len(args.traces), desc="ladder identify", unit="trace",
                      quiet=progress.is_quiet(args)) as shown:
        for trace in args.traces:
            recording = recording_from_trace(trace)
            if recording.sha256 in read:
                raise IdentifyError(f"{trace}: the same recording as {read[recording.sha256]} (sha256 "
                                    f"{recording.sha256}); give each trace once")
            read[recording.sha256] = trace
            identification = identify(recording, prior)  # its errors name the trace (recording.source)
            found.append(identification)
            print(identification_table(identification))
            if args.plots is not None:
                from tools.identify.plots import recording_figures

                figures.update({args.plots / f"{Path(trace).name}.{suffix}": png
                                for suffix, png in recording_figures(recording, identification, prior).items()})
            shown.update(1)
    overrides = fit_params(found, prior)
    written = write_params(overrides, [identification.source for identification in found], args.out, args.prior)
    write_files(figures)
    print(file_table(overrides, prior, written, args.out))
    return 0


def _interval(estimate: Estimate, scale: float = 1.0) -> tuple[str, str, str]:
    """(value, +- 95 % half-width, "" or "not determined") in the display unit (times ``scale``)."""
    flag = "" if estimate.determined(DETERMINED_WITHIN) else "not determined"
    return f"{estimate.value * scale:.6g}", f"+- {estimate.ci95 * scale:.2g}", flag


def identification_table(found: Identification) -> str:
    """The text table of one recording's estimates with their 95 % intervals and residuals."""
    modes, actuator = found.modes, found.actuator
    rows: list[tuple[str, tuple[str, str, str], str]] = []
    for i, (freq, damping, strain, gyro) in enumerate(zip(modes.freq_hz, modes.damping, modes.strain_gain,
                                                             modes.gyro_gain)):
        rows += [(f"f{i}", _interval(freq), "Hz"), (f"D{i}", _interval(damping), "-"),
                 (f"strain gain b{i}", _interval(strain), "microstrain/(rad/s^2)"),
                 (f"gyro gain g{i}", _interval(gyro), "s^2")]
    rows.append(("gyro bias", _interval(found.gyro_bias_rad_s, 180.0 / math.pi), "deg/s"))
    for k, (gain, angle) in enumerate(zip(actuator.gains_rad_s, actuator.angles_rad), start=1):
        rows.append((f"k_A excitation {k} at {math.degrees(angle):.2f} deg", _interval(gain, 180.0 / math.pi),
                     "deg/s per unit"))
    rows.append(("tau_A", _interval(actuator.tau_s, 1000.0), "ms"))
    lines = [f"{found.source}: L = {found.length_m:g} m, load {found.payload_kg:g} kg",
             f"  {'quantity':<32} {'value':>12} {'95 % interval':>14}  {'unit':<22} note"]
    lines += [f"  {name:<32} {value:>12} {ci:>14}  {unit:<22} {flag}".rstrip()
              for name, (value, ci, flag), unit in rows]
    lines += [f"  residual RMS: strain {modes.rms_strain:.3g} microstrain, gyro "
              f"{math.degrees(modes.rms_gyro):.3g} deg/s, angle {math.degrees(actuator.rms_rad):.3g} deg", ""]
    return "\n".join(lines)


def file_table(overrides: dict[str, object], prior: PlantParams, written: PlantParams, out: Path) -> str:
    """What the written file changes against the prior: each fitted value, prior and identified."""
    lines = [f"{out}: written, {len(written.sources)} recordings in [sources]; identified values:",
             f"  {'key':<46} {'prior':>12} {'identified':>12} {'change':>8}"]
    for key in overrides:
        section, _, name = key.partition(".")
        before, after = getattr(getattr(prior, section), name), getattr(getattr(written, section), name)
        pairs: Sequence[tuple[float, float]] = (list(zip(before, after))[:prior.beam.mode_count]
                                                if isinstance(before, tuple) else [(before, after)])
        for index, (old, new) in enumerate(pairs):
            shown = f"{key}[{index}]" if isinstance(before, tuple) else key
            lines.append(f"  {shown:<46} {old:>12.6g} {new:>12.6g} {(new / old - 1.0) * 100.0:>+7.2f} %")
    return "\n".join(lines)
