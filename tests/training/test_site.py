"""reports/index.html in a real headless Chromium: loads offline from file:// with no errors, lists every take."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from tests.browser import chromium, visit


@pytest.fixture(scope="module")
def browser() -> str:
    path = chromium()
    if path is None:
        pytest.skip("no Chromium on this machine (make setup installs Debian's chromium; apt-get was not available)")
    return path


def test_report_loads_offline_without_errors_and_lists_every_take(daily, browser, tmp_path):
    page = daily / "reports" / "index.html"
    seen = visit(page, browser, tmp_path / "report.png")
    assert seen.console_errors == [] and seen.page_errors == []
    assert [u for u in seen.requests if not u.startswith("data:")] == [page.resolve().as_uri()]
    takes = sorted(f"{p.parent.name}/{p.name}" for p in (daily / "raw").glob("*/*") if (p / "session.json").is_file())
    assert sorted(seen.qa_takes) == takes and seen.qa_rows == len(takes) == 8
    assert seen.sorted_takes == sorted(takes, reverse=True)  # the header click sorts
    shot = cv2.imdecode(np.frombuffer(seen.screenshot, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert shot.shape[0] > 1500 and shot.std() > 20 and (shot < 200).mean() > 0.05  # drawn, not blank


def test_report_is_one_self_contained_file(daily):
    text = (daily / "reports" / "index.html").read_text()
    refs = re.findall(r'(?:src|href)="([^"]*)"', text)
    assert refs and all(r.startswith(("data:", "#")) for r in refs)
    assert "http://" not in text and "https://" not in text
    for section in ("Dataset", "Takes and QA gates", "Offsets and drift", "Table 1", "real speech", "Per-channel RMSE",
                    "Truth against prediction", "Loss curves", "Preview"):
        assert section in text
    assert text.count('class="held"') == 2 and "data:video/mp4;base64," in text
