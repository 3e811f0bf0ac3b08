"""The README's main job, end to end: every stage succeeds and writes its files, and every
claim of the report is evaluated and reproduced (a claim that cannot be evaluated fails this
test: it does not show as "not run")."""

import json
import os
import subprocess
import sys

import pytest

from fmu_drill.studies.report import claims_table
from fmu_drill.studies.results import MainJob


def test_fmu_drill_run_writes_every_stage_figures_and_summary(tmp_path):
    out = tmp_path / "results"
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "run", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["stages"]) == {"axial", "analyzers", "coupled", "regimes", "fmu",
                                      "string", "continuation", "laws", "well",
                                      "stability"}
    assert all(st["ok"] for st in summary["stages"].values())
    for fig in ("fig2_anti_resonance.png", "fig4_axial_cycle.png", "fig7_analyzer.png",
                "fig8_analyzer.png", "fig9_analyzer.png", "harmonic_balance_error_vs_K.png",
                "cosim_softspeed.png", "string_stick_slip_cycle.png", "string_reflection.png",
                "string_controllers.png", "continuation_branch.png", "continuation_fig9.png",
                "continuation_coupled_branch.png", "law_comparison.png",
                "well_trajectory.png", "well_torque_drag.png", "well_off_bottom.png",
                "well_controllers.png", "well_regime_map.png", "well_procedure.png",
                "stability_roots.png", "stability_nyquist.png", "stability_map.png"):
        assert (out / fig).stat().st_size > 10_000, fig
    job = MainJob.load(summary)  # the typed results, read back from summary.json
    assert abs(job.axial.period["filippov"] - 6.590452226) < 1e-8
    assert job.analyzers.details["shooting"]["converged"]
    assert job.coupled.presets["anti-resonance"]["regime"] == "anti-resonance"
    assert all(v == "No problems found" for v in job.fmu.validation.values())
    assert (out / "fmus" / "DrillBit.fmu").is_file() and (out / "summary.md").is_file()
    assert "MudMotor.fmu" in job.fmu.validation and (out / "motor_system.ssp").is_file()
    assert job.regimes.failed == 0 and (out / "regime_map.png").is_file()
    ct = job.continuation
    assert abs(ct.threshold_tau - 10.82711) < 5e-6  # (the threshold curve has a time budget)
    assert abs(ct.coupled.loses_stability - 1.6156) < 5e-4
    lw = job.laws  # the two bit-rock laws (tests/test_law_comparison.py checks its numbers)
    assert abs(lw.rgd_loses_stability_rpm - 188.0350) < 1e-3
    assert lw.headline() in (out / "summary.md").read_text()
    wl = job.well  # the deviated well (tests/test_off_bottom.py checks the physics)
    assert wl.off_bottom["steady_rel_error"] < 1e-2
    assert wl.procedure["held_off_bottom"] == 1.0 and wl.procedure["min_wob"] >= 0.0
    assert wl.headline() in (out / "summary.md").read_text()
    assert 'id="well"' in (out / "index.html").read_text()
    sb = job.stability  # steady drilling's roots (tests/test_stability*.py check them)
    assert sb.certified and sb.unstable_count > 0 and sb.time_check["re_error"] < 0.02
    assert sb.headline() in (out / "summary.md").read_text()
    assert 'id="stability"' in (out / "index.html").read_text()
    # the report: every claim evaluated and reproduced
    rows = claims_table(job)
    bad = [r for r in rows if r["status"] != "reproduced"]
    assert not bad, bad
    assert "claims-table" in (out / "index.html").read_text()


def _unwritable_folder():
    """A folder nobody may create files in, root included (sysfs), or None."""
    d = "/sys/kernel"
    if not os.path.isdir(d):
        return None
    try:
        os.close(os.open(os.path.join(d, ".fmu-drill-probe"), os.O_CREAT | os.O_WRONLY))
    except OSError:
        return d
    return None  # pragma: no cover - writable here


@pytest.mark.skipif(_unwritable_folder() is None, reason="no unwritable folder on this system")
@pytest.mark.parametrize("command", ["run", "report"])
def test_unwritable_out_is_refused_before_any_stage(tmp_path, command):
    """A folder the user cannot write to gave raw errno text after the first stage had run:
    now one line naming --out, exit 2, before any work (a folder of sysfs: even root cannot
    create a file there; permission bits would not stop root)."""
    ro = _unwritable_folder()
    for target in (ro, os.path.join(ro, "fmu-drill-new")):  # existing, and new inside it
        r = subprocess.run([sys.executable, "-m", "fmu_drill", command, "--out", target],
                           capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
        assert r.returncode == 2, r.stdout + r.stderr
        line = r.stderr.strip()
        assert "\n" not in line and line.startswith(f"fmu-drill: error: out = '{target}'")
        assert "write to" in line and r.stdout == ""  # (one line: no stage's progress bar)
