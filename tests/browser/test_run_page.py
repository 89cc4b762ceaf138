"""``ladder run``'s page (report.html) passes the browser checks: its table, every plot
and the trace report of its run over the CAN bus, self-contained, at 1280 and 800 px."""
from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tools.browser.page_check import PageReport
from tools.testtier import REPO_ROOT

pytestmark = pytest.mark.browser


#: a run with n/a rows (40 m), and one whose widest cell is a bound's condition on the run
#: (46 m empty: the residual ratio's notch)
RUNS = {"n/a rows": (["--length", "40"], "n/a (defined for L &gt;= 50 m)"),
        "condition": (["--length", "46", "--payload", "0"],
                      "n/a (defined for L &gt;= 13 m, uncontrolled residual &gt;= 35% of its peak)")}


@pytest.fixture(scope="module", params=list(RUNS))
def run_page(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    options, shown = RUNS[request.param]
    out = tmp_path_factory.mktemp("run-page") / "run"
    done = subprocess.run([sys.executable, "-m", "tools.cli", "run", *options, "--out", str(out)],
                          cwd=REPO_ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, f"ladder run exited {done.returncode}: {done.stderr.strip()}"
    return out / "report.html", shown


def test_run_page_passes_the_browser_checks(check_page_at_widths: Callable[[Path], list[PageReport]],
                                            run_page: tuple[Path, str]) -> None:
    page, shown = run_page
    text = page.read_text()
    assert shown in text  # the table as printed
    assert text.count('src="data:image/png;base64,') == 7  # the run's 4 plots and the trace report's 3
    for report in check_page_at_widths(page):
        assert report.problems() == []
        assert report.screenshot.stat().st_size > 0
