"""The identified parameter files of ``campaigns/acceptance_identified.toml`` (docs/controller.md,
section 8): each stiffness case of the acceptance campaign's ladder, identified on the emulator.

For each factor of STIFFNESS_FACTORS the emulated ladder ``scaled_params(None, factor)`` (the plant of
that case of ``campaigns/acceptance.toml``) runs the identification experiment open loop
(``tools.identify.experiment``: identification_valve from START_ANGLE_DEG, seed SEED) at every length
of LENGTHS_M and load of PAYLOADS_KG; ``tools.identify.core.identify`` estimates each recording,
``tools.identify.params_fit.fit_params`` fits the committed file's values to them and ``write_params``
writes ``campaigns/identified/stiffness_<factor>.toml``. Deterministic (the seed, the emulator, the
fits): ``python -m tools.campaign.identified`` regenerates the committed files (about 4 s a file).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from plant_emulator.params import PlantParams, load_params, scaled_params

#: the stiffness factors of campaigns/acceptance.toml, each a ladder to identify
STIFFNESS_FACTORS = (0.9, 1.0, 1.1)
#: where the experiment is recorded: lengths (m) and cage loads (kg); two loads tell stiffness from mass
LENGTHS_M = (53.2, 40.0, 30.0)
PAYLOADS_KG = (0.0, 300.0)
#: the angle the experiment starts from (deg) and the seed of the sensors' noise
START_ANGLE_DEG = 60.0
SEED = 7
#: the folder of the committed identified files
FOLDER = Path(__file__).resolve().parents[2] / "campaigns" / "identified"


def file_name(stiffness_factor: float) -> str:
    """The identified file's name of a stiffness case, e.g. ``stiffness_0.90.toml``."""
    return f"stiffness_{stiffness_factor:.2f}.toml"


def identify_ladder(plant: PlantParams, out: Path, seed: int = SEED, lengths_m: Sequence[float] = LENGTHS_M,
                    payloads_kg: Sequence[float] = PAYLOADS_KG) -> PlantParams:
    """Record the identification experiment on the emulated ladder ``plant`` at each length (m) and
    load (kg), identify each recording with the committed file as the prior, fit the file's values to
    them and write the parameter file ``out``; returns it loaded back."""
    from tools.identify.core import identify
    from tools.identify.experiment import identification_valve, run_open_loop
    from tools.identify.params_fit import fit_params, write_params

    prior = load_params()
    found = []
    for length_m in lengths_m:
        for payload_kg in payloads_kg:
            valve = identification_valve(prior, length_m, payload_kg, START_ANGLE_DEG)
            recording, _ = run_open_loop(plant, length_m, payload_kg, START_ANGLE_DEG, valve, seed)
            found.append(identify(recording, prior))
    return write_params(fit_params(found, prior), [identification.source for identification in found], out)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.campaign.identified", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=FOLDER, metavar="DIR",
                        help="the folder to write into (default: the committed campaigns/identified/)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for factor in STIFFNESS_FACTORS:
        path = args.out / file_name(factor)
        identified = identify_ladder(scaled_params(None, factor), path)
        print(f"{path}: stiffness x{factor:.2f} identified as stiffness_scale {identified.beam.stiffness_scale:.4f}",
              file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
