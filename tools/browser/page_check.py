"""Check an HTML file as a reader sees it: rendered by headless Chromium through Selenium.

:func:`check_page` loads one file at one window width and reports, each a list of lines:

1. external references: every ``src``/``href``/``srcset``/CSS ``url()`` that is neither a
   ``data:`` URI nor a ``#fragment`` (from the DOM), and every network request other than
   the file itself and ``data:`` URIs (from Chromium's network log; http(s), ws(s) and ftp
   are blocked, so a bad page sends nothing out);
2. cut-off lines: boxes with ``overflow: hidden|clip`` whose content is wider than they
   are, and text, tables, preformatted blocks and images that reach past the window's
   right edge outside a scroll container (``overflow: auto|scroll``), or a page that
   scrolls sideways;
3. images that did not decode (``naturalWidth`` 0);
4. JavaScript console errors (uncaught exceptions, failed loads);
5. a full-page PNG screenshot, written where the caller says.

Scroll containers whose content scrolls are listed too (``scrolled``), not counted as problems.
Selenium drives Debian's ``chromium`` through ``chromium-driver``: both come from one
Debian source package, so the driver always matches the browser, and nothing is downloaded.
"""
from __future__ import annotations

import base64
import json
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from selenium import webdriver
from selenium.common.exceptions import WebDriverException
from selenium.webdriver.chrome.service import Service

from tools.browser.tier import BrowserUnavailable, browser_paths

#: every flag the brief of the tier names: no GPU, no network of Chromium's own, a fresh profile
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage",
)  # fmt: skip
BLOCKED_URLS = ("http://*", "https://*", "ws://*", "wss://*", "ftp://*")
WINDOW_HEIGHT_PX = 900
DOM_CHECKS = Path(__file__).with_name("page_check.js").read_text()
#: the fields of a :class:`PageReport` that are problems (checks 1-4)
PROBLEM_CHECKS = (
    "external_references", "requests_out", "clipped", "wider_than_page", "broken_images", "console_errors",
)  # fmt: skip


@dataclass(frozen=True)
class PageReport:
    """What :func:`check_page` found in one file at one window width."""

    url: str
    width_px: int
    external_references: list[str]
    requests_out: list[str]
    clipped: list[str]
    wider_than_page: list[str]
    broken_images: list[str]
    console_errors: list[str]
    scrolled: list[str]
    screenshot: Path

    def problems(self) -> list[str]:
        """One line per finding of checks 1-4 (``scrolled`` is information): empty when the page passes."""
        return [
            f"{self.width_px} px: {name.replace('_', ' ')}: {line}"
            for name in PROBLEM_CHECKS
            for line in getattr(self, name)
        ]


@contextmanager
def chromium_session() -> Iterator[webdriver.Chrome]:
    """A headless Chromium with a fresh profile, its console and network logged; quit after."""
    chromium, chromedriver = browser_paths()
    with tempfile.TemporaryDirectory(prefix="ladder-chromium-") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = str(chromium)
        for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
            options.add_argument(flag)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
        try:
            driver = webdriver.Chrome(options=options, service=Service(executable_path=str(chromedriver)))
        except WebDriverException as error:
            first_line = (error.msg or type(error).__name__).strip().splitlines()[0]
            raise BrowserUnavailable(f"{chromium} did not start under {chromedriver}: {first_line}") from None
        try:
            driver.execute_cdp_cmd("Network.enable", {})
            driver.execute_cdp_cmd("Network.setBlockedURLs", {"urls": list(BLOCKED_URLS)})
            yield driver
        finally:
            driver.quit()


def _requests_out(driver: webdriver.Chrome, page_url: str) -> list[str]:
    """URLs requested since the last call other than the page itself (and its fragments) and data: URIs."""
    requested = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            requested.append(message["params"]["request"]["url"])
    return [url for url in requested if url.split("#")[0] != page_url and not url.startswith("data:")]


def _console_errors(driver: webdriver.Chrome) -> list[str]:
    """Console messages of level SEVERE since the last call."""
    return [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


def _full_page_png(driver: webdriver.Chrome, width_px: int, height_px: int) -> bytes:
    """The page from its top, ``width_px`` by ``height_px``, as PNG (beyond the window too)."""
    shot = driver.execute_cdp_cmd("Page.captureScreenshot", {
        "format": "png", "captureBeyondViewport": True,
        "clip": {"x": 0, "y": 0, "width": width_px, "height": height_px, "scale": 1},
    })  # fmt: skip
    return base64.b64decode(shot["data"])


def check_page(driver: webdriver.Chrome, page: Path, width_px: int, screenshot: Path) -> PageReport:
    """Load ``page`` in a window ``width_px`` wide, run the checks, save the screenshot to ``screenshot``."""
    page_url = page.resolve().as_uri()
    driver.get_log("performance"), driver.get_log("browser")  # drop what an earlier page left
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": width_px, "height": WINDOW_HEIGHT_PX, "deviceScaleFactor": 1, "mobile": False,
    })  # fmt: skip
    driver.get(page_url)
    found = driver.execute_script(DOM_CHECKS)
    screenshot.write_bytes(_full_page_png(driver, width_px, max(found["page_height"], WINDOW_HEIGHT_PX)))
    return PageReport(
        url=page_url, width_px=width_px,
        external_references=found["external_references"], requests_out=_requests_out(driver, page_url),
        clipped=found["clipped"], wider_than_page=found["wider_than_page"],
        broken_images=found["broken_images"], console_errors=_console_errors(driver),
        scrolled=found["scrolled"], screenshot=screenshot,
    )  # fmt: skip
