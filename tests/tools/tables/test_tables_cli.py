"""`ladder tables generate|check`: one verb over every generated file, each marked
generated; a stale file fails the check and generate restores it; the sub-verbs have
their own help; the package imports without a cycle."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
from progress_support import Terminal

from tools.cli import main
from tools.tables import files, qformat_doc, sensor_doc

PACKAGE = Path(files.__file__).parent
ROOT = PACKAGE.parents[1]
#: output -> (committed text, a change that makes it stale)
CHANGES = {
    "fixed_schedule.py": ("GAIN_PHI = ", "GAIN_PHI = 1 + "),
    "ladder_tables.h": ("#define LADDER_GAIN_PHI INT32_C(", "#define LADDER_GAIN_PHI INT32_C(1 + "),
    "can.md": ("Physical value = raw integer x LSB", "Physical value = raw integer"),
    "fixed_point.md": ("| `lever` | input |", "| `lever` | output |"),
}


def test_check_covers_every_generated_file(capsys):
    assert main(["tables", "check"]) == 0
    printed = capsys.readouterr().out
    for name in ("design_schedule.py", "fixed_schedule.py", "ladder_tables.h", "can.md", "fixed_point.md"):
        assert f"{name}: up to date" in printed


def test_check_counts_the_files_on_a_terminal(monkeypatch, capsys, fresh):
    from tools.tables import design, pipeline

    monkeypatch.setattr(design, "build", lambda params, label: fresh)
    assert main(["tables", "check", "--quiet"]) == 0
    quiet_out = capsys.readouterr().out
    monkeypatch.setattr(sys, "stderr", terminal := Terminal())
    assert main(["tables", "check"]) == 0
    assert capsys.readouterr().out == quiet_out  # the report lines stay as they are
    assert "ladder tables check:   0%|" in terminal.getvalue()
    assert f"0/{1 + len(pipeline.EXACT_OUTPUTS)} [" in terminal.getvalue()


@pytest.mark.parametrize("name", sorted(CHANGES))
def test_a_stale_file_fails_the_check_and_generate_restores_it(copies, monkeypatch, capsys, fresh, name):
    from tools.tables import design

    monkeypatch.setattr(design, "build", lambda params, label: fresh)
    committed = copies[name].read_bytes()
    old, new = CHANGES[name]
    copies[name].write_text(committed.decode("utf-8").replace(old, new, 1), encoding="utf-8")
    assert main(["tables", "check"]) == 1
    assert f"{copies[name]}: stale; run `ladder tables generate`" in capsys.readouterr().out
    assert main(["tables", "generate"]) == 0
    assert copies[name].read_bytes() == committed
    assert main(["tables", "check"]) == 0
    assert sorted(path.name for path in copies[name].parent.iterdir()) == sorted(copies)  # no .tmp left


def test_a_doc_without_its_markers_is_a_one_line_error(copies, capsys):
    copy = copies["can.md"]
    copy.write_text(copy.read_text(encoding="utf-8").replace(sensor_doc.END, ""), encoding="utf-8")
    assert main(["tables", "check"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"ladder tables: error: {copy}: the marker lines of a generated section are missing")
    assert error.count("\n") == 1


@pytest.mark.parametrize("verb", [["tables"], ["tables", "generate"], ["tables", "check"]])
def test_each_action_has_its_own_help_without_markup(capsys, verb):
    with pytest.raises(SystemExit) as stopped:
        main([*verb, "--help"])
    assert stopped.value.code == 0
    shown = capsys.readouterr().out
    assert shown.startswith(f"usage: ladder {' '.join(verb)} ")
    assert ("plant parameter file (default: dlk55cs.toml)" in shown) == (len(verb) == 2)  # the option itself
    assert "``" not in shown and ":func:" not in shown


def test_every_generated_file_starts_with_the_mark():
    marks = {files.marked("#"), files.marked("/*", "*/")}
    generated = [path for path in files.GENERATED_DIR.iterdir() if path.suffix in (".py", ".h", ".c")
                 and path.name != "__init__.py"]
    assert sorted(path.name for path in generated) == ["design_schedule.py", "fixed_schedule.py", "ladder_bus.h",
                                                       "ladder_dbc.c", "ladder_dbc.h", "ladder_tables.h"]
    for path in generated:
        assert path.read_text(encoding="utf-8").split("\n", 1)[0] in marks, path
    for section in (sensor_doc, qformat_doc):
        assert files.MARK in section.BEGIN


def test_the_package_imports_without_a_cycle():
    imports = {}
    for path in PACKAGE.glob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "tools.tables":
                names |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("tools.tables."):
                names.add(node.module.rsplit(".", 1)[1])
        imports[path.stem] = names
    assert imports["cli"] == {"pipeline"} and not imports["__init__"]
    done: set[str] = set()
    while len(done) < len(imports):  # peel off the modules whose imports are all done
        ready = {name for name, uses in imports.items() if name not in done and uses <= done}
        assert ready, f"an import cycle among {sorted(set(imports) - done)}"
        done |= ready


def test_nothing_names_the_old_generators_or_the_old_header_path():
    old = ["tools." + "fixed_tables", "tools." + "sensor_table", "tools/" + "generated.py",
           "firmware_ref/c/" + "ladder_tables.h", "tools/" + "tables.py", "tools/" + "fixed_tables"]
    sources = [path for pattern in ("*.md", "*.toml", "**/*.py", "**/*.md", "**/Makefile", "**/*.c", "**/*.h")
               for path in ROOT.glob(pattern) if ".venv" not in path.parts and "build" not in path.parts]
    found = [(path, name) for path in set(sources) for name in old if name in path.read_text(encoding="utf-8")]
    assert not found
