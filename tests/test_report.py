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

import numpy as np
import pytest

from fmu_drill.studies.report import CLAIMS, claims_table, write_report
from fmu_drill.studies.results import MainJob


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
    job = MainJob.load(json.loads((run_out / "summary.json").read_text()))
    rows = {r["claim"]: r for r in claims_table(job)}
    ar = "Anti-resonance: axial and torsional modes at one common frequency"
    assert rows[ar]["status"] == "reproduced"
    # stages that did not run are "not run", never "reproduced"
    assert rows["Period of the cycle"]["status"] == "not run"
    # a contradicting measurement turns the same claim into NOT reproduced
    job.results["coupled"].anti_resonance_freq_ratio *= 1.1
    assert {r["claim"]: r for r in claims_table(job)}[ar]["status"] == "NOT reproduced"
    # a value the stage did not give (on a stage that ran) is "not evaluated", not "not run"
    job.results["coupled"].anti_resonance_freq_ratio = None
    row = {r["claim"]: r for r in claims_table(job)}[ar]
    assert row["status"] == "not evaluated" and row["reason"]
    assert job.coupled.presets["anti-resonance"]["regime"] == "anti-resonance"


def test_bit_bouncing_claim_states_the_spread_over_perturbed_histories(run_out):
    """The preset is chaotic (docs/coupled-model.md section 8): the claim is measured over
    16 histories 1e-9 apart, each run's off-bottom fraction kept; the mean and the standard
    deviation are what the report shows, and the check asks for bouncing runs, not for one
    fraction above 0."""
    job = MainJob.load(json.loads((run_out / "summary.json").read_text()))
    b = job.coupled.bouncing
    assert b.runs == 16 == len(b.fractions) == len(b.regimes) and b.perturbation == 1e-9
    f = np.array(b.fractions)
    assert abs(b.mean - f.mean()) < 1e-12 and abs(b.std - f.std(ddof=1)) < 1e-12
    assert b.bouncing_runs == int(np.sum(f > 0.1)) >= 2
    assert len(set(np.round(f, 6))) > 4  # chaotic: the runs differ (measured 0 .. 0.72)
    row = next(r for r in claims_table(job) if r["claim"].startswith("Bit bouncing"))
    assert row["status"] == "reproduced"
    assert row["measured"].count(",") == 3  # mean, std, bouncing runs, runs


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
    write_report(tmp_path, MainJob(str(tmp_path)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html"]
    assert "0 of" in Path(tmp_path / "index.html").read_text()
