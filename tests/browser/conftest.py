"""Fixtures of the browser tier: one headless Chromium per session, pages checked at two widths.

Any test that uses ``chromium`` (directly or through ``check_page_at_widths``) is marked
``browser`` automatically, so ``make test`` (-m "not vcan and not browser") leaves it out and
``make test-browser`` runs it. Without a Chromium that starts such a test skips, with the
reason; under ``make test-browser`` or in CI (``LADDER_BROWSER_REQUIRED=1`` or ``CI=true``)
it fails instead.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from selenium import webdriver

from tools import testtier
from tools.browser.page_check import PageReport, check_page, chromium_session
from tools.browser.tier import REQUIRED_ENV, BrowserUnavailable

#: window widths every page is checked at: a laptop and a narrow window
WIDTHS_PX = (1280, 800)


def pytest_itemcollected(item: pytest.Item) -> None:
    """A test that uses ``chromium`` is a browser-tier test (before ``-m`` selects)."""
    if "chromium" in getattr(item, "fixturenames", ()):
        item.add_marker(pytest.mark.browser)


@pytest.fixture(scope="session")
def chromium() -> Iterator[webdriver.Chrome]:
    """Headless Chromium under Selenium (tools.browser.page_check.chromium_session), for the session."""
    try:
        with chromium_session() as driver:
            yield driver
    except BrowserUnavailable as error:
        if testtier.tier_required(REQUIRED_ENV):
            pytest.fail(f"{error} (the browser tier is required here: run it with 'make test-browser')", pytrace=False)
        pytest.skip(f"{error}; run 'make browser-deps' (as root), then 'make test-browser'")


@pytest.fixture
def check_page_at_widths(chromium: webdriver.Chrome, tmp_path: Path) -> Callable[[Path], list[PageReport]]:
    """``check(page)``: :func:`check_page` at every width of ``WIDTHS_PX``, screenshots in ``tmp_path``."""

    def check(page: Path) -> list[PageReport]:
        reports = [check_page(chromium, page, width, tmp_path / f"{page.stem}-{width}px.png") for width in WIDTHS_PX]
        for report in reports:
            print(f"{page.name} at {report.width_px} px: screenshot {report.screenshot}; scrolls: {report.scrolled}")
        return reports

    return check
