"""The main job's report: ``index.html`` beside the figures, from the run's summary.

The page is self-contained apart from the PNG files next to it (inline CSS, no script, no
external link): a table of the paper's claims against the values measured in this run, the
speed figures of the run, and every figure with its caption. ``write_report(out, summary)``
takes the summary that ``fmu-drill run`` writes to ``summary.json``; a claim whose stage did
not run shows as "not run", one whose check fails as "NOT reproduced" (never hidden).
"""

from __future__ import annotations

import datetime as _dt
import html
import math
import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


def get(summary: dict, path: str, default=None):
    """The value at a dotted ``path`` of the summary (``stages.axial.result.filippov.period``);
    list items by index (``multipliers.0.0``); ``default`` where any part is missing."""
    cur = summary
    for part in path.split("."):
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
        elif isinstance(cur, list) and part.lstrip("-").isdigit() and -len(cur) <= int(part) \
                < len(cur):
            cur = cur[int(part)]
        else:
            return default
    return cur


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (or of MODEL.md) and how this run measures it.

    measure(summary) -> the measured value (None: its stage did not run); check(value) -> the
    claim holds; expected: what the paper says, in words and numbers.
    """

    text: str
    source: str
    expected: str
    measure: Callable[[dict], object]
    check: Callable[[object], bool]
    fmt: str = "{:.6g}"

    def evaluate(self, summary: dict) -> dict:
        try:
            value = self.measure(summary)
        except (TypeError, KeyError, IndexError, ValueError, ZeroDivisionError, AttributeError,
                StopIteration):
            value = None
        if value is None:
            return {"claim": self.text, "source": self.source, "expected": self.expected,
                    "measured": None, "status": "not run"}
        try:
            ok = bool(self.check(value))
        except (TypeError, ValueError):
            ok = False
        return {"claim": self.text, "source": self.source, "expected": self.expected,
                "measured": _format(value, self.fmt),
                "status": "reproduced" if ok else "NOT reproduced"}


def _format(value, fmt: str) -> str:
    if isinstance(value, (list, tuple)):
        return ", ".join(_format(v, fmt) for v in value)
    if isinstance(value, float):
        return fmt.format(value)
    return str(value)


def _diff(a: str, b: str):
    return lambda s: abs(get(s, a) - get(s, b))


def _ratio(a: str, b: str):
    return lambda s: get(s, a) / get(s, b)


AX = "stages.axial.result"
AN = "stages.analyzers.result"
CO = "stages.coupled.result"
FM = "stages.fmu.result"
CT = "stages.continuation.result"
ST = "stages.string.result"


def _at_rpm(s: dict, controller: str, rpm: float, key: str = "ssi"):
    rows = get(s, f"{ST}.comparison.{controller}")
    return next(r[key] for r in rows if abs(r["rpm"] - rpm) < 1e-9)

CLAIMS: list[Claim] = [
    Claim("Hopf point of (27)-(28) at taubar = pi/sqrt(2)", "MODEL.md 3, 5; paper sec. 4",
          "2.221441 (to 1e-6)", lambda s: get(s, f"{CT}.hopf_tau"),
          lambda v: abs(v - math.pi / math.sqrt(2)) < 1e-6, "{:.9f}"),
    Claim("Hopf frequency omega = sqrt(2)", "MODEL.md 5", "1.414214 (to 1e-6)",
          lambda s: get(s, f"{CT}.hopf_omega"), lambda v: abs(v - math.sqrt(2)) < 1e-6,
          "{:.9f}"),
    Claim("A bounded limit cycle exists up to a threshold taubar*", "MODEL.md 3; paper sec. 5",
          "a finite threshold above the Hopf point", lambda s: get(s, f"{CT}.threshold_tau"),
          lambda v: v > math.pi / math.sqrt(2), "{:.4f}"),
    Claim("Filippov simulation and shooting give one period (tau 4.5, lambda 10, v0 1)",
          "MODEL.md 4", "|T_sim - T_shoot| < 1e-8",
          _diff(f"{AX}.filippov.period", f"{AN}.shooting.period"), lambda v: v < 1e-8, "{:.2e}"),
    Claim("Period of the cycle", "paper Fig 4", "T = 6.5904522 (order-4 converged value)",
          lambda s: get(s, f"{AN}.shooting.period"), lambda v: abs(v - 6.5904522262) < 1e-8,
          "{:.10f}"),
    Claim("The invariant I = w1 + int w2 is conserved exactly", "MODEL.md 3",
          "drift at round-off (< 1e-10)", lambda s: get(s, f"{AX}.filippov.invariant_drift"),
          lambda v: v < 1e-10, "{:.1e}"),
    Claim("With constraint (34): exactly one Floquet multiplier at 1", "MODEL.md 3, 4; Fig 8",
          "1 trivial multiplier, |mu - 1| < 1e-9",
          lambda s: [get(s, f"{AN}.shooting.trivial_multipliers"),
                     get(s, f"{AN}.shooting.diagnostics.multiplier_one_error")],
          lambda v: v[0] == 1 and v[1] < 1e-9, "{:.1e}"),
    Claim("Without (34): a second multiplier at 1 (the continuum of cycles)",
          "MODEL.md 3; paper Fig 8", "2 trivial multipliers",
          lambda s: get(s, f"{AN}.fig8.trivial_free"), lambda v: v == 2),
    Claim("The cycle is stable", "paper Fig 8", "largest non-trivial |mu| < 1",
          lambda s: get(s, f"{AN}.shooting.diagnostics.max_nontrivial_modulus"),
          lambda v: v < 1, "{:.4f}"),
    Claim("Period against delay has slope 1", "paper Fig 9", "|dT/dtau - 1| < 1e-8 on [4, 8]",
          lambda s: get(s, f"{AN}.fig9.max_abs_slope_minus_1_tau_4_to_8"), lambda v: v < 1e-8,
          "{:.1e}"),
    Claim("Continuation branch: dT/dtau = 1", "paper Fig 9", "|slope - 1| < 1e-6",
          lambda s: get(s, f"{CT}.slope"), lambda v: abs(v - 1) < 1e-6, "{:.9f}"),
    Claim("Coexisting cycles from different initial data have one period", "paper Fig 7",
          "period spread < 1e-8",
          lambda s: (max(c["period"] for c in get(s, f"{AN}.fig7.cycles"))
                     - min(c["period"] for c in get(s, f"{AN}.fig7.cycles"))),
          lambda v: v < 1e-8, "{:.1e}"),
    Claim("The switch model converges to the Filippov cycle", "MODEL.md 4 (Leine-Nijmeijer)",
          "|T_switch - T_Filippov| < 1e-6 at eta = 1e-4",
          _diff(f"{AX}.switch.period", f"{AX}.filippov.period"), lambda v: v < 1e-6, "{:.1e}"),
    Claim("DFM estimates the dominant frequency well", "paper sec. 4; MODEL.md 4",
          "frequency error < 10 %", lambda s: get(s, f"{AN}.dfm.diagnostics.relative_error.omega"),
          lambda v: v < 0.10, "{:.1%}"),
    Claim("DFM estimates amplitude and mean badly", "paper sec. 4; MODEL.md 4",
          "amplitude or mean error > 20 %",
          lambda s: [get(s, f"{AN}.dfm.diagnostics.relative_error.amplitude_w2"),
                     get(s, f"{AN}.dfm.diagnostics.relative_error.mean_w2")],
          lambda v: max(v) > 0.20, "{:.1%}"),
    Claim("FDM on the smoothed equation finds the cycle", "paper sec. 4; MODEL.md 4",
          "converged, period within 1 % of the smoothed simulation",
          lambda s: abs(get(s, f"{AN}.fdm.period") / get(s, f"{AX}.smooth.period") - 1),
          lambda v: v < 0.01, "{:.2%}"),
    Claim("Anti-resonance: axial and torsional modes at one common frequency",
          "paper Fig 2; MODEL.md 2", "relative difference < 1e-3",
          lambda s: abs(_ratio(f"{CO}.anti-resonance.freq_axial",
                               f"{CO}.anti-resonance.freq_torsional")(s) - 1),
          lambda v: v < 1e-3, "{:.1e}"),
    Claim("Anti-resonance: the common frequency is above the torsional natural frequency",
          "paper Fig 2; MODEL.md 2", "f / f_natural > 1",
          lambda s: get(s, f"{CO}.anti-resonance.freq_torsional"), lambda v: v > 1, "{:.3f}"),
    Claim("Anti-resonance: axial period close to 1", "MODEL.md 2", "in [0.8, 1.5]",
          lambda s: get(s, f"{CO}.anti-resonance.period_axial"), lambda v: 0.8 <= v <= 1.5,
          "{:.3f}"),
    Claim("Stick-slip: torsion at the natural frequency, axial motion much faster",
          "MODEL.md 2", "f_torsion within 5 % of 1; axial lunges > 5 x faster",
          lambda s: [get(s, f"{CO}.stick-slip.freq_torsional"),
                     _ratio(f"{CO}.stick-slip.freq_axial_lunges",
                            f"{CO}.stick-slip.freq_torsional")(s)],
          lambda v: abs(v[0] - 1) < 0.05 and v[1] > 5, "{:.3f}"),
    Claim("Bit bouncing preset leaves the bottom", "MODEL.md 2", "off-bottom fraction > 0",
          lambda s: get(s, f"{CO}.bit-bouncing.bounce_fraction"), lambda v: v > 0, "{:.1%}"),
    Claim("Anti-resonance lies mainly at low omega0 (regime map omega0 x v0)", "MODEL.md 2",
          "mean omega0 of anti-resonance points below that of stick-slip points",
          lambda s: [get(s, "stages.regimes.result.mean_omega0.anti-resonance"),
                     get(s, "stages.regimes.result.mean_omega0.stick-slip")],
          lambda v: v[0] < v[1], "{:.2f}"),
    Claim("A torsional wave reflects at the top drive with R = (Zc - Z)/(Zc + Z)",
          "MODEL.md 8", "measured |R| equals the analytic one to 5e-3 (0.02-2 Hz, 3 controllers)",
          lambda s: max(get(s, f"{ST}.reflection.{c}.max_abs_difference")
                        for c in ("stiff", "softspeed", "ztorque")),
          lambda v: v < 5e-3, "{:.1e}"),
    Claim("SoftSpeed tuned to the first mode absorbs there; a stiff PI reflects almost all",
          "MODEL.md 6, 8", "|R| at the tuning frequency well below the stiff PI's (near 1)",
          lambda s: [get(s, f"{ST}.reflection.softspeed.measured")[
                         get(s, f"{ST}.reflection.softspeed.f_hz").index(0.2)],
                     get(s, f"{ST}.reflection.stiff.measured")[
                         get(s, f"{ST}.reflection.stiff.f_hz").index(0.2)]],
          lambda v: v[0] < 0.5 < 0.9 < v[1], "{:.3f}"),
    Claim("Absorbing controllers lower torsional stick-slip on a 3 km string (60 rpm)",
          "issue 9; MODEL.md 6, 8", "SSI softspeed and ztorque < SSI stiff",
          lambda s: [_at_rpm(s, c, 60.0) for c in ("stiff", "softspeed", "ztorque")],
          lambda v: v[1] < v[0] and v[2] < v[0], "{:.3f}"),
    Claim("The anti-resonance cycle of the coupled model loses stability through a complex "
          "pair of Floquet multipliers (torus, Neimark-Sacker), followed past it by shooting",
          "issue 10; docs/continuation.md", "|mu| = 1 located in [1.59, 1.63] (settled "
          "simulations: ~1.60), a complex pair, unstable points converged",
          lambda s: [get(s, f"{CT}.coupled.loses_stability"),
                     get(s, f"{CT}.coupled.n_unstable"),
                     get(s, f"{CT}.coupled.max_residual")],
          lambda v: 1.59 <= v[0] <= 1.63 and v[1] >= 1 and v[2] < 1e-8, "{:.5g}"),
    Claim("Every FMU passes fmpy validate (DrillBit, TopDrive, DrillString)", "FMI 2.0",
          "No problems found",
          lambda s: [get(s, FM)[f"validate {n}.fmu"] for n in ("DrillBit", "TopDrive",
                                                              "DrillString")],
          lambda v: all(x == "No problems found" for x in v)),
    Claim("A wave-absorbing controller lowers stick-slip severity (field preset)",
          "MODEL.md 6, 8", "SSI softspeed and ztorque < SSI stiff",
          lambda s: [get(s, f"{FM}.stiff.ssi"), get(s, f"{FM}.softspeed.ssi"),
                     get(s, f"{FM}.ztorque.ssi")],
          lambda v: v[1] < v[0] and v[2] < v[0], "{:.3f}"),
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


SECTIONS = ("Axial equation", "Analyzers", "Continuation", "Coupled model", "Regime maps",
            "Co-simulation (FMUs)", "Drill string", "Other figures")


def speed_rows(summary: dict) -> list[tuple[str, str]]:
    """Speed figures measured in this run (ratios where a baseline ran in the same run)."""
    rows = []
    for name, st in summary.get("stages", {}).items():
        rows.append((f"stage {name}", f"{st.get('seconds', float('nan')):.1f} s"
                     + ("" if st.get("ok") else " (failed)")))
    for c in ("stiff", "softspeed", "ztorque"):
        v = get(summary, f"{FM}.{c}.real_time_factor")
        if v is not None:
            rows.append((f"co-simulation {c}, field preset, 1 ms step", f"{v:.1f} x real time"))
    for m in ("switch", "smooth"):
        steps, wall = get(summary, f"{AX}.{m}.steps"), get(summary, f"{AX}.{m}.wall_time")
        if steps and wall:
            rows.append((f"axial integration ({m})", f"{steps / wall:.3g} steps/s"))
    v = get(summary, f"{ST}.three_fmu_stiff.real_time_factor")
    if v is not None:
        rows.append(("three-FMU system (TopDrive, DrillString, DrillBit), well-3km, 1 ms step",
                     f"{v:.1f} x real time"))
    t = get(summary, f"{AN}.shooting.diagnostics.time_total_s")
    if t is not None:
        rows.append(("shooting + Floquet (incl. compilation)", f"{t:.2f} s"))
    return rows


_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;width:100%}td,th{border:1px solid #bbb;
padding:4px 8px;text-align:left;vertical-align:top;font-size:14px}th{background:#eee}
.ok{color:#075e07;font-weight:bold}.bad{color:#b00;font-weight:bold}.na{color:#777}
figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}figcaption{font-size:14px}
code{background:#f4f4f4;padding:0 3px}"""


