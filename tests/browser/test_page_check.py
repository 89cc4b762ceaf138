"""The page checker itself: a clean page passes, and each deliberately bad page is flagged
by the check that is about it (so every check can fail)."""
from __future__ import annotations

import base64
import io
import struct
from collections.abc import Callable
from pathlib import Path

import pytest
from PIL import Image

from tools.browser.page_check import PageReport

pytestmark = pytest.mark.browser


def _png_data_uri(width: int, height: int) -> str:
    buffer = io.BytesIO()
    Image.new("RGB", (width, height), (40, 90, 160)).save(buffer, "PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def _page(tmp_path: Path, name: str, body: str, style: str = "") -> Path:
    page = tmp_path / f"{name}.html"
    head = f'<meta charset="utf-8"><title>{name}</title><style>body{{font-family:sans-serif}}{style}</style>'
    page.write_text(f'<!DOCTYPE html><html lang="en"><head>{head}</head><body>{body}</body></html>')
    return page


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


LONG_LINE = "x" * 640  # about 5000 px of monospace text (7.8 px a character)


def test_a_clean_page_passes_and_its_scroll_container_is_listed(check_page_at_widths, tmp_path):
    body = (f'<h1>Clean</h1><a href="#figure">to the figure</a>'
            f'<div style="overflow-x:auto"><pre>{LONG_LINE}</pre></div><table><tr><th>a</th><td>1</td></tr></table>'
            f'<img id="figure" alt="blue" src="{_png_data_uri(60, 30)}">')
    reports = check_page_at_widths(_page(tmp_path, "clean", body))
    for report in reports:
        assert report.problems() == []
        assert len(report.scrolled) == 1 and report.scrolled[0].startswith("<div>")
        width, height = _png_size(report.screenshot)
        assert width == report.width_px and height >= 200


BAD_PAGES = [
    ("external_image", '<img alt="x" src="http://example.com/x.png">', "",
     {"external_references": 'src="http://example.com/x.png"', "requests_out": "http://example.com/x.png"}),
    ("external_css", '<p class="bg">text</p>', ".bg{background:url(https://example.com/bg.png)}",
     {"external_references": "url(https://example.com/bg.png)", "requests_out": "https://example.com/bg.png"}),
    ("script_request", "<script>fetch('https://example.com/data.json').catch(() => {})</script>", "",
     {"requests_out": "https://example.com/data.json"}),  # no attribute names it: only the network log can tell
    ("external_link", '<a href="https://example.com/">elsewhere</a>', "",
     {"external_references": 'href="https://example.com/"'}),
    ("relative_file", '<img alt="x" src="figure.png">', "",
     {"external_references": 'src="figure.png"', "requests_out": "figure.png"}),
    ("clipped_pre", f'<div style="overflow:hidden"><pre>{LONG_LINE}</pre></div>', "",
     {"clipped": "(overflow hidden)"}),
    ("wide_table", "<table><tr>" + "<td>column&nbsp;of&nbsp;text</td>" * 80 + "</tr></table>", "",
     {"wider_than_page": "outside a scroll container"}),
    ("wide_text", f'<p style="white-space:nowrap">{"word " * 400}</p>', "",
     {"wider_than_page": "text reaches"}),
    ("broken_image", '<img alt="broken" src="data:image/png;base64,AAAA">', "",
     {"broken_images": 'alt="broken" not decoded'}),
    ("script_error", "<script>throw new Error('deliberate failure')</script>", "",
     {"console_errors": "deliberate failure"}),
]  # fmt: skip


@pytest.mark.parametrize(("name", "body", "style", "expected"), BAD_PAGES, ids=[case[0] for case in BAD_PAGES])
def test_a_bad_page_is_flagged_by_its_check(
    check_page_at_widths: Callable[[Path], list[PageReport]], tmp_path: Path,
    name: str, body: str, style: str, expected: dict[str, str],
) -> None:  # fmt: skip
    for report in check_page_at_widths(_page(tmp_path, name, body, style)):
        for check, text in expected.items():
            found = getattr(report, check)
            assert any(text in line for line in found), f"{report.width_px} px, {check}: {found}"
            problem_start = f"{report.width_px} px: {check.replace('_', ' ')}: "
            assert any(line.startswith(problem_start) for line in report.problems())
