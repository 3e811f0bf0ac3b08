"""``fmu-drill run``: the main job. Every part of the project, end to end, into one folder.

Stages (each writes its figures and returns a JSON-able summary):
  axial     the decoupled axial equation at the paper's parameters (Fig 4 phase portrait)
  analyzers shooting, Floquet, DFM, FDM on the same cycle; the paper's Figs 7, 8, 9
  coupled   the full model: anti-resonance (Fig 2) and stick-slip presets, regimes
  fmu       build DrillBit.fmu and TopDrive.fmu, validate, co-simulate the three controllers
  string    the drilling system with a distributed string: the three-FMU system (a stick-slip
            cycle), each controller's reflection at the top against frequency (measured and
            analytic), the controller comparison on well-3km against the set-point
  continuation  the axial branch from Hopf to threshold, Fig 9 from it, taubar*(lambda)
The summary goes to ``summary.json`` and ``summary.md``, and the report to ``index.html``
(the paper's claims against this run, the speed figures, every figure). A stage that fails is
reported in the summary with its error, the others still run, and the exit status is 1.
``fmu-drill report`` is the same job (its name for those who want the page).
"""

from __future__ import annotations

import json
import time
import traceback
from pathlib import Path

from ..ranges import FRICTIONS
from .common import OutDir, Outputs, _clean
from .continuation import stage_main_job as stage_continuation


def register(sub) -> None:
    p = sub.add_parser("run", help="the main job: simulate, analyze, build and co-simulate "
                       "the FMUs; write figures and a summary",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=OutDir(), default="results",
                   help="output folder, existing or new in an existing folder (default: results)")
    p.add_argument("--only", nargs="*", choices=STAGE_NAMES, help="run only these stages")
    p.set_defaults(func=run_main)
    r = sub.add_parser("report", help="the main job, for its report: every stage, then "
                       "index.html with the paper's claims against this run and every figure",
                       description="Run every stage of the main job and write index.html "
                       "(self-contained apart from the PNG figures beside it), summary.json "
                       "and summary.md into --out.")
    r.add_argument("--out", type=OutDir(), default="results",
                   help="output folder, existing or new in an existing folder (default: results)")
    r.set_defaults(func=run_main, only=None)


def stage_axial(out: Path) -> dict:
    from ..cli.axial import simulate_summary
    from ..physics.axial import AxialParams, MethodOptions
    from ..plotting import plot_axial

    params = AxialParams(4.5, 10.0, 1.0)
    res = {}
    for method in FRICTIONS:
        tr, summary = simulate_summary(params, MethodOptions(method=method), 400.0)
        res[method] = summary
        if method == "filippov":
            tr.save(out / "axial_filippov.npz")
            plot_axial(tr, str(out / "fig4_axial_cycle.png"))
    return res


def stage_analyzers(out: Path) -> dict:
    from fmu_drill_analyzers import figures
    from fmu_drill_analyzers.manager import analyze
    from fmu_drill_analyzers.problem import AxialProblem

    from ..physics.axial import AxialParams, MethodOptions

    params = AxialParams(4.5, 10.0, 1.0)
    res = {}
    for name in ("shooting", "floquet", "dfm", "fdm"):
        opts = MethodOptions(method="smooth", eps=100.0) if name == "fdm" else MethodOptions()
        r = analyze(name, AxialProblem(params, opts, constraint=True), None)
        r.write_json(str(out / f"analysis_{name}.json"))
        r.plot(str(out / f"analysis_{name}.png"))
        d = r.to_dict()
        d["multipliers"] = (d.get("multipliers") or [])[:4]
        d.pop("orbit", None)
        res[name] = d
    hb = analyze("dfm", AxialProblem(params, MethodOptions(), constraint=True), None,
                 harmonics=64, sweep=[1, 2, 4, 8, 16, 32],
                 hb_figure=str(out / "harmonic_balance_error_vs_K.png"))
    res["harmonic_balance"] = {k: hb.diagnostics.get(k) for k in ("law", "kappa", "error_vs_k")}
    cf = analyze("coupled-floquet", None, None, preset="anti-resonance", t_end=600.0)
    cf.write_json(str(out / "analysis_coupled_floquet.json"))
    cf.plot(str(out / "analysis_coupled_floquet.png"))
    res["coupled_floquet_anti_resonance"] = {
        "converged": cf.converged, "period": cf.period,
        "largest_multipliers": [[z.real, z.imag] for z in (cf.multipliers[:5]
                                                           if cf.multipliers is not None
                                                           else [])]}
    for fig in ("fig4", "fig7", "fig8", "fig9"):
        res[fig] = getattr(figures, fig)(str(out / f"{fig}_{'analyzer'}.png"))
    return res


