"""tools.core.scenario: what --params means (the plant and both controllers' tables), the
study factors applied once for the loop without a bus and the HIL plant node."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from can_io.codec import load_codec
from can_io.nodes.controller import DesignCycle, FixedCycle
from firmware_ref.design.schedule import load_default
from firmware_ref.fixed.calibration import DEFAULT
from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools.cli import main
from tools.core.loop import simulate, simulate_fixed
from tools.core.nodes import make_controller, make_plant_node
from tools.core.scenario import Scenario, design_schedule, fixed_calibration, make_plant, model_params, with_changes
from tools.core.scenario_file import load_scenario
from tools.errors import UserError

SHORT = Scenario(length_m=30.0, payload_kg=100.0, lever="raise_full", duration_s=1.0)


@pytest.fixture(scope="module")
def heavier(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("params") / "heavier.toml"
    path.write_text(DEFAULT_PARAMS_PATH.read_text().replace("cage_mass_kg = 200.0", "cage_mass_kg = 260.0"))
    return path


def test_params_gives_the_plant_and_the_tables_unless_committed_is_asked(heavier):
    from_params = with_changes(SHORT, params_path=heavier)
    committed = with_changes(from_params, tables="committed")
    assert design_schedule(SHORT) is load_default() and design_schedule(committed) is load_default()
    generated = design_schedule(from_params)
    assert generated is not load_default()
    assert generated.coefficients(30.0, 100.0, "mimo") != load_default().coefficients(30.0, 100.0, "mimo")
    assert model_params(from_params).beam.cage_mass_kg == 260.0
    assert model_params(committed).beam.cage_mass_kg == 200.0
    same_plant = simulate(from_params), simulate(committed)
    np.testing.assert_array_equal(same_plant[0].freq_hz, same_plant[1].freq_hz)  # the plant of the file in both
    assert not np.array_equal(same_plant[0].u_fb, same_plant[1].u_fb)  # other tables


def test_the_fixed_point_cycle_runs_the_tables_of_params_unless_committed_is_asked(heavier):
    from_params = with_changes(SHORT, params_path=heavier)
    committed = with_changes(from_params, tables="committed")
    assert fixed_calibration(SHORT) is DEFAULT and fixed_calibration(committed) is DEFAULT
    assert fixed_calibration(from_params) != DEFAULT  # quantized from the heavier plant's design tables
    generated, kept, nominal = simulate_fixed(from_params), simulate_fixed(committed), simulate_fixed(SHORT)
    np.testing.assert_array_equal(generated.freq_hz, kept.freq_hz)  # the plant of the file in both
    assert kept.freq_hz[0] < nominal.freq_hz[0]
    assert not np.array_equal(generated.u_fb, kept.u_fb)  # other tables
    # the fixed-point cycle follows the design controller on the same generated tables
    design = simulate(from_params)
    assert np.max(np.abs(generated.u - design.u)) < 0.05


def test_the_hil_plant_node_and_the_loop_apply_the_study_factors_alike():
    study = dict(length_m=40.0, payload_kg=200.0, stiffness_factor=1.3, mass_factor=0.8, start_angle_deg=50.0)
    node = make_plant_node(Scenario(**study))
    loop = make_plant(Scenario(**study), 50.0)
    nominal = make_plant(Scenario(length_m=40.0, payload_kg=200.0), 50.0)
    np.testing.assert_array_equal(node.plant.modes.freq_hz, loop.modes.freq_hz)
    assert loop.modes.freq_hz[0] > nominal.modes.freq_hz[0]


def test_a_scenario_file_may_ask_for_the_committed_tables(tmp_path, heavier):
    path = tmp_path / "s.toml"
    path.write_text(f'params = "{heavier}"\ntables = "committed"\n')
    _, scenario = load_scenario(path)
    assert scenario.params_path == heavier and scenario.tables_path is None
    path.write_text('tables = "mine"\n')
    with pytest.raises(ValueError, match="tables = 'mine'"):
        load_scenario(path)


def test_ladder_hil_runs_the_fixed_point_ecu_on_the_tables_of_params_or_of_a_tables_file(heavier, capsys, tmp_path):
    traces = {}
    for name, options in (("params", ["--params", str(heavier)]),
                          ("committed", ["--params", str(heavier), "--tables", "committed"]),
                          ("file", ["--tables", str(heavier)]), ("default", [])):
        traces[name] = tmp_path / f"{name}.log"
        argv = ["hil", *options, "--duration", "2", "--trace", str(traces[name])]
        assert main(argv) == 0, capsys.readouterr().err
        assert "FixedCycle" in capsys.readouterr().out
    assert traces["params"].read_bytes() != traces["committed"].read_bytes()
    # the default plant on the heavier file's tables: neither the default run nor the heavier plant's
    assert len({traces[name].read_bytes() for name in traces}) == 4


def test_the_ecu_runs_the_fixed_point_cycle_unless_the_scenario_asks_for_the_design():
    codec = load_codec()
    assert isinstance(make_controller(Scenario(), codec), FixedCycle)
    assert isinstance(make_controller(Scenario(controller="design"), codec), DesignCycle)
    with pytest.raises(UserError, match="controller 'default' is unknown"):
        make_controller(Scenario(controller="default"), codec)  # type: ignore[arg-type]


@pytest.mark.parametrize("rate", [-1.0, 1001.0])
def test_an_error_frame_rate_out_of_range_is_refused_by_name(rate):
    from tools.core.scenario import resolve

    with pytest.raises(UserError, match=r"error_frames_per_s = .* must be a number in \[0, 1000\] per s"):
        resolve(with_changes(SHORT, error_frames_per_s=rate))


def test_tables_from_a_file_apart_from_the_plants(heavier, tmp_path):
    """tables = FILE: the plant stays the scenario's (here the default file's), the tables are FILE's;
    the same content at another path is generated once (by its sha256), another content again."""
    apart = with_changes(SHORT, tables=heavier)
    from_params = with_changes(SHORT, params_path=heavier)
    assert apart.tables_path == heavier and apart.params_path is None
    assert design_schedule(apart) is design_schedule(from_params)  # one generation for one content
    assert fixed_calibration(apart) == fixed_calibration(from_params) != DEFAULT
    assert model_params(apart).beam.cage_mass_kg == 260.0
    retuned, nominal, heavy_plant = simulate_fixed(apart), simulate_fixed(SHORT), simulate_fixed(from_params)
    np.testing.assert_array_equal(retuned.freq_hz, nominal.freq_hz)  # the default plant
    assert not np.array_equal(heavy_plant.freq_hz, retuned.freq_hz)
    assert not np.array_equal(retuned.u_fb, nominal.u_fb)  # other tables
    copy = tmp_path / "copy.toml"
    copy.write_bytes(heavier.read_bytes())
    assert design_schedule(with_changes(SHORT, tables=copy)) is design_schedule(apart)
    copy.write_text(heavier.read_text().replace("cage_mass_kg = 260.0", "cage_mass_kg = 230.0"))
    changed = design_schedule(with_changes(SHORT, tables=copy))  # changed: generated again, from the new content
    assert changed is not design_schedule(apart)
    assert changed.coefficients(30.0, 100.0, "mimo") != design_schedule(apart).coefficients(30.0, 100.0, "mimo")


def test_a_scenario_file_names_the_tables_file_relative_to_itself(tmp_path, heavier):
    (tmp_path / "tables").mkdir()
    (tmp_path / "tables" / "mine.toml").write_bytes(heavier.read_bytes())
    path = tmp_path / "s.toml"
    path.write_text('tables = "tables/mine.toml"\n')
    _, scenario = load_scenario(path)
    assert scenario.tables == (tmp_path / "tables" / "mine.toml").resolve() and scenario.params_path is None
    path.write_text('tables = "tables"\n')
    with pytest.raises(ValueError, match=r"tables = 'tables' .*is a folder.*give params or committed, or a plant "
                                         r"parameter file"):
        load_scenario(path)


def test_a_missing_tables_file_is_refused_by_name(tmp_path):
    from tools.core.scenario import resolve

    with pytest.raises(UserError, match=r"tables = '.*gone.toml': no such file.*give a plant parameter file"):
        resolve(with_changes(SHORT, tables=tmp_path / "gone.toml"))


def test_ladder_run_refuses_a_missing_tables_file_and_resolves_a_given_one(tmp_path, capsys, monkeypatch, heavier):
    from tools.core.scenario_file import with_options

    with pytest.raises(SystemExit) as stopped:
        main(["run", "--tables", str(tmp_path / "gone.toml")])
    assert stopped.value.code == 2
    assert "gone.toml: no such file; check the path; give params or committed, or a plant parameter file" in (
        capsys.readouterr().err)
    monkeypatch.chdir(heavier.parent)
    assert with_options(SHORT, {}, None, Path(heavier.name)).tables == heavier.resolve()
