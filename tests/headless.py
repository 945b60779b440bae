"""Headless Chromium for the tests that open pages as a reader would (Debian's ``chromium``,
driven by Playwright). Outside CI a machine without it skips those tests; CI must have it
(``.ci/run`` installs it)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]

needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"), reason="no chromium here"
)


@contextmanager
def chromium() -> Iterator:
    """A launched headless browser (Playwright's ``Browser``), closed afterwards."""
    from playwright.sync_api import sync_playwright

    assert CHROMIUM, "CI must have Debian's chromium (.ci/run installs it)"
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield browser
        finally:
            browser.close()
