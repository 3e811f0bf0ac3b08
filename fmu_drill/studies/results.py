"""Typed results of the main job's stages (:mod:`.pipeline`): small dataclasses with units in
their field comments, read by the report (:mod:`.report`) as attributes, written to
``summary.json`` / ``summary.md`` by :class:`MainJob` and read back by :meth:`MainJob.load`.

Units: the axial and coupled numbers are dimensionless (MODEL.md sections 2-3: time in
tbar, frequencies relative to the torsional natural frequency); the co-simulation and string
numbers are SI (s, Hz, rpm, N m) as named; times of the run itself in seconds of wall clock
(``*_s``). Every field holds plain JSON values; the ``details`` dicts carry every other number
a stage measured (the summary keeps them all).
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import asdict, dataclass, field

from .. import jsonutil


@dataclass
class AxialResult:
    """Stage axial: the decoupled axial equation at the paper's taubar 4.5, lambda 10, vbar0 1,
    t = 0..400, for each friction treatment (filippov, switch, smooth)."""

    period: dict  # treatment -> settled period T (dimensionless time)
    invariant_drift: dict  # treatment -> max |I(t) - I(0)| (I = w1 + int w2)
    steps: dict  # treatment -> integration steps
    wall_time_s: dict  # treatment -> integration time [s]
    details: dict = field(default_factory=dict)  # treatment -> every number of its run


@dataclass
class AnalyzersResult:
    """Stage analyzers: shooting, Floquet, DFM, FDM on the same cycle; Figs 4, 7, 8, 9."""

    shooting_period: float  # T by shooting with (34) (dimensionless)
    trivial_multipliers: int  # multipliers at 1 with (34) (|mu - 1| < 1e-6)
    multiplier_one_error: float  # |mu - 1| of the trivial one
    max_nontrivial_modulus: float  # largest non-trivial |mu|
    trivial_free: int  # multipliers at 1 without (34) (Fig 8)
    fig9_slope_deviation: float  # max |dT/dtau - 1| over the five cycles, tau in [4, 8]
    fig7_period_spread: float  # max - min period of the coexisting cycles of Fig 7
    dfm_relative_error: dict  # omega, amplitude_w2, mean_w2: DFM against the true cycle
    fdm_period: float  # FDM on the smoothed equation (eps 100)
    shooting_time_s: float  # shooting + Floquet, incl. compilation [s]
    details: dict = field(default_factory=dict)


@dataclass
class BounceStudy:
    """The bit-bouncing preset is chaotic (docs/coupled-model.md section 8): its off-bottom
    fraction over the second half of t = 0..t_end, over ``runs`` initial histories whose
    axial amplitude differs by k * perturbation (k = 0..runs-1)."""

    runs: int
    perturbation: float  # relative change of the initial history's axial amplitude per run
    t_end: float  # dimensionless time
    fractions: list  # off-bottom fraction of each run
    stuck: list  # stuck fraction of each run
    regimes: list  # regime label of each run
    mean: float
    std: float  # sample standard deviation
    bouncing_runs: int  # runs with an off-bottom fraction above 0.1
    bouncing_threshold: float = 0.1


@dataclass
class CoupledResult:
    """Stage coupled: every preset of the full model (dimensionless: frequencies relative to
    the torsional natural frequency), the anti-resonance and stick-slip signatures, and the
    bit-bouncing statistics over perturbed histories."""

    presets: dict  # preset -> its metrics (numerics.metrics.CoupledMetrics) + steps, wall time
    anti_resonance_freq_ratio: float  # freq_axial / freq_torsional (1: one common frequency)
    anti_resonance_freq: float  # freq_torsional / torsional natural frequency
    anti_resonance_period_axial: float
    stick_slip_freq_torsional: float
    stick_slip_lunge_ratio: float  # axial lunges' frequency / torsional frequency
    bouncing: BounceStudy


@dataclass
class RegimesResult:
    """Stage regimes: an 8 x 8 regime map omega0 x v0 of the coupled model (local pool)."""

    points: int
    failed: int
    wall_time_s: float
    workers: int
    counts: dict  # regime -> number of points
    mean_omega0: dict  # regime -> mean omega0 of its points


@dataclass
class FmuResult:
    """Stage fmu: the three FMUs built and validated, the two-FMU system per controller on
    the field preset (20 s at a 1 ms step)."""

    fmus: list  # paths
    validation: dict  # FMU file name -> "No problems found" or the problems
    ssi: dict  # controller -> stick-slip severity index SSI of the bit speed
    real_time_factor: dict  # controller -> simulated time / wall time
    cosim: dict = field(default_factory=dict)  # controller -> every number of its run


@dataclass
class StringResult:
    """Stage string: the three-FMU system (TopDrive, DrillString, DrillBit) on well-3km, each
    controller's reflection at the top against frequency, the controller comparison."""

    preset: str
    reflection_max_difference: dict  # controller -> max | |R| measured - |R| analytic |
    reflection_at_tuning: dict  # controller -> measured |R| at 0.2 Hz (SoftSpeed's tuning)
    ssi_60rpm: dict  # controller -> SSI at a 60 rpm set-point (60 s runs)
    three_fmu_real_time_factor: float
    reflection: dict = field(default_factory=dict)  # controller -> f_hz, measured, analytic
    comparison: dict = field(default_factory=dict)  # controller -> rows per rpm
    three_fmu: dict = field(default_factory=dict)  # every number of the three-FMU run
    ssp: str = ""


