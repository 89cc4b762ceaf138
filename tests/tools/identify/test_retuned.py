"""The retuned acceptance (issue 16): on emulated ladders off the committed file, the tables generated
from the parameter file identified on that ladder meet every bound of campaigns/acceptance.toml, and
every bound the committed tables miss; and the round trip at the corners of the issue's +-15 %.

The plants are the acceptance campaign's cases that failed before the controller estimated the
strain gauge's sensitivity on line (stiffness x0.9 and x1.1 at 40-50 m: observer under 5x, residual
over 5 mm; docs/controller.md section 8); with the estimate (issue 15) the committed tables meet
those bounds too, so the tests compare the two where both are judged. Each is identified as a user
identifies a ladder (tools.campaign.identified.identify_ladder: candump traces of the ECU's
identification mode in the lock-step HIL at 53.2, 40 and 30 m, empty and full, then `ladder
identify`), and the campaign's own runs (tools.campaign.spec: [[grid.cases]] pairing each
stiffness with the committed tables and with its identified file; tools.campaign.evaluate) judge
both with the definitions of `ladder run`.
"""
from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import pytest

from plant_emulator.beam import modal_set
from plant_emulator.params import load_params, scaled_params
from tools.campaign.evaluate import evaluate
from tools.campaign.identified import identify_ladder
from tools.campaign.runs import run_key, seed_of
from tools.campaign.spec import load_spec
from tools.identify.core import identify
from tools.identify.experiment import PERTURBED, identification_valve, run_open_loop

#: the stiffness factors of the acceptance campaign's failing cases, and the identification seeds
STIFFNESS_FACTORS = (0.9, 1.1)
SEEDS = (1, 2)


@functools.lru_cache(maxsize=None)
def identified_file(stiffness_factor: float, seed: int, folder: Path) -> Path:
    path = folder / f"stiffness_{stiffness_factor:.2f}_seed{seed}.toml"
    identify_ladder(stiffness_factor, path, folder / f"traces_seed{seed}", seed)
    return path


def campaign_rows(folder: Path, grid: str, seed: int) -> dict[tuple[float, float, float, str, str], dict]:
    """The rows of a campaign of ``grid`` x the cases (each stiffness with the committed tables and
    with its identified file), by (length, payload, stiffness, lever, tables kind). Both runs of a
    case get one seed, from their inputs without the tables (whose file's path is temporary): the
    same noise on both tables, the same in every test session."""
    cases = "".join(f'[[grid.cases]]\nstiffness_factor = {factor}\ntables = "{tables}"\n'
                    for factor in STIFFNESS_FACTORS
                    for tables in ("committed", identified_file(factor, seed, folder).name))
    spec = folder / f"retuned_{seed}.toml"
    spec.write_text(f'name = "retuned"\n[grid]\n{grid}controller = ["fixed"]\n{cases}', encoding="utf-8")
    rows = {}
    for run in load_spec(spec).runs:
        inputs = {name: value for name, value in run.inputs.items() if name not in ("tables", "tables_sha256")}
        row = evaluate(dataclasses.replace(run, seed=seed_of(run_key(inputs))))
        assert row["error"] == "", row["error"]
        kind = "committed" if run.inputs["tables"] == "committed" else "identified"
        rows[(row["length_m"], row["payload_kg"], row["stiffness_factor"], row["lever"], kind)] = row
    return rows


def verdicts(row: dict) -> dict[str, bool]:
    return {key: value for key, value in row.items() if key.startswith("pass.") and value is not None}


def check_retuned(rows: dict) -> int:
    """Every run on its identified file meets every bound; where the committed tables miss one, the
    identified file's run of the same case meets it. Returns the number of bounds the committed tables miss."""
    missed = 0
    for (*case, kind), row in rows.items():
        if kind != "committed":
            continue
        retuned = rows[(*case, "identified")]
        failed = [key for key, passed in verdicts(row).items() if not passed]
        missed += len(failed)
        assert retuned["pass"], (case, [key for key, passed in verdicts(retuned).items() if not passed])
        assert all(verdicts(retuned)[key] for key in failed)
    return missed


@pytest.mark.slow
def test_the_identified_tables_meet_the_bounds_the_committed_ones_miss(tmp_path_factory):
    """40 and 45 m, both loads, the raise, both stiffness errors: the identified files (seed 1) meet
    every bound and every one the committed tables miss (none since the on-line estimate); at 40 m
    empty both give the observer over 5x (1.46-1.50x committed before the estimate)."""
    folder = tmp_path_factory.mktemp("retuned")
    rows = campaign_rows(folder, 'length_m = [40.0, 45.0]\npayload_kg = [0.0, 300.0]\n'
                                 'lever = ["paper_raise_65_71"]\n', SEEDS[0])
    assert check_retuned(rows) == 0  # the committed tables with the estimate miss none of them
    observer = {key: row["observer.improvement.mimo"] for key, row in rows.items() if key[:2] == (40.0, 0.0)}
    assert min(observer.values()) > 5.0


