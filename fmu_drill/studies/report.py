"""The main job's report: ``index.html`` beside the figures, from the run's typed results.

The page is self-contained apart from the PNG files next to it (inline CSS, no script, no
external link): a table of the paper's claims against the values measured in this run, the
speed figures of the run, and every figure with its caption. ``write_report(out, job)`` takes
the :class:`~.results.MainJob` of ``fmu-drill run`` (its stages' typed results, read as
attributes). A claim whose stage was not asked for shows "not run"; one whose stage failed
"stage failed"; one whose measure cannot be evaluated on a stage that ran "not evaluated"
(with the reason); one whose check fails "NOT reproduced" (never hidden).
"""

from __future__ import annotations

import datetime as _dt
import html
import math
import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

REPRODUCED, NOT_REPRODUCED = "reproduced", "NOT reproduced"
NOT_RUN, STAGE_FAILED, NOT_EVALUATED = "not run", "stage failed", "not evaluated"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (or of MODEL.md) and how this run measures it.

    stages: the stages whose results it reads; measure(*results) -> the measured value (from
    those stages' typed results, in order); check(value) -> the claim holds; expected: what
    the paper says, in words and numbers.
    """

    stages: tuple
    text: str
    source: str
    expected: str
    measure: Callable[[object], object]
    check: Callable[[object], bool]
    fmt: str = "{:.6g}"

    def evaluate(self, job) -> dict:
        row = {"claim": self.text, "source": self.source, "expected": self.expected,
               "stages": list(self.stages), "measured": None}
        recs = [job.records.get(st) for st in self.stages]
        if any(rec is None for rec in recs):
            return {**row, "status": NOT_RUN}
        failed = [rec for rec in recs if not rec.ok]
        if failed:
            return {**row, "status": STAGE_FAILED, "reason": failed[0].error}
        try:
            value = self.measure(*(job.results[st] for st in self.stages))
            if value is None or (isinstance(value, (list, tuple)) and None in value):
                raise ValueError("the stage gave no value")
        except (TypeError, KeyError, IndexError, ValueError, ZeroDivisionError,
                AttributeError, StopIteration) as exc:
            return {**row, "status": NOT_EVALUATED, "reason": f"{type(exc).__name__}: {exc}"}
        try:
            ok = bool(self.check(value))
        except (TypeError, ValueError):
            ok = False
        return {**row, "measured": _format(value, self.fmt),
                "status": REPRODUCED if ok else NOT_REPRODUCED}


def _format(value, fmt: str) -> str:
    if isinstance(value, (list, tuple)):
        return ", ".join(_format(v, fmt) for v in value)
    if isinstance(value, float):
        return fmt.format(value)
    return str(value)


def _bounce(r) -> list:
    b = r.bouncing
    return [b.mean, b.std, b.bouncing_runs, b.runs]


CLAIMS: list[Claim] = [
    Claim(("continuation",), "Hopf point of (27)-(28) at taubar = pi/sqrt(2)",
          "MODEL.md 3, 5; paper sec. 4", "2.221441469079183 (to 2e-15)",
          lambda r: r.hopf_tau, lambda v: abs(v - math.pi / math.sqrt(2)) < 2e-15, "{:.15f}"),
    Claim(("continuation",), "Hopf frequency omega = sqrt(2)", "MODEL.md 5", "1.414214 (to 1e-6)",
          lambda r: r.hopf_omega, lambda v: abs(v - math.sqrt(2)) < 1e-6, "{:.9f}"),
    Claim(("continuation",), "A bounded limit cycle exists up to a threshold taubar*",
          "MODEL.md 3; paper sec. 5", "a finite threshold above the Hopf point",
          lambda r: r.threshold_tau, lambda v: v > math.pi / math.sqrt(2), "{:.5f}"),
    Claim(("axial", "analyzers"), "Filippov simulation and shooting give one period "
          "(tau 4.5, lambda 10, v0 1)", "MODEL.md 4", "|T_sim - T_shoot| < 1e-8",
          lambda ax, an: abs(ax.period["filippov"] - an.shooting_period), lambda v: v < 1e-8,
          "{:.2e}"),
    Claim(("analyzers",), "Period of the cycle", "paper Fig 4",
          "T = 6.5904522 (order-4 converged value)", lambda r: r.shooting_period,
          lambda v: abs(v - 6.5904522262) < 1e-8, "{:.10f}"),
    Claim(("axial",), "The invariant I = w1 + int w2 is conserved exactly", "MODEL.md 3",
          "drift at round-off (< 1e-10)", lambda r: r.invariant_drift["filippov"],
          lambda v: v < 1e-10, "{:.1e}"),
    Claim(("analyzers",), "With constraint (34): exactly one Floquet multiplier at 1",
          "MODEL.md 3, 4; Fig 8", "1 trivial multiplier, |mu - 1| < 1e-9",
          lambda r: [r.trivial_multipliers, r.multiplier_one_error],
          lambda v: v[0] == 1 and v[1] < 1e-9, "{:.1e}"),
    Claim(("analyzers",), "Without (34): a second multiplier at 1 (the continuum of cycles)",
          "MODEL.md 3; paper Fig 8", "2 trivial multipliers", lambda r: r.trivial_free,
          lambda v: v == 2),
    Claim(("analyzers",), "The cycle is stable", "paper Fig 8", "largest non-trivial |mu| < 1",
          lambda r: r.max_nontrivial_modulus, lambda v: v < 1, "{:.4f}"),
    Claim(("analyzers",), "Period against delay has slope 1", "paper Fig 9",
          "|dT/dtau - 1| < 1e-8 on [4, 8]", lambda r: r.fig9_slope_deviation,
          lambda v: v < 1e-8, "{:.1e}"),
    Claim(("continuation",), "Continuation branch: dT/dtau = 1", "paper Fig 9",
          "|slope - 1| < 1e-6 (measured 1.7e-7: the mesh, m = 100)", lambda r: r.slope,
          lambda v: abs(v - 1) < 1e-6, "{:.9f}"),
    Claim(("analyzers",), "Coexisting cycles from different initial data have one period",
          "paper Fig 7", "period spread < 1e-8", lambda r: r.fig7_period_spread,
          lambda v: v < 1e-8, "{:.1e}"),
    Claim(("axial",), "The switch model converges to the Filippov cycle",
          "MODEL.md 4 (Leine-Nijmeijer)", "|T_switch - T_Filippov| < 1e-6 at eta = 1e-4",
          lambda r: abs(r.period["switch"] - r.period["filippov"]), lambda v: v < 1e-6,
          "{:.1e}"),
    Claim(("analyzers",), "DFM estimates the dominant frequency well", "paper sec. 4; MODEL.md 4",
          "frequency error < 10 %", lambda r: r.dfm_relative_error["omega"],
          lambda v: v < 0.10, "{:.1%}"),
    Claim(("analyzers",), "DFM estimates amplitude and mean badly", "paper sec. 4; MODEL.md 4",
          "amplitude or mean error > 20 %",
          lambda r: [r.dfm_relative_error["amplitude_w2"], r.dfm_relative_error["mean_w2"]],
          lambda v: max(v) > 0.20, "{:.1%}"),
    Claim(("coupled",), "Anti-resonance: axial and torsional modes at one common frequency",
          "paper Fig 2; MODEL.md 2", "relative difference < 1e-3",
          lambda r: abs(r.anti_resonance_freq_ratio - 1), lambda v: v < 1e-3, "{:.1e}"),
    Claim(("coupled",), "Anti-resonance: the common frequency is above the torsional natural "
          "frequency", "paper Fig 2; MODEL.md 2", "f / f_natural > 1",
          lambda r: r.anti_resonance_freq, lambda v: v > 1, "{:.3f}"),
    Claim(("coupled",), "Anti-resonance: axial period close to 1", "MODEL.md 2", "in [0.8, 1.5]",
          lambda r: r.anti_resonance_period_axial, lambda v: 0.8 <= v <= 1.5, "{:.3f}"),
    Claim(("coupled",), "Stick-slip: torsion at the natural frequency, axial motion much faster",
          "MODEL.md 2", "f_torsion within 5 % of 1; axial lunges > 5 x faster",
          lambda r: [r.stick_slip_freq_torsional, r.stick_slip_lunge_ratio],
          lambda v: abs(v[0] - 1) < 0.05 and v[1] > 5, "{:.3f}"),
    Claim(("coupled",), "Bit bouncing: the bit leaves the bottom, in a chaotic regime (16 "
          "initial histories 1e-9 apart, t = 150, docs/coupled-model.md section 8)",
          "MODEL.md 2", "off bottom (> 10 % of the time) in at least 2 of the 16 runs; the "
          "fraction's mean and standard deviation over the runs (no single value is "
          "reproducible)", _bounce, lambda v: v[2] >= 2, "{:.3g}"),
    Claim(("axial", "analyzers"), "FDM on the smoothed equation finds the cycle",
          "paper sec. 4; MODEL.md 4", "converged, period within 1 % of the smoothed simulation",
          lambda ax, an: abs(an.fdm_period / ax.period["smooth"] - 1), lambda v: v < 0.01,
          "{:.2%}"),
    Claim(("regimes",), "Anti-resonance lies mainly at low omega0 (regime map omega0 x v0)",
          "MODEL.md 2", "mean omega0 of anti-resonance points below that of stick-slip points",
          lambda r: [r.mean_omega0["anti-resonance"], r.mean_omega0["stick-slip"]],
          lambda v: v[0] < v[1], "{:.2f}"),
    Claim(("string",), "A torsional wave reflects at the top drive with R = (Zc - Z)/(Zc + Z)",
          "MODEL.md 8", "measured |R| equals the analytic one to 5e-3 (0.02-2 Hz, 3 controllers)",
          lambda r: max(r.reflection_max_difference[c] for c in ("stiff", "softspeed",
                                                                 "ztorque")),
          lambda v: v < 5e-3, "{:.1e}"),
    Claim(("string",), "SoftSpeed tuned to the first mode absorbs there; a stiff PI reflects "
          "almost all", "MODEL.md 6, 8",
          "|R| at the tuning frequency well below the stiff PI's (near 1)",
          lambda r: [r.reflection_at_tuning["softspeed"], r.reflection_at_tuning["stiff"]],
          lambda v: v[0] < 0.5 < 0.9 < v[1], "{:.3f}"),
    Claim(("string",), "Absorbing controllers lower torsional stick-slip on a 3 km string "
          "(60 rpm)", "issue 9; MODEL.md 6, 8", "SSI softspeed and ztorque < SSI stiff",
          lambda r: [r.ssi_60rpm[c] for c in ("stiff", "softspeed", "ztorque")],
          lambda v: v[1] < v[0] and v[2] < v[0], "{:.3f}"),
    Claim(("continuation",), "The anti-resonance cycle of the coupled model loses stability "
          "through a complex pair of Floquet multipliers (torus, Neimark-Sacker), followed "
          "past it by shooting", "issue 10; docs/continuation.md",
          "1.623 +- 0.002 on meshes m >= 90; the main job's m = 60 locates it 7e-3 early: "
          "1.6156 +- 5e-4; a complex pair, unstable points converged (residual < 1e-8)",
          lambda r: [r.coupled.loses_stability, r.coupled.n_unstable, r.coupled.max_residual,
                     r.coupled.stability_loss_kind],
          lambda v: abs(v[0] - 1.6156) < 5e-4 and v[1] >= 1 and v[2] < 1e-8
          and "Neimark-Sacker" in v[3], "{:.5g}"),
    Claim(("well",), "Steady rotation off bottom on a deviated well: the surface torque is "
          "the soft-string rotating torque (Johancsik et al. 1984) with the wall friction in "
          "every cell of the dynamic string", "issue 16 items 2, 3; MODEL.md section 9",
          "J well at 60 rpm: mean surface torque = soft-string torque (mu_d) + the string's "
          "viscous drag within 1 %, and the hook load the static one to 1e-9",
          lambda r: [r.off_bottom["steady_rel_error"],
                     abs(r.off_bottom["hook_load"] / r.off_bottom["hook_load_static"] - 1)],
          lambda v: v[0] < 1e-2 and v[1] < 1e-9, "{:.2e}"),
    Claim(("well",), "Off-bottom torsional stick-slip on a deviated well with no bit, only "
          "when the static wall friction is above the dynamic (Aarsnes and Shor 2018)",
          "issue 16 item 7; MODEL.md section 9",
          "J well, stiff PI 5 rpm from rest: the string's bottom stuck > 25 % of the time with "
          "friction 0.3/0.2, never with 0.2/0.2; the swing is compared, not claimed, against "
          "the lumped 2 (1 - mu_d/mu_s) x break-off torque (docs/string.md: not reproduced)",
          lambda r: [r.off_bottom["start_up"]["mu_s > mu_d"]["stick_fraction"],
                     r.off_bottom["start_up"]["mu_s = mu_d"]["stick_fraction"]],
          lambda v: v[0] > 0.25 and v[1] == 0.0, "{:.3f}"),
    Claim(("well",), "A string picked up lifts the bit off the rock; lowered again the bit "
          "tags the rock surface it left", "issue 16 items 4, 7; docs/string.md",
          "J well drilling at 100 rpm, the block picked up at 300 m/h: the bit off bottom for "
          "the whole hold, more than 0.1 m above its deepest cut, the rock's force on it never "
          "negative; lowered at 90 m/h it is back on the rock within a revolution's cut "
          "(+ 1 mm) of its deepest point",
          lambda r: [r.procedure.get("held_off_bottom"), r.procedure.get("lift"),
                     r.procedure.get("min_wob"), r.procedure.get("tag_offset"),
                     r.procedure.get("revolution_cut")],
          lambda v: (v[0] == 1.0 and v[1] > 0.1 and v[2] >= 0.0
                     and -v[4] - 1e-3 < v[3] < 1e-3), "{:.3g}"),
    Claim(("laws",), "Velocity-weakening bit: the growth rate of its steady rotation is the "
          "closed form tq (mu_s - mu_c)/(2 ws) exp(-omega0/ws) of the linearisation (negative "
          "friction slope)", "issue 15 item 2; docs/laws.md",
          "simulated growth rates at 20, 30, 40 rpm equal it to 1e-5 relative",
          lambda r: r.vw_growth_max_rel_error, lambda v: v < 1e-5, "{:.1e}"),
    Claim(("laws",), "Steady rotation on the field BHA: the RGD bit's loses stability below a "
          "speed (the delay's axial mode), the velocity-weakening bit's at every speed",
          "issue 15 item 2; docs/laws.md",
          "RGD axial mode crosses at 188.0350 +- 1e-3 rpm (characteristic roots, bisection), "
          "its rate 8 and 2 rpm below and 2 rpm above equal to simulated ones to 1e-3 "
          "relative; VW Re s > 0 at every speed 20-200 rpm (smallest: 1.3e-9 1/s at 200 rpm)",
          lambda r: [r.rgd_loses_stability_rpm, r.rgd_growth_max_rel_error,
                     min(r.vw_growth_closed)],
          lambda v: abs(v[0] - 188.0350) < 1e-3 and v[1] < 1e-3 and v[2] > 0, "{:.6g}"),
    Claim(("laws",), "The velocity-weakening bit sticks at every speed and more than the RGD "
          "bit; both stick-slip periods are near the string's 2 pi sqrt(I/C)",
          "issue 15 item 2; docs/laws.md",
          "min over speeds of VW - RGD stuck fraction > 0; VW stuck > 7 % at 200 rpm; RGD "
          "stuck <= 12 %; RGD period within 3 % of 2 pi sqrt(I/C); VW's > 1.2 x at 20 rpm, "
          "within 0.5 % at 200 rpm",
          lambda r: [min(v - g for v, g in zip(r.vw["stick_fraction"], r.rgd["stick_fraction"],
                                               strict=True)), r.vw["stick_fraction"][-1],
                     max(r.rgd["stick_fraction"]),
                     max(abs(x - 1) for x in r.rgd["period_ratio"]), r.vw["period_ratio"][0],
                     r.vw["period_ratio"][-1] - 1],
          lambda v: v[0] > 0 and v[1] > 0.07 and v[2] <= 0.12 and v[3] < 0.03 and v[4] > 1.2
          and v[5] < 5e-3, "{:.4g}"),
    Claim(("fmu",), "Every FMU passes fmpy validate (DrillBit, TopDrive, DrillString)",
          "FMI 2.0", "No problems found",
          lambda r: [r.validation[f"{n}.fmu"] for n in ("DrillBit", "TopDrive", "DrillString")],
          lambda v: all(x == "No problems found" for x in v)),
    Claim(("fmu",), "A wave-absorbing controller lowers stick-slip severity (field preset)",
          "MODEL.md 6, 8", "SSI softspeed and ztorque < SSI stiff",
          lambda r: [r.ssi["stiff"], r.ssi["softspeed"], r.ssi["ztorque"]],
          lambda v: v[1] < v[0] and v[2] < v[0], "{:.3f}"),
    Claim(("stability",), "Steady drilling of the distributed string with the RGD bit is "
          "linearly unstable in the typical range (the axial root), the unstable roots "
          "counted by the argument principle", "issue 17; MODEL.md sections 2, 10",
          "well-3km at 60 rpm: a certified count > 0 of roots with Re s > 0 below 20 Hz",
          lambda r: [r.unstable_count, r.certified, r.rightmost["re"]],
          lambda v: v[1] and v[0] > 0 and v[2] > 0, "{:.4g}"),
    Claim(("stability",), "A small perturbation of steady drilling grows at the rightmost "
          "root's rate and frequency before the nonlinearity takes over",
          "issue 17 item 4", "in-process system, 0.5 ms: growth rate within 2 %, frequency "
          "within 0.5 %, the bit in V+ throughout the window",
          lambda r: [r.time_check["re_error"], r.time_check["freq_error"],
                     r.time_check["vplus"]],
          lambda v: v[0] < 0.02 and v[1] < 0.005 and v[2], "{:.2e}"),
    Claim(("stability",), "The paper's lumped model (8)-(11) is the special case of the "
          "distributed linearization (no string, top speed and weight held)",
          "issue 17 item 3; docs/coupled-model.md section 4",
          "the roots equal physics.coupled.characteristic_roots (field preset) to 1e-9",
          lambda r: [r.lumped_max_difference, r.lumped_certified],
          lambda v: v[0] < 1e-9 and v[1], "{:.1e}"),
]

# figure file -> (section, caption); files not listed go to "Other figures"
CAPTIONS: dict[str, tuple[str, str]] = {
    "fig4_axial_cycle.png": ("Axial equation", "Fig 4: the limit cycle of (27)-(28) at taubar "
                             "4.5, lambda 10, vbar0 1, time series and (w1, w2) portrait with "
                             "the zones of the switching surface."),
    "fig4_analyzer.png": ("Analyzers", "Fig 4 from shooting: the cycle with its sliding part."),
    "fig7_analyzer.png": ("Analyzers", "Fig 7: coexisting cycles from different initial "
                          "histories (the continuum indexed by the invariant I)."),
    "fig8_analyzer.png": ("Analyzers", "Fig 8: Floquet multipliers with and without the "
                          "constraint (34)."),
    "fig9_analyzer.png": ("Analyzers", "Fig 9: period against delay, slope 1."),
    "analysis_shooting.png": ("Analyzers", "Shooting: the converged cycle."),
    "analysis_floquet.png": ("Analyzers", "Floquet multipliers from a recorded trajectory."),
    "analysis_dfm.png": ("Analyzers", "Describing Function Method against the true cycle."),
    "analysis_fdm.png": ("Analyzers", "Finite Difference Method on the smoothed equation."),
    "harmonic_balance_error_vs_K.png": ("Analyzers", "Harmonic balance: error against the "
                                        "number of harmonics K."),
    "analysis_coupled_floquet.png": ("Coupled model", "Floquet multipliers of the "
                                     "anti-resonance cycle of the coupled model."),
    "fig2_anti_resonance.png": ("Coupled model", "Fig 2: anti-resonance time series."),
    "continuation_branch.png": ("Continuation", "The axial limit cycle continued in taubar by "
                                "pseudo-arclength from the Hopf point: period, max w2 and "
                                "largest non-trivial multiplier; folds and threshold marked."),
    "continuation_fig9.png": ("Continuation", "Fig 9 from the branch: period against delay "
                              "with the fitted slope."),
    "continuation_threshold_curve.png": ("Continuation", "Threshold taubar* where bounded "
                                         "cycles end, against lambda/vbar0 (two-parameter)."),
    "continuation_coupled_branch.png": ("Continuation", "The anti-resonance cycle of the "
                                        "coupled model continued in omega0 by Newton "
                                        "shooting: period, largest non-trivial Floquet "
                                        "multiplier and minimum bit speed (stable solid, "
                                        "unstable dashed), the located loss of stability "
                                        "and the lower end of the branch."),
    "law_comparison.png": ("Bit-rock laws", "The RGD bit (field preset) against the "
                           "velocity-weakening bit on the same BHA over surface speeds: stuck "
                           "fraction, torsional period over 2 pi sqrt(I/C), peak bit speed over "
                           "Omega0, and the growth rate of steady rotation (RGD: the "
                           "characteristic roots of the coupled model; VW: the closed form and "
                           "simulated rates)."),
    "well_trajectory.png": ("Deviated well", "The J well (well-j-2500): vertical section and "
                            "plan view of the minimum-curvature path through its survey, the "
                            "string's sections drawn along it."),
    "well_torque_drag.png": ("Deviated well", "Soft-string torque and drag on the J well: "
                             "tension (pick-up, slack-off, static, rotating), torque and the "
                             "wall's normal force along the string."),
    "well_off_bottom.png": ("Deviated well", "Off bottom on the J well, stiff PI at 5 rpm from "
                            "rest: the wall friction alone (static 0.3 above dynamic 0.2) "
                            "sticks and slips the string's bottom, no bit."),
    "well_controllers.png": ("Deviated well", "Controller comparison on the J well on bottom "
                             "with the wall friction in every cell: SSI, stick fraction, ROP "
                             "and MSE against the surface set-point."),
    "well_regime_map.png": ("Deviated well", "SSI of the stiff PI on the J well on bottom over "
                            "the wall friction coefficient (static 1.5 x dynamic) and the "
                            "surface speed; red: the bit sticks."),
    "well_procedure.png": ("Deviated well", "A driller's procedure on the J well, in process: "
                           "drilling at 100 rpm, the block picked up at 300 m/h (the string "
                           "pulls the bit off the rock: the rock's force on it drops to 0, "
                           "the string's below 0), held, lowered at 90 m/h until the bit tags "
                           "the surface it left, the weight put back on by the autodriller."),
    "stability_roots.png": ("Stability", "Characteristic roots of steady drilling on "
                            "well-3km (coupled loop, SoftSpeed, 60 rpm, 45 kN): real part "
                            "against frequency up to 20 Hz, the certified count of unstable "
                            "roots in the title."),
    "stability_nyquist.png": ("Stability", "Nyquist diagrams of the axial loop G_a = g_a "
                              "(K_a/s)(1 - exp(-t_N s)) and the torsional loop of the same "
                              "system, drawn as G/(1 + |G|) (the critical point -1 at -1/2), "
                              "with their gain and phase margins."),
    "stability_map.png": ("Stability", "Stability map over rpm x weight on bit on well-3km "
                          "(largest real part and the number of unstable roots below 10 Hz) "
                          "beside the regime the in-process simulation reaches at each "
                          "point."),
    "regime_map.png": ("Regime maps", "Regimes of the coupled model over omega0 x v0 (8 x 8 "
                       "sweep), colour by regime, contours of the stick-slip severity SSI."),
    "string_stick_slip_cycle.png": ("Drill string", "Three-FMU system (TopDrive, DrillString, "
                                    "DrillBit), stiff PI on well-3km: top-drive, string-bottom "
                                    "and bit speeds over two torsional stick-slip cycles."),
    "string_cosim_stiff.png": ("Drill string", "The whole three-FMU run, stiff PI, well-3km."),
    "string_reflection.png": ("Drill string", "Reflection coefficient of each controller at the "
                              "top against frequency: measured with a wave sent up the string, "
                              "beside the analytic |(Zc - Z)/(Zc + Z)|."),
    "string_controllers.png": ("Drill string", "Controller comparison on well-3km: SSI, stick "
                               "fraction, ROP and MSE against the surface speed set-point."),
}


def _caption(name: str) -> tuple[str, str]:
    if name in CAPTIONS:
        return CAPTIONS[name]
    for prefix, section in (("coupled_", "Coupled model"), ("cosim_", "Co-simulation (FMUs)"),
                            ("continuation", "Continuation"), ("regime", "Regime maps"),
                            ("fig9_branch", "Continuation"),
                            ("string", "Drill string"), ("reflection", "Drill string")):
        if name.startswith(prefix):
            return section, name[:-4].replace("_", " ")
    return "Other figures", name[:-4].replace("_", " ")


SECTIONS = ("Axial equation", "Analyzers", "Continuation", "Coupled model", "Bit-rock laws",
            "Regime maps", "Stability",
            "Co-simulation (FMUs)", "Drill string", "Deviated well", "Other figures")


def speed_rows(job) -> list[tuple[str, str]]:
    """Speed figures measured in this run (ratios where a baseline ran in the same run)."""
    rows = [(f"stage {n}", f"{r.seconds:.1f} s" + ("" if r.ok else " (failed)"))
            for n, r in job.records.items()]
    fm, ax, st, an = job.fmu, job.axial, job.string, job.analyzers
    if fm is not None:
        rows += [(f"co-simulation {c}, field preset, 1 ms step", f"{v:.1f} x real time")
                 for c, v in fm.real_time_factor.items()]
    if ax is not None:
        rows += [(f"axial integration ({m})", f"{ax.steps[m] / ax.wall_time_s[m]:.3g} steps/s")
                 for m in ("switch", "smooth") if ax.wall_time_s.get(m)]
    if st is not None:
        rows.append(("three-FMU system (TopDrive, DrillString, DrillBit), well-3km, 1 ms step",
                     f"{st.three_fmu_real_time_factor:.1f} x real time"))
    if an is not None:
        rows.append(("shooting + Floquet (incl. compilation)", f"{an.shooting_time_s:.2f} s"))
    ct = job.continuation
    if ct is not None:
        rows.append(("axial branch Hopf -> threshold (m = 100)",
                     f"{ct.n_points} points, {ct.branch_wall_s:.1f} s wall, "
                     f"{ct.branch_cpu_s:.1f} s CPU"))
        rows.append(("coupled branch by Newton shooting (m = 60)",
                     f"{ct.coupled.n_points} points, {ct.coupled.wall_s:.1f} s wall, "
                     f"{ct.coupled.cpu_s:.1f} s CPU"))
    return rows


_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;width:100%}td,th{border:1px solid #bbb;
padding:4px 8px;text-align:left;vertical-align:top;font-size:14px}th{background:#eee}
.ok{color:#075e07;font-weight:bold}.bad{color:#b00;font-weight:bold}.na{color:#777}
figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}figcaption{font-size:14px}
code{background:#f4f4f4;padding:0 3px}"""


def claims_table(job) -> list[dict]:
    return [c.evaluate(job) for c in CLAIMS]


CLASSES = {REPRODUCED: "ok", NOT_REPRODUCED: "bad", NOT_EVALUATED: "bad", STAGE_FAILED: "bad",
           NOT_RUN: "na"}


def write_report(out: str | Path, job) -> Path:
    """Write ``out/index.html`` for the figures in ``out`` and the run's ``job``
    (:class:`~.results.MainJob`)."""
    out = Path(out)
    esc = html.escape
    rows = claims_table(job)
    n_ok = sum(r["status"] == REPRODUCED for r in rows)
    n_na = sum(r["status"] == NOT_RUN for r in rows)
    n_bad = len(rows) - n_ok - n_na
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             "<title>fmu-drill report</title>", f"<style>{_CSS}</style></head><body>",
             "<h1>fmu-drill: drill-string stick-slip, report of one run</h1>",
             f"<p>Written {esc(_dt.datetime.now().isoformat(timespec='seconds'))} on "
             f"{esc(platform.platform())}, Python {esc(platform.python_version())}. "
             "Model: Richard-Germay-Detournay bit-rock interaction with delay "
             "(Germay, Sepulchre, van de Wouw, Nijmeijer, ENOC 2005). Every number below was "
             "computed in this run; <code>summary.json</code> holds all of them.</p>",
             f'<h2 id="claims">Claims of the paper against this run</h2><p>{n_ok} of '
             f"{len(rows)} reproduced, {n_bad} not reproduced or not evaluated, "
             f"{n_na} not run.</p>",
             '<table id="claims-table"><tr><th>#</th><th>claim</th><th>source</th>'
             "<th>expected</th><th>measured</th><th>status</th></tr>"]
    for i, r in enumerate(rows, 1):
        status = r["status"] + (f" ({r['reason']})" if r.get("reason") else "")
        parts.append(f"<tr><td>{i}</td><td>{esc(r['claim'])}</td><td>{esc(r['source'])}</td>"
                     f"<td>{esc(r['expected'])}</td><td>{esc(r['measured'] or '-')}</td>"
                     f'<td class="{CLASSES[r["status"]]}">{esc(status)}</td></tr>')
    parts.append("</table>")
    if job.well is not None:
        parts.append('<h2 id="well">Deviated well</h2>'
                     f"<p>{esc(job.well.headline())}</p>")
    if job.stability is not None:
        parts.append('<h2 id="stability">Stability of steady drilling</h2>'
                     f"<p>{esc(job.stability.headline())}</p>")
    if job.laws is not None:
        parts.append('<h2 id="laws">Bit-rock laws compared</h2>'
                     f"<p>{esc(job.laws.headline())} Figure <code>law_comparison.png</code>."
                     "</p>")
    failed = {n: r for n, r in job.records.items() if not r.ok}
    if failed:
        parts.append("<h2>Stages that failed</h2><ul>")
        parts += [f"<li><b>{esc(k)}</b>: {esc(v.error)}</li>" for k, v in failed.items()]
        parts.append("</ul>")
    parts.append('<h2 id="speed">Speed in this run</h2><table><tr><th>what</th>'
                 "<th>figure</th></tr>")
    parts += [f"<tr><td>{esc(a)}</td><td>{esc(b)}</td></tr>" for a, b in speed_rows(job)]
    parts.append("</table>")
    parts += _figures(out)
    parts.append("</body></html>")
    path = out / "index.html"
    tmp = out / "index.html.part"
    tmp.write_text("\n".join(parts) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def _figures(out: Path) -> list:
    esc = html.escape
    figs = sorted(p.name for p in out.glob("*.png") if p.name != "report_screenshot.png")
    by_section: dict[str, list[tuple[str, str]]] = {}
    for name in figs:
        sec, cap = _caption(name)
        by_section.setdefault(sec, []).append((name, cap))
    parts = ['<h2 id="figures">Figures</h2>']
    for sec in SECTIONS:
        if sec not in by_section:
            continue
        parts.append(f"<h3>{esc(sec)}</h3>")
        for name, cap in by_section[sec]:
            parts.append(f'<figure><img src="{esc(name)}" alt="{esc(cap)}">'
                         f"<figcaption><code>{esc(name)}</code>: {esc(cap)}</figcaption>"
                         "</figure>")
    return parts
