"""``ladder campaign``'s page (report.html) passes the browser checks at 1280 and 800 px: a real
campaign of a few runs (a pass map per uncertainty, histograms, worst cases with their commands)."""
from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tools.browser.page_check import PageReport
from tools.testtier import REPO_ROOT

pytestmark = pytest.mark.browser

SPEC = """\
name = "browser"
experiments = ["move", "push"]
[grid]
length_m = [25.0, 30.0]
payload_kg = [0.0, 300.0]
stiffness_factor = [0.9, 1.1]
"""


@pytest.fixture(scope="module")
def campaign_page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("campaign-page")
    (folder / "browser.toml").write_text(SPEC, encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "tools.cli", "campaign", str(folder / "browser.toml"), "--serial",
                           "--quiet", "--out", str(folder / "out")],
                          cwd=REPO_ROOT, capture_output=True, text=True, check=False)
    assert done.returncode in (0, 1), f"ladder campaign exited {done.returncode}: {done.stderr.strip()}"
    return folder / "out" / "report.html"


def test_campaign_page_passes_the_browser_checks(check_page_at_widths: Callable[[Path], list[PageReport]],
                                                 campaign_page: Path) -> None:
    text = campaign_page.read_text(encoding="utf-8")
    assert text.count('src="data:image/png;base64,') == 2  # the pass maps and the histograms
    assert "ladder run --scenario " in text and "stiffness x0.90" in text and "stiffness x1.10" in text
    for report in check_page_at_widths(campaign_page):
        assert report.problems() == []
        assert report.screenshot.stat().st_size > 0
