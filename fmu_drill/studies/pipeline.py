"""The main job (``fmu-drill run`` / ``report``): every part of the project, end to end, into
one folder. One function per stage, each writing its figures and returning a typed result
(:mod:`.results`); :func:`run_job` runs the stages (a failing stage is recorded with its
error, the others still run) and :func:`write_job` writes ``summary.json``, ``summary.md``
and the report ``index.html`` from the same results.

Stages:
  axial         the decoupled axial equation at the paper's parameters (Fig 4 portrait)
  analyzers     shooting, Floquet, DFM, FDM on the same cycle; the paper's Figs 7, 8, 9
  coupled       the full model: every preset (anti-resonance is Fig 2), and the chaotic
                bit-bouncing preset over perturbed histories
  regimes       an 8 x 8 regime map omega0 x v0 of the coupled model
  fmu           build DrillBit, TopDrive and DrillString FMUs, validate, co-simulate the
                three controllers
  string        the three-FMU system (a stick-slip cycle), each controller's reflection at
                the top, the controller comparison on well-3km
  continuation  the axial branch from Hopf to threshold, Fig 9 from it, taubar*(lambda), the
                coupled anti-resonance branch in omega0
  laws          the two bit-rock laws on one BHA over surface speeds (law_comparison.py)
"""

from __future__ import annotations

import os
import tempfile
import time
import traceback
from pathlib import Path

from ..errors import ParameterError
from ..ranges import FRICTIONS
from .results import (
    AnalyzersResult,
    AxialResult,
    BounceStudy,
    ContinuationResult,
    CoupledBranchResult,
    CoupledResult,
    FmuResult,
    LawComparisonResult,
    MainJob,
    RegimesResult,
    StabilityResult,
    StageRecord,
    StringResult,
    WellStudyResult,
)

BOUNCE_RUNS = 16  # perturbed histories of the bit-bouncing preset
BOUNCE_PERTURBATION = 1e-9  # relative change of the initial axial amplitude per history


def stage_axial(out: Path) -> AxialResult:
    from ..physics.axial import AxialParams, MethodOptions
    from ..plotting import plot_axial
    from .axial_summary import simulate_summary

    params = AxialParams(4.5, 10.0, 1.0)
    runs = {}
    for method in FRICTIONS:
        tr, summary = simulate_summary(params, MethodOptions(method=method), 400.0)
        runs[method] = summary
        if method == "filippov":
            tr.save(out / "axial_filippov.npz")
            plot_axial(tr, str(out / "fig4_axial_cycle.png"))
    return AxialResult({m: r["period"] for m, r in runs.items()},
                       {m: r["invariant_drift"] for m, r in runs.items()},
                       {m: r["steps"] for m, r in runs.items()},
                       {m: r["wall_time"] for m, r in runs.items()}, runs)


def stage_analyzers(out: Path) -> AnalyzersResult:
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
    figs = {fig: getattr(figures, fig)(str(out / f"{fig}_analyzer.png"))
            for fig in ("fig4", "fig7", "fig8", "fig9")}
    res["figures"] = figs
    sh, dfm = res["shooting"], res["dfm"]["diagnostics"]["relative_error"]
    periods = [c["period"] for c in figs["fig7"]["cycles"]]
    return AnalyzersResult(
        sh["period"], sh["trivial_multipliers"], sh["diagnostics"]["multiplier_one_error"],
        sh["diagnostics"]["max_nontrivial_modulus"], figs["fig8"]["trivial_free"],
        figs["fig9"]["max_abs_slope_minus_1_tau_4_to_8"], max(periods) - min(periods),
        {k: dfm[k] for k in ("omega", "amplitude_w2", "mean_w2")}, res["fdm"]["period"],
        sh["diagnostics"]["time_total_s"], res)


def bounce_study(t_end: float = 150.0, runs: int = BOUNCE_RUNS,
                 perturbation: float = BOUNCE_PERTURBATION) -> BounceStudy:
    """The bit-bouncing preset from ``runs`` initial histories whose axial amplitude differs
    by k * perturbation: the off-bottom fraction's mean and spread (the regime is chaotic)."""
    import numpy as np

    from ..numerics.coupled_integrator import CoupledOptions, default_history, simulate
    from ..numerics.metrics import coupled_metrics
    from ..physics.coupled import as_dimensionless, load_preset

    p = as_dimensionless(load_preset("bit-bouncing"))
    fr, stuck, regimes = [], [], []
    for k in range(runs):
        hist = default_history(p, axial=0.1 * (1.0 + k * perturbation))
        m = coupled_metrics(simulate(p, CoupledOptions(), t_end, history=hist))
        fr.append(float(m.bounce_fraction))
        stuck.append(float(m.stick_fraction))
        regimes.append(m.regime)
    a = np.array(fr)
    return BounceStudy(runs, perturbation, t_end, fr, stuck, regimes, float(a.mean()),
                       float(a.std(ddof=1)) if runs > 1 else 0.0, int(np.sum(a > 0.1)))