def claims_table(summary: dict) -> list[dict]:
    return [c.evaluate(summary) for c in CLAIMS]


def write_report(out: str | Path, summary: dict) -> Path:
    """Write ``out/index.html`` for the figures in ``out`` and the run's ``summary``."""
    out = Path(out)
    esc = html.escape
    rows = claims_table(summary)
    n_ok = sum(r["status"] == "reproduced" for r in rows)
    n_bad = sum(r["status"] == "NOT reproduced" for r in rows)
    cls = {"reproduced": "ok", "NOT reproduced": "bad", "not run": "na"}
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             "<title>fmu-drill report</title>", f"<style>{_CSS}</style></head><body>",
             "<h1>fmu-drill: drill-string stick-slip, report of one run</h1>",
             f"<p>Written {esc(_dt.datetime.now().isoformat(timespec='seconds'))} on "
             f"{esc(platform.platform())}, Python {esc(platform.python_version())}. "
             "Model: Richard-Germay-Detournay bit-rock interaction with delay "
             "(Germay, Sepulchre, van de Wouw, Nijmeijer, ENOC 2005). Every number below was "
             "computed in this run; <code>summary.json</code> holds all of them.</p>",
             f'<h2 id="claims">Claims of the paper against this run</h2><p>{n_ok} of '
             f"{len(rows)} reproduced, {n_bad} not reproduced, "
             f"{len(rows) - n_ok - n_bad} not run.</p>",
             '<table id="claims-table"><tr><th>#</th><th>claim</th><th>source</th>'
             "<th>expected</th><th>measured</th><th>status</th></tr>"]
    for i, r in enumerate(rows, 1):
        parts.append(f"<tr><td>{i}</td><td>{esc(r['claim'])}</td><td>{esc(r['source'])}</td>"
                     f"<td>{esc(r['expected'])}</td><td>{esc(r['measured'] or '-')}</td>"
                     f'<td class="{cls[r["status"]]}">{esc(r["status"])}</td></tr>')
    parts.append("</table>")
    failed = {k: v for k, v in summary.get("stages", {}).items() if not v.get("ok")}
    if failed:
        parts.append("<h2>Stages that failed</h2><ul>")
        parts += [f"<li><b>{esc(k)}</b>: {esc(str(v.get('error')))}</li>"
                  for k, v in failed.items()]
        parts.append("</ul>")
    parts.append('<h2 id="speed">Speed in this run</h2><table><tr><th>what</th>'
                 "<th>figure</th></tr>")
    parts += [f"<tr><td>{esc(a)}</td><td>{esc(b)}</td></tr>" for a, b in speed_rows(summary)]
    parts.append("</table>")
    figs = sorted(p.name for p in out.glob("*.png") if p.name != "report_screenshot.png")
    by_section: dict[str, list[tuple[str, str]]] = {}
    for name in figs:
        sec, cap = _caption(name)
        by_section.setdefault(sec, []).append((name, cap))
    parts.append('<h2 id="figures">Figures</h2>')
    for sec in SECTIONS:
        if sec not in by_section:
            continue
        parts.append(f"<h3>{esc(sec)}</h3>")
        for name, cap in by_section[sec]:
            parts.append(f'<figure><img src="{esc(name)}" alt="{esc(cap)}">'
                         f"<figcaption><code>{esc(name)}</code>: {esc(cap)}</figcaption>"
                         "</figure>")
    parts.append("</body></html>")
    path = out / "index.html"
    tmp = out / "index.html.part"
    tmp.write_text("\n".join(parts) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path
