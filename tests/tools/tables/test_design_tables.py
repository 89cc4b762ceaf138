"""The design tables (tools/tables/design.py -> firmware_ref/generated/design_schedule.py):
the committed file passes the check on this machine, the numeric tolerance rule of
check and generate, the header and structure compared exactly, the integer tables and
docs following the design file as generate leaves it."""
from __future__ import annotations

import math
import types
from pathlib import Path

import pytest
from tables_support import OUTPUTS, run

from firmware_ref.design.schedule import SHARED_COEFFICIENTS
from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools.errors import UserError
from tools.tables import c_header, design, fixed
from tools.tables.loader import load


def perturbed(text: str, factor: float) -> str:
    """Design tables ``text`` with the first node's k3 times ``factor``."""
    lines = text.splitlines(keepends=True)
    row = lines.index("NODES_SHARED = (\n") + 1
    k3 = lines[row].strip(" (),\n").split(", ")[SHARED_COEFFICIENTS.index("k3")]
    lines[row] = lines[row].replace(k3, repr(float(k3) * factor), 1)
    return "".join(lines)


def module_of(text: str, folder: Path, name: str) -> types.ModuleType:
    path = folder / f"{name}.py"
    path.write_text(text, encoding="utf-8")
    return load(path, name)


def test_the_committed_tables_pass_the_check_on_this_machine(fresh, capsys):
    relative, where = design.compare(load(design.OUTPUT_PATH, "committed"), fresh)
    print(f"largest relative difference to a regeneration: {relative:.1e} at {where}")
    assert relative <= design.RELATIVE_TOLERANCE
    assert run("check") == 0
    printed = capsys.readouterr().out
    assert printed.count(": up to date") == len(OUTPUTS) and "largest relative difference" in printed


def test_the_text_written_imports_back_as_the_tables_built(fresh, tmp_path):
    assert design.compare(module_of(design.render(fresh), tmp_path, "written"), fresh) == (0.0, "TS_S")


@pytest.mark.parametrize(("factor", "stale"), [(1 + 1e-3, True), (1 - 2e-6, True), (1 + 5e-7, False)])
def test_check_fails_and_generate_writes_only_beyond_the_tolerance(tmp_path, monkeypatch, capsys, fresh,
                                                                   factor, stale):
    monkeypatch.setattr(design, "build", lambda params, label: fresh)
    output = tmp_path / "design_schedule.py"
    text = perturbed(design.OUTPUT_PATH.read_text(encoding="utf-8"), factor)
    output.write_text(text, encoding="utf-8")
    assert run("check", "--out", str(output)) == int(stale)
    assert run("generate", "--out", str(output)) == 0
    assert output.read_text(encoding="utf-8") == (design.render(fresh) if stale else text)
    assert run("check", "--out", str(output)) == 0
    printed = capsys.readouterr().out
    assert ("stale" in printed, "wrote" in printed, "kept" in printed) == (stale, stale, not stale)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["design_schedule.py"]  # no .tmp, no bytecode


def test_a_file_that_is_not_a_table_module_is_stale_and_generate_replaces_it(tmp_path, monkeypatch, capsys, fresh):
    monkeypatch.setattr(design, "build", lambda params, label: fresh)
    output = tmp_path / "design_schedule.py"
    output.write_text("stale\n")
    assert run("check", "--out", str(output)) == 1
    assert "stale (not a table module: NameError: name 'stale' is not defined)" in capsys.readouterr().out
    assert run("generate", "--out", str(output)) == 0
    assert output.read_text(encoding="utf-8") == design.render(fresh)


def test_another_parameter_file_makes_the_design_tables_stale(tmp_path):
    params = tmp_path / DEFAULT_PARAMS_PATH.name  # same name, so the header matches: the numbers differ
    params.write_text(DEFAULT_PARAMS_PATH.read_text().replace("cage_mass_kg = 200.0", "cage_mass_kg = 200.5"))
    output = tmp_path / "design_schedule.py"
    output.write_bytes(design.OUTPUT_PATH.read_bytes())
    assert run("check", "--params", str(params), "--out", str(output)) == 1


def test_names_shapes_axes_and_the_header_must_match_exactly(tmp_path):
    text = design.OUTPUT_PATH.read_text(encoding="utf-8")
    first_row = text[text.index("NODES_SHARED = (\n") + len("NODES_SHARED = (\n"):].split("\n", 1)[0] + "\n"
    same = module_of(text, tmp_path, "same")
    for index, (old, new, where) in enumerate((
        ("LENGTH_AXIS = (12000, 11, 22)", "LENGTH_AXIS = (12000, 11, 21)", "LENGTH_AXIS[2]"),
        ("of dlk55cs.toml", "of other.toml", "__doc__"),
        ("TS_S = 0.01\n", "TS_S = 0.01\nEXTRA = 0.0\n", "the names EXTRA"),
        (first_row, "", "NODES_SHARED"),
        ("'mimo': (", "'MIMO': (", "NODES_VARIANT"),
    )):
        assert old in text, old
        changed = module_of(text.replace(old, new, 1), tmp_path, f"changed{index}")
        assert design.compare(changed, same) == (math.inf, where)


def test_relative_difference_has_a_magnitude_floor_for_values_near_zero():
    tolerance = design.RELATIVE_TOLERANCE
    assert design.relative_difference(300.0, 300.0 * (1 + 0.5 * tolerance)) < tolerance
    assert design.relative_difference(3e-7, 3e-7 * (1 + 2 * tolerance)) > tolerance  # bd2: no floor effect
    assert design.relative_difference(0.0, -1e-16) < tolerance  # rounding noise of an exact zero
    assert design.relative_difference(0.0, 1e-12) > tolerance
    assert design.relative_difference(1.0, math.nan) == math.inf


def test_generate_keeps_the_design_file_within_the_tolerance_and_the_others_follow_it(copies, monkeypatch, capsys,
                                                                                       fresh):
    monkeypatch.setattr(design, "build", lambda params, label: fresh)
    committed = {name: copy.read_bytes() for name, copy in copies.items()}
    assert run("generate") == 0
    printed = capsys.readouterr().out
    assert "design_schedule.py: kept" in printed and printed.count(": unchanged") == len(OUTPUTS) - 1
    assert {name: copy.read_bytes() for name, copy in copies.items()} == committed
    copies["design_schedule.py"].write_text(perturbed(design.render(fresh), 1.01), encoding="utf-8")
    assert run("check") == 1
    assert run("generate") == 0
    fixed_tables = fixed.build(fresh, fixed.DEFAULT_SOURCE)
    assert copies["design_schedule.py"].read_text(encoding="utf-8") == design.render(fresh)
    assert copies["fixed_schedule.py"].read_text(encoding="utf-8") == fixed.render(fixed_tables)
    assert copies["ladder_tables.h"].read_text(encoding="ascii") == c_header.render(fixed_tables)
    assert run("check") == 0


def test_a_bad_parameter_file_is_a_user_error_naming_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam]\nsection_count = 'six'\n")
    with pytest.raises(UserError, match="bad.toml"):
        run("generate", "--params", str(bad), "--out", str(tmp_path / "x.py"))
    assert not (tmp_path / "x.py").exists()


def test_generated_module_path_is_inside_firmware_ref():
    assert Path(design.OUTPUT_PATH).parts[-3:] == ("firmware_ref", "generated", "design_schedule.py")
