"""``ladder trace report --html`` pages pass the browser checks: a HIL run of the paper's
experiment and of a scenario with tip pushes and a load step, traced, then reported."""
from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tools.browser.page_check import PageReport
from tools.testtier import REPO_ROOT

pytestmark = pytest.mark.browser

#: a shorter ladder, two tip pushes and a load step: other figures and spectra than the paper's run
OVERTONE_SCENARIO = """\
name = "overtone_gusts"
length_m = 40.0
payload_kg = 300.0
seed = 5
duration_s = 20.0
[lever]
profile = "raise_full"
[[tip_force]]
start_s = 3.0
duration_s = 0.5
peak_n = 1000.0
shape = "one_minus_cosine"
[[tip_force]]
start_s = 7.0
duration_s = 0.1
peak_n = 2000.0
shape = "rectangle"
[[load_step]]
at_s = 5.0
payload_kg = 100.0
"""


def _ladder(*args: str) -> None:
    done = subprocess.run([sys.executable, "-m", "tools.cli", *args], cwd=REPO_ROOT, capture_output=True, text=True,
                          check=False)  # fmt: skip
    assert done.returncode == 0, f"ladder {' '.join(args)} exited {done.returncode}: {done.stderr.strip()}"


def _report_page(folder: Path, name: str, *hil_args: str) -> Path:
    """``ladder hil --trace`` then ``ladder trace report --html``: the page's path."""
    trace, page = folder / f"{name}.log", folder / f"{name}.html"
    _ladder("hil", *hil_args, "--trace", str(trace))
    _ladder("trace", "report", str(trace), "--html", str(page))
    return page


@pytest.fixture(scope="module")
def report_pages(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("trace-pages")
    scenario = folder / "overtone.toml"
    scenario.write_text(OVERTONE_SCENARIO)
    return {
        "paper": _report_page(folder, "paper"),
        "overtone": _report_page(folder, "overtone", "--scenario", str(scenario)),
    }


@pytest.mark.parametrize("run", ["paper", "overtone"])
def test_trace_report_page_passes_the_browser_checks(
    check_page_at_widths: Callable[[Path], list[PageReport]], report_pages: dict[str, Path], run: str
) -> None:
    for report in check_page_at_widths(report_pages[run]):
        assert report.problems() == []
        assert report.screenshot.stat().st_size > 0
