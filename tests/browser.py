"""A real headless Chromium (Debian's `chromium`) driven by Playwright: load a page, record what it did."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path


def chromium() -> str | None:
    """Path of the system Chromium, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass
class Visit:
    """What a page did while it loaded: console errors, page errors, requests, and a full-page screenshot."""

    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    screenshot: bytes = b""
    qa_rows: int = 0
    qa_takes: list[str] = field(default_factory=list)
    sorted_takes: list[str] = field(default_factory=list)


def visit(page_path: Path, executable: str, shot: Path | None = None) -> Visit:
    """Open `page_path` from file:// with the network cut off, then click the QA table's first header twice."""
    from playwright.sync_api import sync_playwright

    out = Visit()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, headless=True, args=["--no-sandbox"])
        try:
            ctx = browser.new_context(viewport={"width": 1400, "height": 900}, offline=True)
            page = ctx.new_page()
            page.on("console", lambda m: out.console_errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: out.page_errors.append(str(e)))
            page.on("request", lambda r: out.requests.append(r.url))
            page.goto(page_path.resolve().as_uri(), wait_until="load")
            cells = page.locator("#qa-table tbody tr td:first-child")
            out.qa_takes = cells.all_inner_texts()
            out.qa_rows = len(out.qa_takes)
            page.locator("#qa-table thead th").first.click()
            page.locator("#qa-table thead th").first.click()  # descending
            out.sorted_takes = cells.all_inner_texts()
            out.screenshot = page.screenshot(full_page=True, path=str(shot) if shot else None)
        finally:
            browser.close()
    return out
