"""docs/architecture.md's bus contract tables: generated from can_io/contract.py and the DBC."""
from __future__ import annotations

import pytest

from can_io.contract import INPUT_SIGNALS
from tools.errors import UserError
from tools.tables import contract_doc
from tools.tables.files import write_or_check_section


def test_the_doc_holds_the_generated_tables() -> None:
    text = contract_doc.DOC_PATH.read_text(encoding="utf-8")
    section = text[text.index(contract_doc.BEGIN):text.index(contract_doc.END) + len(contract_doc.END)]
    assert section == contract_doc.render(), "run `ladder tables generate`"


def test_every_input_signal_has_a_row_naming_its_cycle_input() -> None:
    rows = [line for line in contract_doc.render().splitlines() if line.startswith("| `")]
    for signal in INPUT_SIGNALS:
        row = next(row for row in rows if row.startswith(f"| `{signal.signal}` ({signal.message})"))
        assert f"| `{signal.cycle_input}` (fresh: " in row


def test_a_stale_doc_is_reported_and_rewritten(tmp_path, capsys) -> None:
    doc = tmp_path / "architecture.md"
    doc.write_text(f"before\n{contract_doc.BEGIN}\nold table\n{contract_doc.END}\nafter\n", encoding="utf-8")
    section = contract_doc.render()
    assert write_or_check_section(doc, contract_doc.BEGIN, contract_doc.END, section, "check") == 1
    assert "stale" in capsys.readouterr().out
    assert write_or_check_section(doc, contract_doc.BEGIN, contract_doc.END, section, "generate") == 0
    assert doc.read_text(encoding="utf-8") == f"before\n{section}\nafter\n"


def test_missing_markers_are_a_one_line_error(tmp_path) -> None:
    doc = tmp_path / "architecture.md"
    doc.write_text("no markers here\n", encoding="utf-8")
    with pytest.raises(UserError, match="marker lines of a generated section are missing"):
        write_or_check_section(doc, contract_doc.BEGIN, contract_doc.END, contract_doc.render(), "generate")
    assert doc.read_text(encoding="utf-8") == "no markers here\n"
