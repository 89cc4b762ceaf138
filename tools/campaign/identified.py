"""The identified parameter files of ``campaigns/acceptance_identified.toml`` (docs/controller.md,
section 8): each stiffness case of the acceptance campaign's ladder, identified on the emulator the
way a user identifies a real ladder (docs/identify.md, *Recording an experiment*).

For each factor of STIFFNESS_FACTORS the emulated ladder is the committed parameter file with that
``stiffness_factor`` (a scenario file of that one key, as the acceptance campaign's runs set it).
At every length of LENGTHS_M and load of PAYLOADS_KG the ECU runs its identification mode in the
lock-step HIL and the bus is recorded as a candump log::

    ladder hil --scenario stiffness_0.90.scenario.toml --mode identify --profile identify
               --length 40 --payload 0 --seed 7 --trace stiffness_0.90_40m_0kg.log --quiet

(run in this process through ``tools.cli.main``), then the verb identifies the six traces and
writes the file, each trace named with its sha256 in ``[sources]``::

    ladder identify stiffness_0.90_*.log --out campaigns/identified/stiffness_0.90.toml --quiet

Deterministic: the lock-step HIL is reproducible to the bit from its seed, so the same command
writes the same traces (the same sha256) and the same files byte for byte.
``python -m tools.campaign.identified [--out DIR] [--traces DIR]`` (``make identified``) regenerates
the committed files: 47 s for the three interpreted (16 s a file: 6 runs of 51 s simulated,
about 2.5 s each, and the identification), on one core of the shared 2-core machine. The traces (six of 2 MB a
file) go to ``--traces DIR``, by default a temporary folder removed afterwards.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import shlex
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from plant_emulator.params import PlantParams, load_params
from tools.errors import UserError

#: the stiffness factors of campaigns/acceptance.toml, each a ladder to identify
STIFFNESS_FACTORS = (0.9, 1.0, 1.1)
#: where the experiment is recorded: lengths (m) and cage loads (kg); two loads tell stiffness from mass
LENGTHS_M = (53.2, 40.0, 30.0)
PAYLOADS_KG = (0.0, 300.0)
#: the seed of every recording (the sensors' noise and bias, the frames' jitter)
SEED = 7
#: the folder of the committed identified files
FOLDER = Path(__file__).resolve().parents[2] / "campaigns" / "identified"


def file_name(stiffness_factor: float) -> str:
    """The identified file's name of a stiffness case, e.g. ``stiffness_0.90.toml``."""
    return f"stiffness_{stiffness_factor:.2f}.toml"


def trace_name(stiffness_factor: float, length_m: float, payload_kg: float) -> str:
    """The trace's name of one recording (length in m, load in kg), e.g. ``stiffness_0.90_40m_0kg.log``
    (candump -L): the name ``[sources]`` gives it."""
    return f"stiffness_{stiffness_factor:.2f}_{length_m:g}m_{payload_kg:g}kg.log"


def ladder(argv: Sequence[str], report: bool = True) -> None:
    """Run ``ladder ARGV`` in this process (``tools.cli.main``), its report on stdout unless
    ``report`` is False; UserError with the command line if it fails (the verb has printed why)."""
    from tools import cli

    printed = contextlib.nullcontext() if report else contextlib.redirect_stdout(io.StringIO())
    with printed:
        code = cli.main(list(argv))
    if code != 0:
        raise UserError(f"`ladder {shlex.join(argv)}` failed with exit code {code} (its error is above)", code)


def record_traces(stiffness_factor: float, folder: Path, seed: int = SEED, lengths_m: Sequence[float] = LENGTHS_M,
                  payloads_kg: Sequence[float] = PAYLOADS_KG) -> list[Path]:
    """Record the ECU's identification mode (lock-step `ladder hil --mode identify --profile identify`)
    on the committed ladder with ``stiffness_factor`` at each length (m) and load (kg), from the
    profile's 60 deg with ``seed``: one candump trace each in ``folder`` (created), named by
    :func:`trace_name`, beside the scenario file of the plant; returns the traces' paths."""
    folder.mkdir(parents=True, exist_ok=True)
    scenario = folder / f"stiffness_{stiffness_factor:.2f}.scenario.toml"
    scenario.write_text(f"# the emulated ladder of campaigns/acceptance.toml's case stiffness x{stiffness_factor:.2f}\n"
                        f"stiffness_factor = {stiffness_factor!r}\n", encoding="utf-8")
    traces = []
    for length_m in lengths_m:
        for payload_kg in payloads_kg:
            trace = folder / trace_name(stiffness_factor, length_m, payload_kg)
            ladder(["hil", "--scenario", str(scenario), "--mode", "identify", "--profile", "identify",
                    "--length", f"{length_m:g}", "--payload", f"{payload_kg:g}", "--seed", str(seed),
                    "--trace", str(trace), "--quiet"], report=False)
            traces.append(trace)
    return traces


def identify_ladder(stiffness_factor: float, out: Path, traces_folder: Path, seed: int = SEED,
                    lengths_m: Sequence[float] = LENGTHS_M, payloads_kg: Sequence[float] = PAYLOADS_KG,
                    report: bool = False) -> PlantParams:
    """Record the traces of the ladder with ``stiffness_factor`` into ``traces_folder``
    (:func:`record_traces`) and identify them with `ladder identify TRACE... --out OUT` (the
    committed file as the prior; its report on stdout if ``report``); returns the file written."""
    traces = record_traces(stiffness_factor, traces_folder, seed, lengths_m, payloads_kg)
    ladder(["identify", *map(str, traces), "--out", str(out), "--quiet"], report)
    return load_params(out)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.campaign.identified", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=FOLDER, metavar="DIR",
                        help="the folder to write into (default: the committed campaigns/identified/)")
    parser.add_argument("--traces", type=Path, default=None, metavar="DIR",
                        help="the folder to keep the traces in (default: a temporary folder, removed afterwards)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        traces = args.traces or Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="ladder-identified-")))
        for factor in STIFFNESS_FACTORS:
            path = args.out / file_name(factor)
            try:
                identified = identify_ladder(factor, path, traces, report=True)
            except UserError as error:
                print(f"python -m tools.campaign.identified: error: {error}", file=sys.stderr)
                return error.exit_code
            print(f"{path}: stiffness x{factor:.2f} identified as stiffness_scale "
                  f"{identified.beam.stiffness_scale:.4f} from {len(identified.sources)} traces in {traces}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