def stage_coupled(out: Path) -> dict:
    from ..numerics.coupled_integrator import CoupledOptions, simulate
    from ..numerics.metrics import coupled_metrics
    from ..physics.coupled import SIParams, list_presets, load_preset, preset_info
    from ..plotting import plot_coupled

    res = {}
    for name, _ in list_presets():
        p = load_preset(name)
        si = p if isinstance(p, SIParams) else None
        dim = p.to_dimensionless() if si else p
        run = preset_info(name).get("run", {})
        tr = simulate(dim, CoupledOptions(), float(run.get("t_end", 300.0)))
        m = coupled_metrics(tr, si=si)
        fig = "fig2_anti_resonance.png" if name == "anti-resonance" else f"coupled_{name}.png"
        plot_coupled(tr, str(out / fig), metrics=m, title=name)
        res[name] = {**m.to_dict(), "steps": tr.steps, "wall_time": tr.wall_time}
    return res


def stage_fmu(out: Path) -> dict:
    from fmpy.validation import validate_fmu

    from ..cosim.build import build_fmus
    from ..cosim.system import cosimulate
    from ..plotting import plot_cosim

    fmus = out / "fmus"
    paths = build_fmus(fmus)
    res: dict = {"fmus": [str(p) for p in (paths.values() if isinstance(paths, dict)
                                           else paths)]}
    for f in sorted(fmus.glob("*.fmu")):
        problems = validate_fmu(str(f))  # what `fmpy validate` checks
        res[f"validate {f.name}"] = ("No problems found" if not problems
                                     else f"{len(problems)} problems: " + "; ".join(problems))
        if problems:
            raise RuntimeError(f"fmpy validate {f.name}: " + "; ".join(problems))
    for controller in ("stiff", "softspeed", "ztorque"):
        r, summary = cosimulate(controller, "field", 20.0, 1e-3, fmus=fmus)
        plot_cosim(r, str(out / f"cosim_{controller}.png"), title=f"{controller}, field preset")
        res[controller] = summary
    return res


def stage_regimes(out: Path) -> dict:
    """A small regime map of the coupled model: omega0 x v0 (8 x 8; the anti-resonance
    preset's other numbers; the grid passes through the anti-resonance and
    torsional-oscillation presets), on the local pool, streamed to regime_map.jsonl."""
    import numpy as np

    from ..studies.regime_map import regime_map
    from ..studies.sweep import SweepSpec, build_points, load_sweep, parse_grid, run_sweep

    path = out / "regime_map.jsonl"
    path.unlink(missing_ok=True)  # a fresh map each run (the file names its sweep)
    spec = SweepSpec("coupled", preset="anti-resonance", t_end=200.0)
    points = build_points([parse_grid("v0=0.25:2:8"), parse_grid("omega0=1:4.5:8")])
    summary = run_sweep(spec, points, path, progress=False)
    info = regime_map(path, out / "regime_map.png", x="omega0", y="v0")
    _, recs = load_sweep(path)
    by = {}
    for r in recs:
        if not r.get("error"):
            by.setdefault(r.get("regime"), []).append(r["params"]["omega0"])
    return {"points": summary.points, "failed": summary.failed,
            "wall_time": summary.wall_time, "workers": summary.workers,
            "counts": info["counts"],
            "mean_omega0": {k: float(np.mean(v)) for k, v in by.items()}}


