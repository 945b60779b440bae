"""Take docs/img/report.png, the top of a subject's report from the demo run (headless Chromium).

Run from the repository root after ``make run``: ``.venv/bin/python docs/img/report_page.py``.
"""

import shutil
from pathlib import Path

from playwright.sync_api import sync_playwright

OUT = Path(__file__).with_name("report.png")
PAGE = Path("results/S01/report.html").resolve()


def main() -> None:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    args = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=args)
        try:
            view = browser.new_page(viewport={"width": 1100, "height": 600})
            view.goto(PAGE.as_uri())
            view.screenshot(path=str(OUT))
        finally:
            browser.close()


if __name__ == "__main__":
    main()