@dataclass
class CoupledBranchResult:
    """The anti-resonance cycle of the coupled model continued in omega0 by Newton
    shooting (dimensionless omega0)."""

    loses_stability: float | None  # omega0 where a multiplier leaves the unit circle
    stability_loss_kind: str | None
    stability_loss_multipliers: list  # the crossing pair [re, im]
    starts_to_stick: float | None
    lower_end: float | None  # omega0 where the sliding entry reaches F = lambda
    lower_end_entry_F: float | None
    end_reason: str
    n_points: int
    n_unstable: int
    max_residual: float  # largest Newton residual of the points
    max_multiplier_range: list  # [min, max] of the largest non-trivial |mu|
    min_bit_speed_min: float  # smallest omega0 + phi' over the branch
    wall_s: float
    cpu_s: float


@dataclass
class ContinuationResult:
    """Stage continuation: the Filippov axial branch (lambda 10, vbar0 1, m = 100) from its
    Hopf point to the threshold, the threshold curve, and the coupled branch."""

    hopf_tau: float  # taubar of the Hopf point
    hopf_omega: float  # frequency there
    hopf_period: float
    dre_dtau: float  # d Re(s)/d tau at the crossing
    threshold_tau: float | None  # largest taubar with a bounded stable cycle
    threshold_bracket: list
    threshold_how: str
    grazing_tau: float | None  # where the cycle grazes w1 = -lambda (the branch's end)
    folds: list
    corners: list
    n_points: int
    stable_points: int
    max_multiplier_stable: float | None  # largest non-trivial |mu| of the stable points
    slope: float | None  # mean dT/dtau on [4, 10]
    slope_max_dev: float | None
    slope_points: int
    period_minus_tau: float | None
    end_reason: str
    branch_wall_s: float
    branch_cpu_s: float
    map_runs: int
    threshold_curve: dict
    coupled: CoupledBranchResult