def stage_string(out: Path) -> dict:
    """Three-FMU system, reflection at the top, controller comparison (docs/string.md)."""
    import numpy as np

    from ..cosim.string_system import (
        FMUS,
        as_system_result,
        cosimulate_string,
        string_starts,
        write_string_ssp,
    )
    from ..cosim.system import fmu_dir
    from ..physics.string import load_string_preset
    from ..plotting.string import plot_comparison, plot_reflection, plot_string_system
    from ..studies.string_controllers import FREQS, compare_controllers, reflection_study

    preset = load_string_preset("well-3km")  # once: every study below gets the object
    res: dict = {"preset": preset.name}
    # reflection coefficient at the top, measured by a wave sent up a long pipe
    freqs = np.unique(np.concatenate([np.geomspace(0.02, 3.0, 36), FREQS]))
    refl = reflection_study(preset, freqs)
    plot_reflection(refl, out / "string_reflection.png",
                    title=f"torsional-wave reflection at the top drive ({preset.name} pipe, "
                    f"Z = {next(iter(refl.values()))['Z']:.1f} N m s/rad)")
    res["reflection"] = {c: {"f_hz": list(FREQS),
                             "measured": [float(abs(d["measured"][list(freqs).index(f)]))
                                          for f in FREQS],
                             "analytic": [float(abs(d["analytic"][list(freqs).index(f)]))
                                          for f in FREQS],
                             "max_abs_difference": float(np.max(np.abs(
                                 np.abs(d["measured"]) - np.abs(d["analytic"]))))}
                         for c, d in refl.items()}
    # controller comparison against the surface set-point (in process: the same models)
    rpms = (40, 60, 80, 100, 120, 140, 160)
    table = compare_controllers(preset, rpms, t_end=60.0)
    plot_comparison(table, out / "string_controllers.png",
                    title=f"{preset.name}: controllers against the surface set-point (60 s runs, "
                    "metrics over the last 30 s)")
    keys = ("rpm", "ssi", "stick_fraction", "rop", "mse", "stick_slip_period")
    res["comparison"] = {c: [{k: r[k] for k in keys} for r in rows] for c, rows in
                         table.items()}
    # the three-FMU system on a torsional stick-slip case: the stiff PI at the set-point where
    # the bit sticks most with a period of the string's first mode (not the bit's fast local
    # mode, period ~0.13 s, which sticks it around 100 rpm under every controller)
    stiff = [r for r in table["stiff"] if (r["stick_slip_period"] or 0.0) > 1.0]
    worst = max(stiff, key=lambda r: (r["stick_fraction"], r["ssi"])) if stiff else {
        "rpm": 60.0}
    fmus = fmu_dir(out / "fmus", FMUS)
    r, summary = cosimulate_string(preset, "stiff", rpm=worst["rpm"], t_end=60.0, fmus=fmus)
    period = summary["stick_slip_period"] or 5.0
    plot_string_system(as_system_result(r), out / "string_stick_slip_cycle.png",
                       title=f"stiff PI, {preset.name}, {worst['rpm']:g} rpm (three FMUs, last "
                       "two cycles)", window=(60.0 - 2.2 * period, 60.0))
    plot_string_system(as_system_result(r), out / "string_cosim_stiff.png",
                       title=f"stiff PI, {preset.name}, {worst['rpm']:g} rpm (three FMUs)")
    res["three_fmu_stiff"] = summary
    write_string_ssp(out / "string_system.ssp", string_starts(preset, "softspeed"), fmus)
    res["ssp"] = str(out / "string_system.ssp")
    return res


STAGES = {"axial": stage_axial, "analyzers": stage_analyzers, "coupled": stage_coupled,
          "regimes": stage_regimes, "fmu": stage_fmu, "string": stage_string,
          "continuation": stage_continuation}
STAGE_NAMES = tuple(STAGES)


def run_main(args) -> int:
    from tqdm import tqdm

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = args.only or list(STAGES)
    summary: dict = {"output_folder": str(out.resolve()), "stages": {}}
    failed = []
    bar = tqdm(names, desc="fmu-drill run", unit="stage")
    for name in bar:
        bar.set_postfix_str(name)
        t0 = time.perf_counter()
        try:
            res = STAGES[name](out)
            summary["stages"][name] = {"ok": True, "seconds": time.perf_counter() - t0,
                                       "result": res}
        except Exception as exc:  # noqa: BLE001 - report every failing stage, run the others
            failed.append(name)
            summary["stages"][name] = {"ok": False, "seconds": time.perf_counter() - t0,
                                       "error": f"{type(exc).__name__}: {exc}",
                                       "traceback": traceback.format_exc()}
    summary["figures"] = sorted(p.name for p in out.glob("*.png"))
    with Outputs() as o:
        Path(o.path(out / "summary.json")).write_text(json.dumps(_clean(summary), indent=2))
        Path(o.path(out / "summary.md")).write_text(_markdown(summary))
    from ..studies.report import write_report

    report = write_report(out, summary)
    for name in failed:
        print(f"fmu-drill run: stage {name} failed: {summary['stages'][name]['error']}")
    print(f"wrote {report}, {out / 'summary.json'}, {out / 'summary.md'} and "
          f"{len(summary['figures'])} figures")
    return 1 if failed else 0


def _markdown(summary: dict) -> str:
    lines = ["# fmu-drill run: summary", ""]
    for name, st in summary["stages"].items():
        lines.append(f"## {name} ({'ok' if st['ok'] else 'FAILED'}, {st['seconds']:.1f} s)")
        lines.append("")
        if not st["ok"]:
            lines += ["```", st["error"], "```", ""]
            continue
        lines += ["```json", json.dumps(_clean(st["result"]), indent=1)[:6000], "```", ""]
    lines.append("Figures: " + ", ".join(summary["figures"]))
    return "\n".join(lines) + "\n"
