"""Continuation of the axial limit cycle of (27)-(28) with constraint (34) in taubar, lambda
or vbar0: the axial point type (:mod:`.axial_orbit`) handed to the one continuation core
(:mod:`.arclength`), the result a :class:`~.branch.Branch`.

param tau: the branch starts at the Hopf point of the equilibrium (:mod:`.hopf`, from the
characteristic equation) with the eigenvector w2 = c + A sin(omega theta) (small A, tangent
(sin(omega theta), 0, 0)), when the Hopf point lies in [tau-min, tau-max]; when it lies below
tau-min the branch starts from the cycle at tau-min found by shooting (or says why there is
none); above tau-max there is no cycle in the range (refused). param lambda or vbar0: from the
cycle at (tau, lambda, vbar0) found by shooting, in both directions or one.

Then the core follows it (tangent predictor, chord-Newton corrector, step control, a natural
step at a corner of the piecewise-smooth branch), locates folds, multiplier crossings and
the end (the grazing of the T- zone, growth without bound); the threshold taubar* (the
largest delay with a bounded stable cycle) is the fold where the stable branch turns, else
a bisection on simulations started from the last stable cycle, inside the range only.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from fmu_drill.errors import ParameterError, check_int, check_positive, check_range
from fmu_drill.numerics import budget
from fmu_drill.numerics.integrators import AxialIntegrator, IntegrationError
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import METHODS, AxialParams, MethodOptions

from . import arclength as core
from . import shooting as S
from .axial_orbit import AxialOrbit, point_bytes
from .branch import HOPF, RANGE, Branch, Point, Threshold
from .hopf import HopfPoint, equilibrium, hopf_point, rightmost_root
from .problem import AxialProblem

PARAMETERS = ("tau", "lambda", "v0")

__all__ = ["COARSE", "PARAMETERS", "Branch", "HopfPoint", "Settings", "check_budget",
           "continue_branch", "equilibrium", "fig9_from_branch", "hopf_point",
           "rightmost_root", "slope", "summary", "threshold_curve"]


@dataclass
class Settings:
    """Numerical settings of a branch (dimensionless)."""

    m: int = 200  # history samples - 1, fixed along the branch
    h: float = 0.01  # integrator step
    ds: float = 0.05  # first arclength step
    ds_min: float = 1e-4
    ds_max: float = 0.12
    tol: float = 1e-9  # corrector tolerance on max |F|
    max_iter: int = 10  # corrector evaluations per step (9 Newton steps)
    max_points: int = 1000
    amplitude: float = 0.1  # Hopf start amplitude / v0
    threshold_tol: float = 1e-3
    threshold_periods: int = 40  # simulated periods per bisection test
    after_fold: int = 30  # points followed past the last fold before stopping
    w2_stop: float = 0.0  # stop when w2_max exceeds this (0: 3 (lambda + v0))

    def check(self) -> Settings:
        check_int("m", self.m, 16, 5000)
        check_range("h", self.h, 1e-4, 0.1)
        check_positive("ds", self.ds)
        check_positive("ds_min", self.ds_min)
        if not self.ds_min <= self.ds <= self.ds_max:
            raise ParameterError("ds", self.ds, f"in [ds_min, ds_max] = [{self.ds_min:g}, "
                                 f"{self.ds_max:g}]")
        check_range("tol", self.tol, 1e-13, 1e-4)
        check_int("max_iter", self.max_iter, 2, 100)
        check_int("max_points", self.max_points, 2, 100000)
        check_range("amplitude", self.amplitude, 1e-4, 0.9)
        check_range("threshold_tol", self.threshold_tol, 1e-8, 1.0)
        return self

    def step_rules(self) -> core.StepRules:
        return core.StepRules(ds=self.ds, ds_min=self.ds_min, ds_max=self.ds_max,
                              grow=1.3, grow_at=3, shrink=0.7, shrink_at=7, corners=True,
                              neutral=1e-6, after_fold=self.after_fold,
                              max_points=self.max_points)


COARSE = Settings(m=60, h=0.02, ds_max=0.3, tol=1e-8)  # threshold curve, tests: ~1 s a branch


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ParameterError("method", method, "one of " + ", ".join(METHODS))
    return method


def check_param(param: str) -> str:
    if param not in PARAMETERS:
        raise ParameterError("param", param, "one of " + ", ".join(PARAMETERS))
    return param


def check_interval(name: str, lo: float, hi: float) -> tuple[float, float]:
    """A non-empty increasing interval of positive values."""
    lo = check_positive(f"{name}-min", lo)
    hi = check_positive(f"{name}-max", hi)
    if not hi > lo:
        raise ParameterError(f"{name} range", f"[{lo:g}, {hi:g}]",
                             f"a non-empty increasing range ({name}-min < {name}-max)")
    return lo, hi


def check_budget(params: AxialParams, options: MethodOptions, m: int, period: float) -> None:
    """Refuse a branch whose points would not fit the memory budget at the start period
    (the run's record and the variational monodromy: ~ (T/h + layer) (24 m + 128) bytes),
    naming eps (the smoothing's boundary layer), h or m with the limit at the others."""
    limit = budget.memory_limit()
    need = point_bytes(params, options, m, period)
    if need <= limit:
        return
    why = (f"a point of the branch at period {period:.4g} needs about "
           f"{budget.human_bytes(need)}; the limit is {budget.human_bytes(limit)} "
           "(FMU_DRILL_MEMORY_LIMIT)")
    base = replace(options, eps=1.0) if options.method == "smooth" else options
    if options.method == "smooth" and point_bytes(params, base, m, period) <= limit:
        lo, hi = 1.0, options.eps  # the largest eps that fits
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if point_bytes(params, replace(options, eps=mid), m,
                                              period) <= limit else (lo, mid)
        raise budget.refuse("eps", options.eps, f"<= {lo:.3g} at m = {m}, h = {options.h:g}",
                            why)
    if point_bytes(params, replace(options, h=MethodOptions.h), m, period) <= limit \
            and options.h < MethodOptions.h:
        lo, hi = options.h, MethodOptions.h  # the smallest h that fits
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (lo, mid) if point_bytes(params, replace(options, h=mid), m,
                                              period) <= limit else (mid, hi)
        raise budget.refuse("h", options.h, f">= {hi:.3g} at m = {m}", why)
    m_max = 16
    while m_max < 5000 and point_bytes(params, options, 2 * m_max, period) <= limit:
        m_max *= 2
    lo, hi = m_max, 2 * m_max  # bisection on the largest m that fits
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if point_bytes(params, options, mid, period) <= limit else (lo, mid)
    raise budget.refuse("m", m, f"<= {lo} at h = {options.h:g}", why)


# -- starts ------------------------------------------------------------------------------------
def _hopf_start(pt: AxialOrbit, hopf: HopfPoint, amplitude: float):
    m = pt.m
    th = -hopf.tau + (hopf.tau / m) * np.arange(m + 1)
    phi = np.sin(hopf.omega * th)
    A0 = amplitude * pt.base_params.v0
    X = np.concatenate([hopf.equilibrium_w2 + A0 * phi, [hopf.period, hopf.tau]])
    t = np.concatenate([phi, [0.0, 0.0]])
    t /= math.sqrt(float(t @ (pt.w * t)))
    return X, t


def _shot_start(base: AxialParams, opts: MethodOptions, m: int, p: float, name: str):
    """(X, c) of the cycle at ``base`` found by shooting; ParameterError naming ``name``
    when there is none."""
    start = S.shoot(AxialProblem(base, opts), m=m, svd=False, floquet=False)
    if not start.converged:
        raise ParameterError(name, p, f"a value with a bounded cycle to start from (shooting "
                             f"at {base.tau:g}, {base.lambda_:g}, {base.v0:g} found none: "
                             f"{start.reason})")
    y, _, T, _ = S.guess_from_result(start, base.tau, m)
    return np.concatenate([y, [T, p]]), float(start.diagnostics["anchor_w2_0"])


def hopf_as_point(hopf: HopfPoint, lambda_: float, v0: float, method: str) -> Point:
    return Point(f"axial equilibrium ({method})", "tau", hopf.tau,
                 {"tau": hopf.tau, "lambda": lambda_, "v0": v0}, hopf.period, False, 1.0,
                 "complex pair", [], [],
                 "characteristic equation s^2 + b s + 1 - exp(-s tau) = 0 of the "
                 "equilibrium", "scan in tau, Brent on Re s, Newton in tau", label=HOPF,
                 measures={"omega": hopf.omega, "roots": [[0.0, hopf.omega], [0.0, -hopf.omega]],
                           "dre_dtau": hopf.dre_dtau,
                           "equilibrium_w2": hopf.equilibrium_w2, "damping": hopf.damping,
                           "w2_max": hopf.equilibrium_w2},
                 location={"test": "Re s of the rightmost complex root", "test_value": 0.0})


def _start(lambda_, v0, param, tau, lo, hi, opts, cfg, direction):
    """(point type, first state, Hopf point or None, directions)."""
    w2_stop = cfg.w2_stop if cfg.w2_stop > 0 else 3.0 * (lambda_ + v0)
    if param == "tau":
        hopf = hopf_point(lambda_, v0, opts)
        if hopf.tau > hi:
            raise ParameterError("tau-max", hi, f"above the Hopf point taubar = "
                                 f"{hopf.tau:.6g} (the equilibrium is stable below it: no "
                                 "cycle in the range)")
        check_budget(AxialParams(max(hopf.tau, lo), lambda_, v0), opts, cfg.m,
                     hopf.period + max(0.0, lo - hopf.tau))
        if hopf.tau >= lo:
            pt = AxialOrbit(AxialParams(hopf.tau, lambda_, v0), opts, param, cfg.m,
                            hopf.equilibrium_w2, w2_stop)
            X, t = _hopf_start(pt, hopf, cfg.amplitude)
            return pt, X, t, hopf, (1,), "start: Hopf eigenvector"
        base = AxialParams(lo, lambda_, v0)
        X, c = _shot_start(base, opts, cfg.m, lo, "tau-min")
        pt = AxialOrbit(base, opts, param, cfg.m, c, w2_stop)
        t = np.zeros(cfg.m + 3)
        t[-1] = 1.0
        return pt, X, t, hopf, (1,), "start: shooting at tau-min"
    if tau is None:
        raise ParameterError("tau", None, "given (the delay of the start cycle)")
    base = AxialParams(check_positive("tau", tau), lambda_, v0)
    p0 = {"lambda": lambda_, "v0": v0}[param]
    check_budget(base, opts, cfg.m, base.tau + 2.0 * math.pi)
    X, c = _shot_start(base, opts, cfg.m, p0, "tau")
    pt = AxialOrbit(base, opts, param, cfg.m, c, w2_stop)
    t = np.zeros(cfg.m + 3)
    t[-1] = 1.0
    dirs = (1, -1) if direction == 0 else (int(direction),)
    return pt, X, t, None, dirs, "start: shooting"


def continue_branch(*args, **kw) -> Branch:
    """Continue the axial cycle; see :func:`continue_branch_unlimited` (this wrapper runs it
    with single-threaded BLAS: the matrices are small, and threaded BLAS on a loaded
    machine made each solve 5-50 times slower)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional speed-up
        return continue_branch_unlimited(*args, **kw)
    with threadpool_limits(limits=1, user_api="blas"):
        return continue_branch_unlimited(*args, **kw)


def continue_branch_unlimited(lambda_: float, v0: float, *, param: str = "tau",
                              tau: float | None = None, p_min: float | None = None,
                              p_max: float | None = None, method: str = "filippov",
                              eps: float = 1e3, settings: Settings | None = None,
                              threshold: bool = True, progress: bool = False,
                              direction: int = 1, eta: float = 1e-4, tau_s: float = 1e-3
                              ) -> Branch:
    """Continue the axial cycle in ``param``; see the module docstring.

    param tau: from the Hopf point (or the cycle at p_min when the Hopf point lies below it)
    until p leaves [p_min, p_max] (defaults [1e-3, 30]) or the branch ends; then the
    threshold inside the range. param lambda or v0: from the cycle at (tau, lambda, v0) found
    by shooting, in the direction of increasing (``direction`` 1), decreasing (-1) parameter
    or both (0). ``eta``, ``tau_s``: the switch model's band half-width and relaxation time.
    """
    t_start = time.perf_counter()
    check_param(param)
    check_method(method)
    lambda_ = check_positive("lambda", lambda_)
    v0 = check_positive("v0", v0)
    eps = check_positive("eps", eps)
    cfg = (settings or Settings()).check()
    lo, hi = check_interval(param, 1e-3 if p_min is None else p_min,
                            30.0 if p_max is None else p_max)
    opts = MethodOptions(method=method, h=cfg.h, eps=eps, eta=eta, tau_s=tau_s)
    pt, X, t, hopf, dirs, how = _start(lambda_, v0, param, tau, lo, hi, opts, cfg, direction)
    pt.tol = cfg.tol
    t_hopf = time.perf_counter() - t_start
    try:
        first = core.start(pt, X, None, t, cfg.tol, AxialOrbit.start_rules, how)
    except (core.Failure, np.linalg.LinAlgError) as exc:
        raise RuntimeError(f"the start point did not converge: {exc}") from None
    settings_d = {**asdict(cfg), "eta": eta, "tau_s": tau_s} if method == "switch" \
        else asdict(cfg)
    br = core.continue_curve(pt, first, cfg.step_rules(), cfg.tol, (lo, hi), dirs,
                             progress=progress, settings=settings_d)
    if hopf is not None and how.startswith("start: Hopf"):
        br.special.insert(0, hopf_as_point(hopf, lambda_, v0, method))
    t_branch = time.perf_counter() - t_start - t_hopf
    if threshold and param == "tau":
        br.threshold = locate_threshold(br, opts, cfg, hi)
    br.timings = {"hopf_s": t_hopf, "branch_s": t_branch,
                  "threshold_s": time.perf_counter() - t_start - t_hopf - t_branch,
                  "total_s": time.perf_counter() - t_start, "map_runs": pt.runs,
                  "jacobians": pt.jacobians,
                  "points_per_s": len(br.points) / max(t_branch, 1e-9)}
    return br


# -- threshold ------------------------------------------------------------------------------
def bounded_stable(params: AxialParams, options: MethodOptions, point_orbit, periods: int
                   ) -> bool:
    """A simulation from the (periodically extended) orbit ``(t, w2, T)`` settles on a
    bounded cycle (the amplitude does not grow, the period is measured)."""
    t, w2, T = point_orbit

    def hist(theta):
        return np.interp(np.mod(np.asarray(theta, dtype=float), T), t, w2)

    integ = AxialIntegrator(params, options, hist, None, record_stride=1)
    try:
        integ.advance(periods * (params.tau + 2.1))
    except IntegrationError:
        return False
    if not integ.bounded:
        return False
    ms = measure(integ.trajectory())
    return bool(ms.bounded and np.isfinite(ms.period) and ms.growth_ratio < 1.01)


def locate_threshold(br: Branch, options: MethodOptions, cfg: Settings,
                     p_max: float = 100.0) -> Threshold | None:
    """Largest tau <= p_max with a bounded stable cycle: the fold where the stable branch
    turns, else bisection on simulations between the largest stable point of the branch and
    the first delay where the simulation is not bounded; nan (with the reason) when the
    cycle is bounded and stable up to p_max: the threshold lies outside the range."""
    stable = [k for k, p in enumerate(br.points) if p.stable]
    if not stable:
        return None
    k = max(stable, key=lambda j: br.points[j].value)
    pt = br.points[k]
    orbit = br.orbits[k] if k < len(br.orbits) else None
    if orbit is None:
        return None
    beyond = Threshold(math.nan, (pt.value, math.inf), cfg.threshold_tol,
                       f"not in the range: the cycle is bounded and stable up to tau-max = "
                       f"{p_max:g}, the threshold lies above it")
    if br.ends and br.ends[-1].kind == RANGE and k == len(br.points) - 1:
        return beyond
    # a fold where the stable branch meets the unstable one is the threshold itself (solved
    # for by Newton); the simulations past a saddle-node of cycles linger near its ghost,
    # so their bisection lands slightly above it (reported as a cross-check)
    fold = next((f for f in br.folds if f.location.get("converged")
                 and abs(f.value - pt.value) < 0.1 + 2 * cfg.ds_max), None)
    n = 0

    def ok(tau):
        nonlocal n
        n += 1
        return bounded_stable(AxialParams(tau, pt.params["lambda"], pt.params["v0"]), options,
                              orbit, cfg.threshold_periods)

    lo = pt.value
    step = max(4 * cfg.threshold_tol, 0.02)
    hi = min(lo + step, p_max)
    while ok(hi):
        if hi >= p_max:
            return replace(beyond, simulations=n)
        lo, hi = hi, min(hi + step, p_max)
        step *= 2
    while hi - lo > cfg.threshold_tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    how = (f"bisection on simulations ({cfg.threshold_periods} periods) from the "
           f"cycle at tau = {pt.value:.6g}")
    if fold is not None:
        return Threshold(fold.value, (lo, hi), cfg.threshold_tol,
                         "fold of the branch (stable meets unstable), Newton on t_p = 0; "
                         f"bracket: {how}", n, 0.5 * (lo + hi))
    return Threshold(0.5 * (lo + hi), (lo, hi), cfg.threshold_tol, how, n, 0.5 * (lo + hi))


# -- what a branch says ---------------------------------------------------------------------
def slope(br: Branch, lo: float = 4.0, hi: float = 10.0) -> dict:
    """dT/dtau from consecutive points with tau in [lo, hi] (the paper's slope one), on the
    stable part before the first turn (the unstable return is not Fig 9's branch)."""
    if br.parameter != "tau" or len(br.points) < 2:
        return {"slope_points": 0}
    tau, T = br.values("value"), br.values("period")
    stable = np.array([p.stable for p in br.points])
    first = np.flatnonzero(np.diff(tau) < 0)
    upto = first[0] + 1 if first.size else tau.size
    sel = (tau >= lo) & (tau <= hi) & stable & (np.arange(tau.size) < upto)
    idx = np.flatnonzero(sel)
    idx = idx[:-1][np.diff(idx) == 1] if idx.size > 1 else idx[:0]
    if idx.size == 0:
        return {"slope_points": 0}
    d = (T[idx + 1] - T[idx]) / (tau[idx + 1] - tau[idx])
    return {"slope_lo": lo, "slope_hi": hi, "slope_points": int(idx.size),
            "slope_mean": float(d.mean()), "slope_max_dev": float(np.abs(d - 1).max()),
            "period_minus_tau_mean": float(np.mean((T - tau)[sel]))}


def summary(br: Branch) -> dict:
    """The numbers of an axial branch the CLI and the main job print: Hopf point, threshold,
    folds, the grazing end, the slope of Fig 9."""
    thr = br.threshold
    graze = br.labelled("grazing")
    return {"hopf_tau": br.hopf.value if br.hopf else None,
            "threshold_tau": thr.value if thr and math.isfinite(thr.value) else None,
            "threshold_bracket": list(thr.bracket) if thr else None,
            "threshold_how": thr.how if thr else None,
            "folds": [f.value for f in br.folds],
            "grazing": graze[0].location.get("estimate") if graze else None,
            "corners": list(br.corners), "n_points": len(br.points),
            "end_reason": br.end_reason, **slope(br)}


def threshold_curve(lambdas, v0=1.0, method: str = "filippov", eps: float = 1e3,
                    settings: Settings | None = None, progress: bool = False,
                    budget_s: float | None = None) -> dict:
    """taubar*(lambda): the threshold of the tau branch for each lambda (two-parameter).

    ``v0`` is one value or one per lambda. By the scaling symmetry of (27)-(28) (MODEL.md 3:
    (w1, w2, vbar0, lambda) -> k (w1, w2, vbar0, lambda) maps solutions to solutions) the
    threshold depends on lambda/vbar0 only; ``ratio`` holds it. ``budget_s``: stop starting
    new branches once this wall time is spent (the lambdas not run are in ``skipped``).
    """
    lambdas = [float(x) for x in lambdas]
    v0s = [float(x) for x in v0] if np.ndim(v0) else [float(v0)] * len(lambdas)
    if len(v0s) != len(lambdas):
        raise ParameterError("v0", v0s, f"one value or {len(lambdas)} values (one per lambda)")
    out = {"lambda": [], "v0": [], "ratio": [], "threshold_tau": [], "bracket": [],
           "hopf_tau": [], "folds": [], "n_points": [], "seconds": [], "skipped": [],
           "method": method, "eps": eps}
    t0 = time.perf_counter()
    pairs = list(zip(lambdas, v0s, strict=True))
    it = pairs
    if progress:
        from tqdm import tqdm

        it = tqdm(pairs, desc="threshold curve", leave=False)
    for lam, v in it:
        if budget_s is not None and time.perf_counter() - t0 > budget_s:
            out["skipped"].append([lam, v])
            continue
        t1 = time.perf_counter()
        br = continue_branch(lam, v, method=method, eps=eps, settings=settings,
                             p_max=max(30.0, 3.0 * lam / v))
        thr = br.threshold
        out["lambda"].append(lam)
        out["v0"].append(v)
        out["ratio"].append(lam / v)
        out["threshold_tau"].append(thr.value if thr else math.nan)
        out["bracket"].append(list(thr.bracket) if thr else [math.nan, math.nan])
        out["hopf_tau"].append(br.hopf.value)
        out["folds"].append([f.value for f in br.folds])
        out["n_points"].append(len(br.points))
        out["seconds"].append(time.perf_counter() - t1)
    return out


def fig9_from_branch(br: Branch, path: str) -> dict:
    """The paper's Fig 9 (period against delay, slope one) from a tau branch."""
    from fmu_drill.plotting.continuation import plot_fig9_branch

    sl = slope(br)
    plot_fig9_branch(br.values("value"), br.values("period"),
                     np.array([p.stable for p in br.points]), sl, path,
                     f"Fig 9 from the continuation ({br.orbit}, lambda="
                     f"{br.base['lambda']:g}, v0={br.base['v0']:g}): T against taubar")
    return {"figure": "fig9", **sl}
