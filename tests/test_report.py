"""The report: index.html links every figure of the run, carries the claims table, evaluates
claims honestly (a failing check shows as NOT reproduced), and renders in headless Chromium
with every image loaded (a screenshot is written beside it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

from fmu_drill.studies.report import CLAIMS, claims_table, get, write_report


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.tables, self.rows, self.links = [], [], 0, []
        self._in_claims = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a["src"])
        if tag == "table":
            self.tables.append(a.get("id"))
            self._in_claims = a.get("id") == "claims-table"
        if tag == "tr" and self._in_claims:
            self.rows += 1
        if tag in ("a", "link", "script"):
            self.links.append((tag, a))

    def handle_endtag(self, tag):
        if tag == "table":
            self._in_claims = False


@pytest.fixture(scope="module")
def run_out(tmp_path_factory):
    """A real (short) main-job run: the coupled stage only (its figures and numbers)."""
    out = tmp_path_factory.mktemp("report")
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "run", "--only", "coupled",
                        "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


def test_index_html_parses_and_links_every_figure(run_out):
    page = _Page()
    page.feed((run_out / "index.html").read_text())
    figures = sorted(p.name for p in run_out.glob("*.png") if p.name != "report_screenshot.png")
    assert len(figures) >= 6  # one per coupled preset
    assert sorted(page.imgs) == figures
    assert page.rows == len(CLAIMS) + 1  # header + one row per claim
    # self-contained apart from the PNGs: no script, stylesheet or link to anywhere
    assert page.links == []


def test_claims_are_evaluated_not_assumed(run_out):
    summary = json.loads((run_out / "summary.json").read_text())
    rows = {r["claim"]: r for r in claims_table(summary)}
    ar = "Anti-resonance: axial and torsional modes at one common frequency"
    assert rows[ar]["status"] == "reproduced"
    # stages that did not run are "not run", never "reproduced"
    assert rows["Period of the cycle"]["status"] == "not run"
    # a contradicting measurement turns the same claim into NOT reproduced
    summary["stages"]["coupled"]["result"]["anti-resonance"]["freq_axial"] *= 1.1
    assert {r["claim"]: r for r in claims_table(summary)}[ar]["status"] == "NOT reproduced"
    assert get(summary, "stages.coupled.result.anti-resonance.regime") == "anti-resonance"
    assert get(summary, "stages.nope.x", "d") == "d"


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_report_renders_in_headless_chromium_with_every_image(run_out):
    exe = _chromium()
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("chromium not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, headless=True, args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"])
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 1600})
            page.goto((run_out / "index.html").as_uri(), wait_until="load")
            images = page.evaluate("Array.from(document.images).map(i => "
                                   "[i.getAttribute('src'), i.complete, i.naturalWidth])")
            rows = page.evaluate("document.querySelectorAll('#claims-table tr').length")
            shot = run_out / "report_screenshot.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert images and all(ok and w > 100 for _, ok, w in images), images
    assert rows == len(CLAIMS) + 1
    assert shot.stat().st_size > 50_000


def test_write_report_leaves_no_partial_file(tmp_path):
    write_report(tmp_path, {"stages": {}})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html"]
    assert "0 of" in Path(tmp_path / "index.html").read_text()