@dataclass
class LawComparisonResult:
    """Stage laws: the RGD bit (field preset) against the velocity-weakening bit on the same
    BHA over surface speeds (studies/law_comparison.py; rpm, s, 1/s, N m as named; the
    per-law columns rgd, vw: regime, stick_fraction, period_ratio = torsional period / (2 pi
    sqrt(I/C)), peak_ratio = peak bit speed / Omega0, torque_max [N m], steps)."""

    preset: str
    speeds_rpm: list
    t_star_s: float  # sqrt(I/C) [s]
    torsional_period_s: float  # 2 pi sqrt(I/C) [s]
    mu_s: float  # the VW coefficients of the rule (docs/laws.md)
    mu_c: float
    omega_s: float  # [rad/s]
    T0_rgd: float  # the RGD bit's steady torque [N m] (rate-independent)
    T_static: float  # the RGD bit's largest torque at the lowest speed [N m] (= W0 R mu_s)
    rgd: dict  # column -> one value per speed
    vw: dict
    rgd_axial_growth: list  # Re s of the RGD delay's axial mode per speed [1/s]
    rgd_torsional_growth: list  # Re s of the RGD torsional mode per speed [1/s]
    rgd_loses_stability_rpm: float | None  # the axial mode is unstable below it
    rgd_growth_check: dict  # rpm -> closed (roots), measured (simulation) axial rate [1/s]
    vw_growth_closed: list  # Re s of the VW steady rotation per speed, closed form [1/s]
    vw_growth_check: dict  # rpm -> closed, measured (simulation) [1/s]
    vw_growth_max_rel_error: float  # max |measured / closed - 1|
    rgd_growth_max_rel_error: float | None = None  # the same for rgd_growth_check
    wall_s: float = 0.0

    def headline(self) -> str:
        """One line for summary.md and the report."""
        rgd_stuck = [r for r, f in zip(self.speeds_rpm, self.rgd["stick_fraction"],
                                       strict=True) if f > 0]
        band = (f"{min(rgd_stuck):g}-{max(rgd_stuck):g} rpm (stuck at most "
                f"{max(self.rgd['stick_fraction']):.1%})" if rgd_stuck else "no speed")
        vw_f, vw_T = self.vw["stick_fraction"], self.vw["period_ratio"]
        lo, hi = self.speeds_rpm[0], self.speeds_rpm[-1]
        loss = (f"below {self.rgd_loses_stability_rpm:.2f} rpm (the delay's axial mode)"
                if self.rgd_loses_stability_rpm is not None else "nowhere in the range")
        return (f"On the {self.preset} BHA over {lo:g}-{hi:g} rpm the velocity-weakening bit "
                f"(mu_s {self.mu_s:.4f}, mu_c {self.mu_c:.4f}, omega_s {self.omega_s:g} rad/s) "
                f"sticks at every speed ({vw_f[0]:.1%} at {lo:g} rpm to {vw_f[-1]:.1%} at "
                f"{hi:g} rpm, period {vw_T[0]:.3f} to {vw_T[-1]:.4f} x 2 pi sqrt(I/C)); the RGD "
                f"bit sticks at {band}, its period within "
                f"{max(abs(v - 1) for v in self.rgd['period_ratio']):.1%} of 2 pi sqrt(I/C). "
                f"Steady rotation: RGD unstable {loss}, VW unstable at every speed (Re s "
                f"{self.vw_growth_closed[0]:.3g} to {self.vw_growth_closed[-1]:.2g} 1/s; closed "
                f"form against simulation {self.vw_growth_max_rel_error:.1e} relative).")


@dataclass
class WellStudyResult:
    """Stage well: drilling studies on the J well (studies/well_study.py; N m, N, rpm, m/s,
    s as named): off bottom (steady rotation against the soft-string torque, start-ups from
    rest at 5 rpm with and without static friction above dynamic), the controller comparison
    on bottom with and without the wall friction, a regime map over friction x rpm."""

    preset: str
    off_bottom: dict
    controllers: dict  # controller -> rows (rpm, ssi, stick_fraction, rop, mse, period)
    controllers_frictionless: dict
    regime_map: dict  # mu_dynamic, rpm, ssi [mu][rpm], stick_fraction [mu][rpm]
    # the pick-up-and-tag procedure (well_study.pick_up_and_tag): lift, held_off_bottom,
    # tag_offset, tag_time, revolution_cut, min_wob, min_force_bottom (m, 1, m, s, m, N, N)
    procedure: dict = dataclasses.field(default_factory=dict)

    def headline(self) -> str:
        """One line for summary.md and the report."""
        o = self.off_bottom
        a, b = o["start_up"]["mu_s > mu_d"], o["start_up"]["mu_s = mu_d"]
        ssi = lambda t: next(r["ssi"] for r in t["stiff"] if r["rpm"] == 40.0)  # noqa: E731
        return (f"{self.preset} off bottom: steady 60 rpm surface torque "
                f"{o['steady_torque']:.0f} N m against the soft string's "
                f"{o['soft_string_torque']:.0f} + drag {o['viscous_drag']:.0f} N m "
                f"({o['steady_rel_error']:.1e}); from rest at 5 rpm (stiff PI) the bit sticks "
                f"{a['stick_fraction']:.1%} of the time with friction "
                f"{a['friction_static']:g}/{a['friction_dynamic']:g} (period "
                f"{a['stick_slip_period'] or 0:.2f} s, surface-torque swing "
                f"{a['torque_swing']:.0f} N m against the lumped estimate "
                f"{o['lumped_swing_estimate']:.0f} N m) and {b['stick_fraction']:.1%} with "
                f"{b['friction_static']:g}/{b['friction_dynamic']:g}. On bottom at 40 rpm the "
                f"wall friction lowers the SSI from {ssi(self.controllers_frictionless):.2f} "
                f"to {ssi(self.controllers):.2f} (stiff PI).")


