"""The README's main job, end to end: every stage succeeds and writes its files."""

import json
import subprocess
import sys


def test_fmu_drill_run_writes_every_stage_figures_and_summary(tmp_path):
    out = tmp_path / "results"
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "run", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["stages"]) == {"axial", "analyzers", "coupled", "regimes", "fmu",
                                      "string", "continuation"}
    assert all(st["ok"] for st in summary["stages"].values())
    for fig in ("fig2_anti_resonance.png", "fig4_axial_cycle.png", "fig7_analyzer.png",
                "fig8_analyzer.png", "fig9_analyzer.png", "harmonic_balance_error_vs_K.png",
                "cosim_softspeed.png", "string_stick_slip_cycle.png", "string_reflection.png",
                "string_controllers.png", "continuation_coupled_branch.png"):
        assert (out / fig).stat().st_size > 10_000, fig
    res = summary["stages"]
    assert abs(res["axial"]["result"]["filippov"]["period"] - 6.590452226) < 1e-8
    assert res["analyzers"]["result"]["shooting"]["converged"]
    assert res["coupled"]["result"]["anti-resonance"]["regime"] == "anti-resonance"
    assert all("No problems found" in v for k, v in res["fmu"]["result"].items()
               if k.startswith("validate"))
    assert (out / "fmus" / "DrillBit.fmu").is_file() and (out / "summary.md").is_file()
    assert res["regimes"]["result"]["failed"] == 0 and (out / "regime_map.png").is_file()
    # the report: every claim whose stage ran is reproduced, none is contradicted
    from fmu_drill.studies.report import claims_table

    rows = claims_table(summary)
    assert not [r for r in rows if r["status"] == "NOT reproduced"], rows
    assert "claims-table" in (out / "index.html").read_text()