def stage_coupled(out: Path) -> CoupledResult:
    from ..numerics.coupled_integrator import CoupledOptions, simulate
    from ..numerics.metrics import coupled_metrics
    from ..physics.coupled import as_dimensionless, list_presets, load_preset, preset_info
    from ..plotting import plot_coupled

    res = {}
    for name, _ in list_presets():
        p = load_preset(name)
        dim = as_dimensionless(p)
        si = p if dim is not p else None
        run = preset_info(name).get("run", {})
        tr = simulate(dim, CoupledOptions(), float(run.get("t_end", 300.0)))
        m = coupled_metrics(tr, si=si)
        fig = "fig2_anti_resonance.png" if name == "anti-resonance" else f"coupled_{name}.png"
        plot_coupled(tr, str(out / fig), metrics=m, title=name)
        res[name] = {**m.to_dict(), "steps": tr.steps, "wall_time": tr.wall_time}
    ar, ss = res["anti-resonance"], res["stick-slip"]
    t_bounce = float(preset_info("bit-bouncing").get("run", {}).get("t_end", 150.0))
    return CoupledResult(res, ar["freq_axial"] / ar["freq_torsional"], ar["freq_torsional"],
                         ar["period_axial"], ss["freq_torsional"],
                         ss["freq_axial_lunges"] / ss["freq_torsional"],
                         bounce_study(t_bounce))


def stage_regimes(out: Path) -> RegimesResult:
    """A small regime map of the coupled model: omega0 x v0 (8 x 8; the anti-resonance
    preset's other numbers; the grid passes through the anti-resonance and
    torsional-oscillation presets), on the local pool, streamed to regime_map.jsonl."""
    import numpy as np

    from .regime_map import regime_map
    from .sweep import SweepSpec, build_points, load_sweep, parse_grid, run_sweep

    path = out / "regime_map.jsonl"
    path.unlink(missing_ok=True)  # a fresh map each run (the file names its sweep)
    spec = SweepSpec("coupled", preset="anti-resonance", t_end=200.0)
    points = build_points([parse_grid("v0=0.25:2:8"), parse_grid("omega0=1:4.5:8")])
    summary = run_sweep(spec, points, path, progress=False)
    info = regime_map(path, out / "regime_map.png", x="omega0", y="v0")
    _, recs = load_sweep(path)
    by: dict = {}
    for r in recs:
        if not r.get("error"):
            by.setdefault(r.get("regime"), []).append(r["params"]["omega0"])
    return RegimesResult(summary.points, summary.failed, summary.wall_time, summary.workers,
                         dict(info["counts"]), {k: float(np.mean(v)) for k, v in by.items()})


def stage_fmu(out: Path) -> FmuResult:
    from fmpy.validation import validate_fmu

    from ..cosim.build import build_fmus
    from ..cosim.system import cosimulate
    from ..plotting import plot_cosim

    fmus = out / "fmus"
    paths = build_fmus(fmus)
    validation = {}
    for f in sorted(fmus.glob("*.fmu")):
        problems = validate_fmu(str(f))  # what `fmpy validate` checks
        validation[f.name] = ("No problems found" if not problems
                              else f"{len(problems)} problems: " + "; ".join(problems))
        if problems:
            raise RuntimeError(f"fmpy validate {f.name}: " + "; ".join(problems))
    runs = {}
    for controller in ("stiff", "softspeed", "ztorque"):
        r, summary = cosimulate(controller, "field", 20.0, 1e-3, fmus=fmus)
        plot_cosim(r, str(out / f"cosim_{controller}.png"), title=f"{controller}, field preset")
        runs[controller] = summary
    return FmuResult([str(p) for p in (paths.values() if isinstance(paths, dict) else paths)],
                     validation, {c: s["ssi"] for c, s in runs.items()},
                     {c: s["real_time_factor"] for c, s in runs.items()}, runs)