@dataclass
class StabilityResult:
    """Stage stability (studies/stability_study.py; 1/s, Hz, s as named): the certified root
    set of steady drilling on well-3km, the loops' margins, the time-domain check, the lumped
    special case and an 8 x 8 stability map beside the simulated regimes."""

    preset: str
    rightmost: dict
    unstable_count: int | None
    certified: bool
    reason: str | None
    roots: list
    margins: dict
    time_check: dict
    lumped_max_difference: float
    lumped_certified: bool
    map: dict
    seconds: float

    def headline(self) -> str:
        """One line for summary.md and the report."""
        r, c = self.rightmost, self.time_check
        return (f"Steady drilling of {self.preset} (SoftSpeed, 60 rpm) is linearly unstable: "
                f"{self.unstable_count} roots with Re s > 0 below 20 Hz "
                f"({'certified' if self.certified else 'NOT certified: ' + str(self.reason)}), "
                f"the rightmost {r['re']:.4f} 1/s at {r['freq_hz']:.4f} Hz; a perturbed "
                f"simulation grows at {c['fitted']['re']:.4f} 1/s, {c['fitted']['freq_hz']:.4f}"
                f" Hz ({c['re_error']:.2%}, {c['freq_error']:.2%} from the root of the string "
                f"as discretised). Gain margins: axial "
                f"{self.margins['axial']['gain_margin']:.3g}, torsional "
                f"{self.margins['torsional']['gain_margin']:.3g}.")


RESULTS = {"axial": AxialResult, "analyzers": AnalyzersResult, "coupled": CoupledResult,
           "regimes": RegimesResult, "fmu": FmuResult, "string": StringResult,
           "continuation": ContinuationResult, "laws": LawComparisonResult,
           "well": WellStudyResult, "stability": StabilityResult}


def from_dict(cls, d: dict):
    """A result dataclass from its asdict() form (nested result dataclasses rebuilt)."""
    hints = typing.get_type_hints(cls)
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name not in d:
            continue
        v, t = d[f.name], hints[f.name]
        if dataclasses.is_dataclass(t) and isinstance(v, dict):
            v = from_dict(t, v)
        kw[f.name] = v
    return cls(**kw)


@dataclass
class StageRecord:
    """How one stage ran: ok, its wall time [s], its error (type: text) if it failed."""

    name: str
    ok: bool
    seconds: float
    error: str = ""
    traceback: str = ""


@dataclass
class MainJob:
    """Every stage's record and typed result (None: not run, or failed)."""

    out: str
    records: dict = field(default_factory=dict)  # name -> StageRecord
    results: dict = field(default_factory=dict)  # name -> result dataclass
    figures: list = field(default_factory=list)

    def __getattr__(self, name):  # job.continuation, job.axial, ... (None when not run)
        if name in RESULTS:
            return self.__dict__.get("results", {}).get(name)
        raise AttributeError(name)

    def failed(self) -> list:
        return [n for n, r in self.records.items() if not r.ok]

    def summary(self) -> dict:
        """summary.json: per stage ok, seconds, the result (every number) or the error."""
        stages = {}
        for name, rec in self.records.items():
            st = {"ok": rec.ok, "seconds": rec.seconds}
            if rec.ok:
                st["result"] = asdict(self.results[name])
            else:
                st.update(error=rec.error, traceback=rec.traceback)
            stages[name] = st
        return {"output_folder": self.out, "stages": stages, "figures": self.figures}

    def to_json(self) -> str:
        return jsonutil.dumps(self.summary(), indent=2)

    def markdown(self) -> str:
        lines = ["# fmu-drill run: summary", ""]
        for name, st in self.summary()["stages"].items():
            lines.append(f"## {name} ({'ok' if st['ok'] else 'FAILED'}, {st['seconds']:.1f} s)")
            lines.append("")
            if not st["ok"]:
                lines += ["```", st["error"], "```", ""]
                continue
            head = getattr(self.results[name], "headline", None)
            if head is not None:
                lines += [head(), ""]
            lines += ["```json", json.dumps(jsonutil.json_clean(st["result"]), indent=1)[:6000],
                      "```", ""]
        lines.append("Figures: " + ", ".join(self.figures))
        return "\n".join(lines) + "\n"

    @classmethod
    def load(cls, summary: dict) -> MainJob:
        """The job back from its summary.json (typed results rebuilt)."""
        job = cls(summary.get("output_folder", ""), figures=list(summary.get("figures", [])))
        for name, st in summary.get("stages", {}).items():
            job.records[name] = StageRecord(name, bool(st["ok"]), float(st["seconds"]),
                                            st.get("error", ""), st.get("traceback", ""))
            if st["ok"] and name in RESULTS:
                job.results[name] = from_dict(RESULTS[name], st["result"])
        return job