@pytest.mark.slow
def test_another_identification_seed_retunes_the_worst_case_too(tmp_path_factory):
    """40 m, empty cage, raise and lower (the observer's worst case: 1.46-1.50x committed before the
    on-line estimate, 6.2x with it), identified with seed 2: its noise, its file, every bound met."""
    folder = tmp_path_factory.mktemp("retuned")
    rows = campaign_rows(folder, 'length_m = [40.0]\npayload_kg = [0.0]\n'
                                 'lever = ["paper_raise_65_71", "paper_lower_71_65"]\n', SEEDS[1])
    assert check_retuned(rows) == 0


#: the corners of the issue's +-15 %: every perturbed value and damping ratio at one end, and the
#: frequencies' extremes (stiff and light, soft and heavy)
CORNERS = {
    "all -15 %": {key: 0.85 for key in (*PERTURBED, "damping.ratios")},
    "all +15 %": {key: 1.15 for key in (*PERTURBED, "damping.ratios")},
    "stiff, light": {"beam.stiffness_scale": 1.15, "beam.ladder_mass_kg": 0.85, "beam.cage_mass_kg": 0.85},
    "soft, heavy": {"beam.stiffness_scale": 0.85, "beam.ladder_mass_kg": 1.15, "beam.cage_mass_kg": 1.15},
}


def corner_params(factors: dict[str, float]):
    nominal = load_params()
    overrides: dict[str, object] = {}
    for key, factor in factors.items():
        section, _, name = key.partition(".")
        value = getattr(getattr(nominal, section), name)
        overrides[key] = [ratio * factor for ratio in value] if isinstance(value, tuple) else value * factor
    return load_params(None, overrides)


@pytest.mark.parametrize("corner", CORNERS)
@pytest.mark.parametrize("payload_kg", [0.0, 300.0])
@pytest.mark.parametrize("length_m", [53.2, 40.0, 30.0])
def test_the_round_trip_holds_at_the_corners_of_15_percent(corner, length_m, payload_kg):
    """The issue's bounds (frequencies 2 %, damping and gains 10 %; the overtone's strain gain where
    the fit determines it) on plants at the ends of +-15 %, the committed file as the prior."""
    plant = corner_params(CORNERS[corner])
    seed = 3 + list(CORNERS).index(corner)
    valve = identification_valve(load_params(), length_m, payload_kg, 60.0)
    recording, truth = run_open_loop(plant, length_m, payload_kg, 60.0, valve, seed)
    modes = identify(recording).modes
    for i in range(2):
        assert abs(modes.freq_hz[i].value / truth.freq_hz[i] - 1.0) < 0.02, ("f", i)
        assert abs(modes.damping[i].value / truth.damping[i] - 1.0) < 0.10, ("D", i)
        assert abs(modes.gyro_gain[i].value / truth.gyro_gain[i] - 1.0) < 0.10, ("gyro gain", i)
        if i == 0 or modes.strain_gain[i].determined(0.1):
            assert abs(modes.strain_gain[i].value / truth.strain_gain[i] - 1.0) < 0.10, ("strain gain", i)


@pytest.mark.slow
def test_the_committed_identified_file_is_what_its_module_writes(tmp_path):
    """campaigns/identified/stiffness_0.90.toml is `python -m tools.campaign.identified`'s output for
    x0.9: the same traces (their sha256 in [sources], exact: the lock-step HIL is reproducible to the
    bit from its seed), the same values marked identified (to 1e-9: the same fits on another BLAS may
    differ in the last digits); and its model's frequencies are the true ladder's within 2 % at the
    recorded lengths and loads."""
    from tools.campaign.identified import FOLDER, LENGTHS_M, PAYLOADS_KG, SEED, file_name, trace_name

    written = identify_ladder(0.9, tmp_path / file_name(0.9), tmp_path / "traces", SEED)
    committed = load_params(FOLDER / file_name(0.9))
    assert committed.sources == written.sources
    assert [source.split()[0] for source in committed.sources] == [
        trace_name(0.9, length_m, payload_kg) for length_m in LENGTHS_M for payload_kg in PAYLOADS_KG]
    assert committed.provenance == written.provenance
    identified = [key for key, kind in committed.provenance.items() if kind == "identified"]
    assert len(identified) >= 7
    for key in identified:
        section, _, name = key.partition(".")
        value = getattr(getattr(committed, section), name)
        assert getattr(getattr(written, section), name) == pytest.approx(value, rel=1e-9), key
    truth = scaled_params(None, 0.9)
    for length_m in LENGTHS_M:
        for payload_kg in PAYLOADS_KG:
            true_hz, model_hz = (modal_set(params.beam, length_m, params.beam.cage_mass_kg + payload_kg, 2).freq_hz
                                 for params in (truth, committed))
            assert model_hz == pytest.approx(true_hz, rel=0.02), (length_m, payload_kg)


def test_a_recording_that_fails_names_its_command_line(capsys):
    """A verb the module runs that fails (here a length the ladder cannot reach) stops it with the
    verb's own one-line error and the command line that failed."""
    from tools.campaign.identified import ladder
    from tools.errors import UserError

    with pytest.raises(UserError, match=r"^`ladder hil --length 99 --duration 0\.1 --quiet` failed with exit code 2"):
        ladder(["hil", "--length", "99", "--duration", "0.1", "--quiet"], report=False)
    assert "ladder hil: error: --length" in capsys.readouterr().err
