"""docs/architecture.md's contract tables: generated from can_io/contract.py and the DBC."""
from __future__ import annotations

from can_io.contract import INPUT_SIGNALS
from tools import contract_table


def test_the_doc_holds_the_generated_tables() -> None:
    text = contract_table.DOC_PATH.read_text(encoding="utf-8")
    section = text[text.index(contract_table.BEGIN):text.index(contract_table.END) + len(contract_table.END)]
    assert section == contract_table.render(), "run `python -m tools.contract_table --write`"


def test_every_input_signal_has_a_row_naming_its_cycle_input() -> None:
    rows = [line for line in contract_table.render().splitlines() if line.startswith("| `")]
    for signal in INPUT_SIGNALS:
        row = next(row for row in rows if row.startswith(f"| `{signal.signal}` ({signal.message})"))
        assert f"| `{signal.cycle_input}` (fresh: " in row


def test_check_mode_reports_a_stale_doc(tmp_path, monkeypatch, capsys) -> None:
    doc = tmp_path / "architecture.md"
    doc.write_text(f"before\n{contract_table.BEGIN}\nold table\n{contract_table.END}\nafter\n", encoding="utf-8")
    monkeypatch.setattr(contract_table, "DOC_PATH", doc)
    assert contract_table.main([]) == 1 and "stale" in capsys.readouterr().out
    assert contract_table.main(["--write"]) == 0
    assert doc.read_text(encoding="utf-8") == f"before\n{contract_table.render()}\nafter\n"
    assert contract_table.main([]) == 0


def test_missing_markers_are_a_one_line_error(tmp_path, monkeypatch, capsys) -> None:
    doc = tmp_path / "architecture.md"
    doc.write_text("no markers here\n", encoding="utf-8")
    monkeypatch.setattr(contract_table, "DOC_PATH", doc)
    assert contract_table.main(["--write"]) == 2
    assert "markers of the generated section" in capsys.readouterr().err
    assert doc.read_text(encoding="utf-8") == "no markers here\n"  # untouched
