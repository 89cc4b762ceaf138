"""The campaign file: its grid and Monte Carlo expansion, the runs' identity, the uncertainty labels and
a clear ConfigError for every mistake."""
from __future__ import annotations

import hashlib
import itertools
import math
import re
from pathlib import Path

import pytest

from plant_emulator.config import ConfigError
from tools.campaign.runs import run_key, seed_of
from tools.campaign.spec import MAX_RUNS, axes, load_spec

CAMPAIGNS = Path(__file__).resolve().parents[3] / "campaigns"


def _spec(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


GRID = """
name = "grid"
[grid]
lever = ["paper_raise_65_71", "paper_lower_71_65"]
length_m = [40, 53.2]
stiffness_factor = [0.9, 1.0, 1.1]
"""


def test_a_grid_is_the_cartesian_product_in_axes_order_with_every_input_named(tmp_path):
    path = _spec(tmp_path, GRID)
    campaign = load_spec(path)
    assert campaign.name == "grid"
    assert campaign.source_sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    # AXES order (length, stiffness, ..., lever), the first slowest, whatever the file's order
    expected = list(itertools.product([40.0, 53.2], [0.9, 1.0, 1.1], ["paper_raise_65_71", "paper_lower_71_65"]))
    assert [(r.inputs["length_m"], r.inputs["stiffness_factor"], r.inputs["lever"]) for r in campaign.runs] == expected
    assert [run.index for run in campaign.runs] == list(range(12))
    names = {tuple(run.inputs) for run in campaign.runs}
    assert len(names) == 1 and set(axes()) <= set(next(iter(names)))
    for run in campaign.runs:
        assert run.key == run_key(run.inputs) and run.seed == seed_of(run.key)
        assert run.inputs["payload_kg"] == 300.0 and run.inputs["controller"] == "fixed"  # the paper's defaults
        assert isinstance(run.inputs["length_m"], float)  # an integer in the file is the float axis's value
    assert len({run.key for run in campaign.runs}) == 12


def test_the_uncertainty_label_names_the_non_default_axes_other_than_length_and_load(tmp_path):
    runs = load_spec(_spec(tmp_path, GRID)).runs
    labels = {(r.inputs["stiffness_factor"], r.inputs["lever"]): r.inputs["uncertainty"] for r in runs}
    assert labels[(1.0, "paper_raise_65_71")] == "nominal"
    assert labels[(0.9, "paper_raise_65_71")] == "stiffness x0.90"
    assert labels[(1.1, "paper_lower_71_65")] == "stiffness x1.10, lever paper_lower_71_65"
    only = load_spec(_spec(tmp_path, GRID.replace('name = "grid"', 'name = "g"\nuncertainty_axes = ["stiffness_factor"]')))
    assert {r.inputs["uncertainty"] for r in only.runs} == {"nominal", "stiffness x0.90", "stiffness x1.10"}


MONTE_CARLO = """
name = "mc"
[grid]
payload_kg = [0, 300]
[monte_carlo]
runs = {runs}
seed = 3
length_m = {{distribution = "uniform", low = 20.0, high = 40.0}}
stiffness_factor = {{distribution = "normal", mean = 1.0, std = 0.5, low = 0.9, high = 1.1}}
observer = {{distribution = "choice", values = ["mimo", "paper"]}}
"""


def test_monte_carlo_draws_depend_on_the_campaign_seed_and_the_draw_only(tmp_path):
    small = load_spec(_spec(tmp_path, MONTE_CARLO.format(runs=20), "a.toml")).runs
    large = load_spec(_spec(tmp_path, MONTE_CARLO.format(runs=50), "b.toml")).runs
    assert len(small) == 40 and len(large) == 100

    def drawn(run):
        return run.inputs["length_m"], run.inputs["stiffness_factor"], run.inputs["observer"]

    # each grid point takes draws 0..N-1, the same at every point, and draw i does not depend on N
    assert [drawn(run) for run in small[:20]] == [drawn(run) for run in small[20:]] == [drawn(run) for run in large[:20]]
    assert all(run.inputs["payload_kg"] == 0.0 for run in small[:20])
    lengths = [run.inputs["length_m"] for run in large]
    stiffness = [run.inputs["stiffness_factor"] for run in large]
    assert all(20.0 <= value <= 40.0 for value in lengths) and len(set(lengths)) == 50
    assert min(stiffness) == 0.9 and max(stiffness) == 1.1  # std 0.5: the clipped range is reached
    assert {run.inputs["observer"] for run in large} == {"mimo", "paper"}
    assert {run.inputs["uncertainty"] for run in large} == {"monte carlo"}
    other_seed = load_spec(_spec(tmp_path, MONTE_CARLO.format(runs=20).replace("seed = 3", "seed = 4"), "c.toml")).runs
    assert [drawn(run) for run in other_seed[:20]] != [drawn(run) for run in small[:20]]


def test_a_named_fault_enters_the_inputs_so_its_definition_is_in_the_key(tmp_path):
    text = """
name = "faults"
[grid]
fault = ["none", "gyro_stuck"]
[faults.gyro_stuck]
sensor = "gyro"
kind = "stuck"
start_s = {start}
"""
    first = load_spec(_spec(tmp_path, text.format(start=2.0), "a.toml")).runs
    moved = load_spec(_spec(tmp_path, text.format(start=3.0), "b.toml")).runs
    assert first[0].inputs["fault_kind"] == "none" and first[1].inputs["fault_kind"] == "stuck"
    assert first[1].inputs["fault_sensor"] == "gyro" and first[1].inputs["fault_start_s"] == 2.0
    assert first[0].key == moved[0].key and first[1].key != moved[1].key
    assert first[1].inputs["uncertainty"] == "fault gyro_stuck"


def test_a_loss_rate_jitter_and_error_frames_are_inputs_and_in_the_label(tmp_path):
    text = """
name = "bus"
[grid]
bus_fault = ["none", "gyro_loss"]
jitter_us = [0, 2000]
error_frames_per_s = [0.0, 50.0]
[bus_faults.gyro_loss]
message = "TipGyro"
kind = "loss"
start_s = 1.0
rate = {rate}
"""
    runs = load_spec(_spec(tmp_path, text.format(rate=0.05), "a.toml")).runs
    other = load_spec(_spec(tmp_path, text.format(rate=0.1), "b.toml")).runs
    assert len(runs) == 8 and len({run.key for run in runs}) == 8
    assert [run.inputs["bus_fault_rate"] for run in runs] == [0.0] * 4 + [0.05] * 4
    assert [(run.inputs["jitter_us"], run.inputs["error_frames_per_s"]) for run in runs[:4]] == [
        (0, 0.0), (0, 50.0), (2000, 0.0), (2000, 50.0)]
    assert [a.key == b.key for a, b in zip(runs, other)] == [True] * 4 + [False] * 4  # the rate is in the key
    assert runs[7].inputs["uncertainty"] == "bus fault gyro_loss, jitter 2000 us, error frames 50/s"


@pytest.mark.parametrize("text, message", [
    ('name = "x"\nbogus = 1\n', "unknown key bogus"),
    ('name = "x"\n[grid]\nlenght_m = [20.0]\n', "did you mean grid.length_m"),
    ('name = "x"\n[grid]\nlength_m = [60.0]\n', "grid.length_m[0] = 60.0 is out of range (must be in [12, 53.2])"),
    ('name = "x"\n[grid]\nlength_m = []\n', "grid.length_m = [] is out of range"),
    ('name = "x"\n[grid]\nlength_m = ["long"]\n', "grid.length_m[0] = 'long' has the wrong type"),
    ('name = "x"\n[grid]\nlever = ["sideways"]\n', "grid.lever[0] = 'sideways' is not allowed"),
    ('[grid]\nlength_m = [20.0]\n', "missing required key name"),
    ('name = "x"\n[grid]\nlength_m = [20.0]\n[monte_carlo]\nruns = 2\n'
     'length_m = {distribution = "uniform", low = 20.0, high = 30.0}\n', "length_m is both a grid axis"),
    ('name = "x"\n[monte_carlo]\nruns = 2\nlength_m = {distribution = "uniform", low = 20.0}\n', "needs low, high"),
    ('name = "x"\n[monte_carlo]\nruns = 2\nlength_m = {distribution = "uniform", low = 30.0, high = 20.0}\n',
     "low = 30 must be below high = 20"),
    ('name = "x"\n[monte_carlo]\nruns = 2\nlength_m = {distribution = "uniform", low = 5.0, high = 20.0}\n',
     "monte_carlo.length_m.low = 5.0 is out of range"),
    ('name = "x"\n[monte_carlo]\nruns = 2\nlever = {distribution = "uniform", low = 0.0, high = 1.0}\n',
     "its distribution must be 'choice'"),
    ('name = "x"\n[monte_carlo]\nlength_m = {distribution = "uniform", low = 20.0, high = 30.0}\n',
     "monte_carlo.runs is missing"),
    ('name = "x"\n[grid]\nfault = ["gyro_dead"]\n', "grid.fault[0] = 'gyro_dead' is not allowed"),
    ('name = "x"\n[faults.f]\nsensor = "gyro"\nkind = "melted"\nstart_s = 1.0\n', "faults.f.kind = 'melted'"),
    ('name = "x"\n[grid]\npayload_kg = [300.0]\nload_step_kg = [100.0]\n', "= 400 kg is out of range"),
    ('name = "x"\n[bus_faults.b]\nmessage = "Radio"\nkind = "silent"\nstart_s = 1.0\n',
     "bus_faults.b.message = 'Radio' is not allowed"),
    ('name = "x"\n[bus_faults.b]\nmessage = "TipGyro"\nkind = "silent"\nstart_s = 2.0\nend_s = 1.0\n',
     "bus_faults.b.end_s = 1 must be after start_s = 2"),
    ('name = "x"\n[bus_faults.b]\nmessage = "TipGyro"\nkind = "loss"\nstart_s = 1.0\n', "kind 'loss' needs rate"),
    ('name = "x"\n[bus_faults.b]\nmessage = "TipGyro"\nkind = "crc"\nstart_s = 1.0\nrate = 0.1\n',
     "kind 'crc' takes no rate"),
    ('name = "x"\n[bus_faults.b]\nmessage = "TipGyro"\nkind = "loss"\nstart_s = 1.0\nrate = 1.5\n',
     "bus_faults.b.rate = 1.5 is out of range"),
    ('name = "x"\n[grid]\njitter_us = [10000]\n', "grid.jitter_us[0] = 10000 is out of range"),
    ('name = "x"\n[monte_carlo]\nruns = 2\njitter_us = {distribution = "uniform", low = 0, high = 100}\n',
     "jitter_us takes whole numbers; its distribution must be 'choice'"),
    ('name = "x"\n[grid]\nerror_frames_per_s = [-1.0]\n', "grid.error_frames_per_s[0] = -1.0 is out of range"),
    ('name = "x"\n[faults.none]\nsensor = "gyro"\nkind = "stuck"\nstart_s = 1.0\n', "is the name of no fault"),
    ('name = "x"\nexperiments = ["push"]\n', "must include 'move'"),
    ('name = "x"\n[monte_carlo]\nruns = 100000\nlength_m = {distribution = "uniform", low = 20.0, high = 30.0}\n'
     '[grid]\npayload_kg = [0.0, 100.0, 200.0, 300.0]\nstiffness_factor = [0.9, 1.0, 1.1]\n', f"1,200,000 runs, more than {MAX_RUNS:,}"),
    ('name = "x"\n[grid\n', "TOML syntax error"),
])
def test_every_mistake_is_a_config_error_naming_the_file_and_the_key(tmp_path, text, message):
    path = _spec(tmp_path, text)
    with pytest.raises(ConfigError) as raised:
        load_spec(path)
    assert str(raised.value).startswith(str(path)) and message in str(raised.value)


def test_a_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the campaign file"):
        load_spec(tmp_path / "none.toml")


def test_the_committed_acceptance_campaign_covers_the_workspace_loads_stiffness_and_both_moves():
    runs = load_spec(CAMPAIGNS / "acceptance.toml").runs
    values = {name: {run.inputs[name] for run in runs}
              for name in ("length_m", "payload_kg", "stiffness_factor", "lever", "controller")}
    assert {12.0, 40.0, 53.2} <= values["length_m"] and values["payload_kg"] == {0.0, 300.0}
    assert values["stiffness_factor"] == {0.9, 1.0, 1.1} and values["controller"] == {"fixed"}
    assert values["lever"] == {"paper_raise_65_71", "paper_lower_71_65"}
    assert len(runs) == len(values["length_m"]) * 2 * 3 * 2


def test_the_committed_monte_carlo_campaign_loads_with_a_few_hundred_runs():
    runs = load_spec(CAMPAIGNS / "monte_carlo.toml").runs
    assert 100 <= len(runs) <= 1000 and len({run.key for run in runs}) == len(runs)


def test_the_example_of_the_spec_format_loads_as_documented(tmp_path):
    text = (CAMPAIGNS.parent / "docs" / "campaign.md").read_text(encoding="utf-8")
    example = re.search(r"## Example\n\n```toml\n(.*?)```", text, re.S).group(1)
    counted = re.search(r"\n(\d+) x (\d+) x (\d+) x (\d+) grid points x (\d+) draws = (\d+) runs", text)
    campaign = load_spec(_spec(tmp_path, example))
    assert len(campaign.runs) == math.prod(int(group) for group in counted.groups()[:5]) == int(counted.group(6))
    assert "stiffness x0.90, fault gyro_stuck, monte carlo" in {run.inputs["uncertainty"] for run in campaign.runs}


CASES = """
name = "paired"
uncertainty_axes = ["stiffness_factor"]
[grid]
length_m = [40, 53.2]
lever = ["paper_raise_65_71", "paper_lower_71_65"]
[[grid.cases]]
stiffness_factor = 0.9
tables = "tables/soft.toml"
[[grid.cases]]
stiffness_factor = 1.1
tables = "tables/stiff.toml"
[[grid.cases]]
stiffness_factor = 1.0
tables = "committed"
"""


def _tables_files(tmp_path: Path) -> dict[str, Path]:
    from plant_emulator.params import DEFAULT_PARAMS_PATH

    (tmp_path / "tables").mkdir(exist_ok=True)
    files = {}
    for name, scale in (("soft", "0.9"), ("stiff", "1.1")):
        files[name] = tmp_path / "tables" / f"{name}.toml"
        files[name].write_text(DEFAULT_PARAMS_PATH.read_text().replace("stiffness_scale = 1.0", f"stiffness_scale = {scale}"))
    return files


def test_cases_pair_axes_as_one_dimension_at_their_first_axis(tmp_path):
    """[[grid.cases]]: each case's axes together (not their product), at the place of its first axis
    (stiffness: after length, before lever); a case without the tables keeps the committed ones; a
    tables file's inputs are its absolute path (outside the project) and its sha256."""
    files = _tables_files(tmp_path)
    runs = load_spec(_spec(tmp_path, CASES)).runs
    assert len(runs) == 2 * 3 * 2
    chosen = [(r.inputs["length_m"], r.inputs["stiffness_factor"], r.inputs["tables"], r.inputs["lever"]) for r in runs]
    pairs = [(0.9, str(files["soft"].resolve())), (1.1, str(files["stiff"].resolve())), (1.0, "committed")]
    assert chosen == [(length, stiffness, tables, lever) for length in (40.0, 53.2) for stiffness, tables in pairs
                      for lever in ("paper_raise_65_71", "paper_lower_71_65")]
    digests = {r.inputs["tables"]: r.inputs["tables_sha256"] for r in runs}
    assert digests == {str(files["soft"].resolve()): hashlib.sha256(files["soft"].read_bytes()).hexdigest(),
                       str(files["stiff"].resolve()): hashlib.sha256(files["stiff"].read_bytes()).hexdigest(),
                       "committed": ""}
    assert {r.inputs["uncertainty"] for r in runs} == {"stiffness x0.90", "stiffness x1.10", "nominal"}


def test_a_tables_file_in_the_project_is_named_relative_to_it_and_its_content_is_in_the_key(tmp_path):
    files = _tables_files(tmp_path)
    keys = {run.inputs["stiffness_factor"]: run.key for run in load_spec(_spec(tmp_path, CASES)).runs}
    files["soft"].write_text(files["soft"].read_text() + "\n# edited\n")
    edited = {run.inputs["stiffness_factor"]: run.key for run in load_spec(_spec(tmp_path, CASES)).runs}
    assert edited[0.9] != keys[0.9] and edited[1.1] == keys[1.1]
    spec = load_spec(CAMPAIGNS / "acceptance_identified.toml")
    assert {run.inputs["tables"] for run in spec.runs} >= {"campaigns/identified/stiffness_0.90.toml"}


@pytest.mark.parametrize("text, message", [
    (CASES.replace("[grid]\n", "[grid]\nstiffness_factor = [1.0]\n"),
     r"stiffness_factor is given by grid.cases and as a grid axis; give it in one of them"),
    (CASES.replace("stiffness_factor = 1.0\n", "stiffness_factor = 1.0\nseed = 1\n"), r"unknown key grid.cases\[2\].seed"),
    (CASES.replace('stiffness_factor = 1.1\ntables = "tables/stiff.toml"\n', "stiffness_factor = 1.1\n"),
     r"grid.cases\[1\] gives stiffness_factor but grid.cases\[0\] gives stiffness_factor, tables; "
     r"every case must give the same axes"),
    (CASES.replace("stiffness_factor = 0.9\n", "stiffness_factor = 3.0\n"), r"grid.cases\[0\].stiffness_factor = 3.0 is out of range"),
    (CASES.replace("tables/soft.toml", "tables/gone.toml"),
     r"tables = 'tables/gone.toml' \(.*gone.toml\): cannot read it .*give 'committed' or a plant parameter file"),
])
def test_a_wrong_case_or_tables_file_is_refused_by_name(tmp_path, text, message):
    _tables_files(tmp_path)
    with pytest.raises(ConfigError, match=message):
        load_spec(_spec(tmp_path, text))
