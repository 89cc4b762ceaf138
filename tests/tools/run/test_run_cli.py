"""`ladder run` end to end: its figures, its files, and how it refuses bad input."""
from __future__ import annotations

import hashlib
import json

import can
import pytest

from tools.cli import main

BAD_SCENARIOS = {
    "length_m = 60.0\n": "length_m = 60.0 is out of range (must be in [12, 53.2])",
    "payload_kg = -5.0\n": "payload_kg = -5.0 is out of range (must be in [0, 300])",
    "lenght_m = 40.0\n": "unknown key lenght_m",
    'length_m = "long"\n': "length_m = 'long' has the wrong type (expected float, got str)",
    "length_m =\n": "TOML syntax error",
    '[lever]\nprofile = "fast"\n': "lever.profile = 'fast'",
    "[[tip_force]]\nstart_s = 1.0\n": "tip_force[0]",
}


@pytest.mark.parametrize("text", BAD_SCENARIOS)
def test_a_bad_scenario_file_is_refused_naming_file_key_and_range(tmp_path, capsys, text):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(text)
    out = tmp_path / "out"
    assert main(["run", "--scenario", str(scenario), "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("ladder run: error: ") and "bad.toml" in error
    assert BAD_SCENARIOS[text] in error
    assert "Traceback" not in error
    assert not out.exists()  # nothing written


def test_a_bad_parameter_file_is_refused(tmp_path, capsys):
    params = tmp_path / "ladder.toml"
    params.write_text("[beam]\nei_base_Nm2 = -3.0\n")
    assert main(["run", "--params", str(params), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert "ladder.toml: beam.ei_base_Nm2 = -3.0 is out of range (must be > 0)" in error
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("option", "message"), [
    (["--length", "60"], "--length: length_m = 60.0 is out of range (must be in [12, 53.2])"),
    (["--payload", "-1"], "--payload: payload_kg = -1.0 is out of range (must be in [0, 300])"),
])
def test_bad_options_are_refused(tmp_path, capsys, option, message):
    assert main(["run", *option, "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err


def test_the_paper_experiment_prints_its_figures_and_writes_plots(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["run", "--out", str(out), "--check"]) == 0
    printed = capsys.readouterr().out
    assert "peak |v| over the move, controlled / uncontrolled" in printed and "FAIL" not in printed
    figures = json.loads((out / "metrics.json").read_text())["figures"]
    bounded = [figure for figure in figures.values() if figure["bound"] is not None]
    assert len(bounded) == 9 and all(figure["status"] == "pass" for figure in bounded)  # all defined at 53.2 m
    for name in ("fig2_spectrum", "fig6_observer", "fig7_cage_angle", "fig8_tip_deflection"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the controlled move over the CAN bus: its trace (20 s at 910 frames a second), its report, its line
    assert len(list(can.LogReader(out / "trace.log"))) == 18_200
    line = next(line for line in printed.splitlines() if line.startswith("over the CAN bus"))
    assert "fixed-point ECU" in line and "18,200 frames in trace.log" in line
    assert "trajectory identical to the direct lock-step run, bit for bit" in line
    assert float(line.split("peak |v| ")[1].split("%")[0]) < 35.0  # the paper's bound, over the bus too
    assert (out / "trace.log.report.html").read_text().startswith("<!DOCTYPE html>")
    page = (out / "report.html").read_text()  # the run's own page: its table, its plots and the trace report
    assert "peak |v| over the move, controlled / uncontrolled" in page and "Run over the CAN bus: trace report" in page
    assert page.count('src="data:image/png;base64,') == 4 + 3
    # the report names the trace where it ends up, not the staging folder it was written in
    assert (out / "trace.log.report.txt").read_text().split("\n", 1)[0].split()[1] == str(out / "trace.log")
    assert json.loads((out / "trace.log.report.json").read_text())["trace"]["path"] == str(out / "trace.log")
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))


@pytest.mark.parametrize("verb", [["run", "--out"], ["tables", "generate", "--out"]])
def test_an_output_under_a_file_is_refused_before_any_work(tmp_path, capsys, verb):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    target = blocker / ("sub" if verb[0] == "run" else "y.py")
    assert main([*verb, str(target)]) == 2
    error = capsys.readouterr().err
    assert error == f"ladder {verb[0]}: error: {verb[-1]} {target}: {blocker} is a file; choose a path in a folder\n"
    assert sorted(tmp_path.iterdir()) == [blocker]


def test_run_refuses_to_replace_a_folder_that_holds_no_earlier_run(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["run", "--out", str(tmp_path)]) == 2
    assert "holds no earlier run (no metrics.json)" in capsys.readouterr().err
    assert [path.name for path in tmp_path.iterdir()] == ["notes.txt"]


def test_another_parameter_file_drives_every_run_and_the_bus_run_names_its_ecu(tmp_path, capsys):
    """--params: the design runs and the bus run's fixed-point ECU use the tables generated
    from the file; --tables committed keeps both on the committed tables."""
    from plant_emulator.params import DEFAULT_PARAMS_PATH

    params = tmp_path / "heavier.toml"
    params.write_text(DEFAULT_PARAMS_PATH.read_text().replace("cage_mass_kg = 200.0", "cage_mass_kg = 260.0"))
    short = ["--length", "30", "--profile", "raise_full", "--no-plots"]
    lines = {}
    for tables in ("params", "committed"):
        assert main(["run", *short, "--params", str(params), "--tables", tables, "--out", str(tmp_path / tables)]) == 0
        printed = capsys.readouterr().out
        lines[tables] = next(line for line in printed.splitlines() if line.startswith("over the CAN bus"))
        assert "trajectory identical to the direct lock-step run, bit for bit" in lines[tables]
    assert "fixed-point ECU on the tables of heavier.toml" in lines["params"]
    assert "fixed-point ECU" in lines["committed"] and "tables of" not in lines["committed"]
    assert (tmp_path / "params" / "trace.log").read_bytes() != (tmp_path / "committed" / "trace.log").read_bytes()
    documents = {tables: json.loads((tmp_path / tables / "metrics.json").read_text()) for tables in lines}
    assert documents["params"]["figures"] != documents["committed"]["figures"]
    provenance = {tables: document["provenance"] for tables, document in documents.items()}
    assert provenance["params"]["params_file"] == str(params.resolve())
    assert provenance["params"]["tables"] == "generated from tables_file"
    assert provenance["params"]["tables_file"] == str(params.resolve())
    assert provenance["params"]["tables_file_sha256"] == hashlib.sha256(params.read_bytes()).hexdigest()
    assert provenance["committed"]["tables_file"] is None
    assert provenance["committed"]["tables"] == "committed"
