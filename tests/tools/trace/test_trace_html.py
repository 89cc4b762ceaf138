"""Single-file HTML reports: embedded figures, escaped text, no external resources, atomic writes."""
from __future__ import annotations

import base64
import re
from pathlib import Path

import pytest

from can_io.files import OutputError, write_files
from tools.trace.html import Section, render_html

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(256))


def test_figures_are_embedded_and_text_escaped() -> None:
    page = render_html("Report <A&B>", [Section("Bus", "x < y & <script>alert(1)</script>", [("fig <1>", PNG)]),
                                        Section("Empty")])
    assert page.startswith("<!DOCTYPE html>") and page.count("<h2>") == 2
    assert "<script>" not in page and "&lt;script&gt;" in page and "Report &lt;A&amp;B&gt;" in page
    (encoded,) = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert base64.b64decode(encoded) == PNG
    assert not re.search(r"(href|src)=\"(?!data:)", page) and "<link" not in page and "http" not in page


def test_outputs_are_written_all_or_nothing(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    first, second = tmp_path / "a" / "page.html", blocker / "x.png"  # the second cannot be created
    with pytest.raises(OutputError, match="cannot write .*; choose a writable path"):
        write_files({first: "<html>", second: PNG})
    assert not first.exists() and list((tmp_path / "a").iterdir()) == []
    write_files({first: "<html>é", tmp_path / "b.png": PNG})
    assert first.read_text(encoding="utf-8") == "<html>é" and (tmp_path / "b.png").read_bytes() == PNG