def stage_string(out: Path) -> StringResult:
    """Three-FMU system, reflection at the top, controller comparison (docs/string.md)."""
    import numpy as np

    from ..cosim.string_system import (
        FMUS,
        MOTOR_FMUS,
        as_system_result,
        cosimulate_string,
        string_starts,
        write_string_ssp,
    )
    from ..cosim.system import fmu_dir
    from ..physics.string import load_string_preset
    from ..plotting.string import plot_comparison, plot_reflection, plot_string_system
    from .string_controllers import FREQS, compare_controllers, reflection_study

    preset = load_string_preset("well-3km")  # once: every study below gets the object
    # reflection coefficient at the top, measured by a wave sent up a long pipe
    freqs = np.unique(np.concatenate([np.geomspace(0.02, 3.0, 36), FREQS]))
    refl = reflection_study(preset, freqs)
    plot_reflection(refl, out / "string_reflection.png",
                    title=f"torsional-wave reflection at the top drive ({preset.name} pipe, "
                    f"Z = {next(iter(refl.values()))['Z']:.1f} N m s/rad)")
    at = [list(freqs).index(f) for f in FREQS]
    reflection = {c: {"f_hz": list(FREQS),
                      "measured": [float(abs(d["measured"][k])) for k in at],
                      "analytic": [float(abs(d["analytic"][k])) for k in at],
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
    comparison = {c: [{k: r[k] for k in keys} for r in rows] for c, rows in table.items()}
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
    write_string_ssp(out / "string_system.ssp", string_starts(preset, "softspeed"), fmus)
    mp = load_string_preset("well-3km-motor")  # the four FMUs (docs/motor.md)
    write_string_ssp(out / "motor_system.ssp", string_starts(mp, "softspeed", motor=mp.motor),
                     fmu_dir(out / "fmus", MOTOR_FMUS))
    tuning = list(FREQS).index(0.2)
    return StringResult(
        preset.name, {c: d["max_abs_difference"] for c, d in reflection.items()},
        {c: d["measured"][tuning] for c, d in reflection.items()},
        {c: next(r["ssi"] for r in rows if abs(r["rpm"] - 60.0) < 1e-9)
         for c, rows in comparison.items()},
        summary["real_time_factor"], reflection, comparison, summary,
        str(out / "string_system.ssp"))


def stage_continuation(out: Path) -> ContinuationResult:
    """The Filippov axial branch (lambda 10, vbar0 1, m = 100) from the Hopf point to the
    threshold, its figure and Fig 9 from it, and (within a time budget) the threshold curve
    taubar*(lambda) on a coarse mesh, with one point at vbar0 = 0.5 checking the scaling
    symmetry (taubar* depends on lambda/vbar0 only); the coupled branch."""
    from fmu_drill_analyzers.continuation import (
        COARSE,
        Settings,
        continue_branch,
        fig9_from_branch,
        summary,
        threshold_curve,
    )

    from ..plotting.continuation import plot_threshold_curve

    t0, c0 = time.perf_counter(), time.process_time()
    br = continue_branch(10.0, 1.0, method="filippov", settings=Settings(m=100))
    t_branch, c_branch = time.perf_counter() - t0, time.process_time() - c0
    br.plot(str(out / "continuation_branch.png"),
            title="The axial cycle continued in taubar (filippov, lambda = 10, vbar0 = 1)")
    fig9_from_branch(br, str(out / "continuation_fig9.png"))
    s = summary(br)
    h = br.hopf
    # the threshold curve, coarse (m = 60, h = 0.02), while the stage stays within ~30 s;
    # (10, 1) and (5, 0.5) have one lambda/vbar0: the scaling symmetry says one threshold
    budget = max(0.0, 22.0 - (time.perf_counter() - t0))
    curve = threshold_curve([10.0, 5.0, 5.0, 2.5, 20.0], [1, 0.5, 1, 1, 1], settings=COARSE,
                            budget_s=budget)
    curve["label"] = "filippov, m = 60"
    if curve["lambda"]:
        plot_threshold_curve([curve], str(out / "continuation_threshold_curve.png"))
    tc = {k: curve[k] for k in ("lambda", "v0", "ratio", "threshold_tau", "folds", "skipped")}
    if len(curve["lambda"]) >= 2:
        tc["scaling_difference"] = abs(curve["threshold_tau"][0] - curve["threshold_tau"][1])
    stable = [p.max_multiplier for p in br.points if p.stable and p.value > 3.5]
    return ContinuationResult(
        h.value, h.measures["omega"], h.period, h.measures["dre_dtau"], s["threshold_tau"],
        s["threshold_bracket"], s["threshold_how"], s["grazing"], s["folds"], s["corners"],
        len(br.points), int(sum(p.stable for p in br.points)),
        max(stable) if stable else None, s.get("slope_mean"), s.get("slope_max_dev"),
        int(s.get("slope_points", 0)), s.get("period_minus_tau_mean"), br.end_reason,
        t_branch, c_branch, int(br.timings["map_runs"]), tc, coupled_branch(out))


def coupled_branch(out: Path) -> CoupledBranchResult:
    """The anti-resonance cycle of the coupled model continued in omega0 by Newton shooting
    (m = 60, omega0 steps <= 0.04) from the preset up through its loss of stability to 1.7
    and down to the end of the branch; ``continuation_coupled_branch.png``."""
    from fmu_drill_analyzers.coupled_shooting import continue_shooting, coupled_summary

    t0, c0 = time.perf_counter(), time.process_time()
    br = continue_shooting("anti-resonance", 1.2, 1.7, m=60, dw_max=0.04, ds_max=0.12)
    br.plot(str(out / "continuation_coupled_branch.png"),
            title="The anti-resonance cycle of the coupled model continued in omega0 "
            "(Newton shooting, m = 60)")
    s = coupled_summary(br, 1.5)
    loss = s["stability_loss"]
    return CoupledBranchResult(
        s["loses_stability"], loss.get("kind"), loss.get("multipliers", []),
        s["starts_to_stick"], s["lower_end"], s["lower_end_entry_F"], s["end_reason"],
        s["n_points"], s["n_unstable"], s["max_residual"], s["max_multiplier_range"],
        s["min_bit_speed_min"], time.perf_counter() - t0, time.process_time() - c0)


def stage_laws(out: Path) -> LawComparisonResult:
    """RGD (field preset) against the velocity-weakening bit on the field BHA, 20-200 rpm:
    stick fraction, period, peak speed, stability of steady rotation; law_comparison.png."""
    from .law_comparison import compare_laws

    return LawComparisonResult(**compare_laws(out))


def stage_well(out: Path) -> WellStudyResult:
    """The J well (issue 16): trajectory, torque and drag, off-bottom rotation and stick-slip,
    controllers on bottom with the wall friction, a friction x rpm regime map."""
    from .well_study import deviated_well_study

    return WellStudyResult(**deviated_well_study(out))


def stage_stability(out: Path) -> StabilityResult:
    """Linear stability of steady drilling (issue 17): certified roots, Nyquist and margins,
    the time-domain check, the lumped special case, a stability map beside the regimes."""
    from .stability_study import stability_study

    return StabilityResult(**stability_study(out))


STAGES = {"axial": stage_axial, "analyzers": stage_analyzers, "coupled": stage_coupled,
          "regimes": stage_regimes, "fmu": stage_fmu, "string": stage_string,
          "continuation": stage_continuation, "laws": stage_laws, "well": stage_well,
          "stability": stage_stability}


def check_output_folder(path) -> Path:
    """The output folder, created if needed and checked writable before any work; a
    ParameterError naming ``out`` (one line) when it cannot be."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".fmu-drill-probe-", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError("out", str(path), "a folder this user can write to (here: "
                             f"{exc.strerror or exc})") from None
    return p


def run_job(out, names=None, progress: bool = True) -> MainJob:
    """Run the stages ``names`` (None: all) into ``out``; every stage that fails is recorded
    with its error, the others still run."""
    out = check_output_folder(out)
    names = list(names or STAGES)
    job = MainJob(str(out.resolve()))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(names, desc="fmu-drill run", unit="stage")
    for name in names:
        if bar is not None:
            bar.set_postfix_str(name)
        t0 = time.perf_counter()
        try:
            job.results[name] = STAGES[name](out)
            job.records[name] = StageRecord(name, True, time.perf_counter() - t0)
        except Exception as exc:  # noqa: BLE001 - report every failing stage, run the others
            job.records[name] = StageRecord(name, False, time.perf_counter() - t0,
                                            f"{type(exc).__name__}: {exc}",
                                            traceback.format_exc())
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    job.figures = sorted(p.name for p in out.glob("*.png"))
    return job


def write_job(job: MainJob) -> Path:
    """summary.json, summary.md and index.html into the job's folder (each written under a
    temporary name and renamed). Returns the report's path."""
    from .report import write_report

    out = Path(job.out)
    for name, text in (("summary.json", job.to_json()), ("summary.md", job.markdown())):
        tmp = out / f".{name}.part-{os.getpid()}"
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(out / name)
    return write_report(out, job)


__all__ = ["STAGES", "bounce_study", "check_output_folder", "run_job", "write_job"]
