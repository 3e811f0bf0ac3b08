"""Pseudo-arclength continuation of the axial limit cycle of (27)-(28) with constraint (34).

The branch is a curve of zeros of the shooting system of :mod:`.shooting` with the
parameter p (taubar, lambda or vbar0) as one more unknown,

    F(y, T, p) = [x_T - x0 ; y[-1] - c] = 0,         X = (y_0..y_m, T, p),

y the sampled history (33) on m + 1 nodes (m fixed along the branch, hs = tau/m), T the period
and c the anchor level (the equilibrium's w2, crossed upwards, fixed along the branch). One
step: tangent predictor X + ds t, then a chord-Newton corrector on F = 0 plus the arclength
condition <t, X - X_pred>_W = 0 (W weights the history samples by 1/(m + 1), so the norm
is that of the history function, T and p by 1). The corrector matrix is the augmented
Jacobian [F_y F_T F_p; (W t)^T] of the previous point (refreshed once when the chord
stalls); F_y, F_T come from the variational equation (``shooting.newton_matrix``), F_p by
central differences of the residual. At every converged point the Jacobian is recomputed,
giving the new tangent (the null vector of [F_X F_p], oriented along the old one) and the
Floquet multipliers (the same monodromy). Step control: shrink by 1/2 on a failed corrector
(down to ds_min: the branch ends there), grow by 1.3 after an easy one.

Start (param tau): the Hopf point of the equilibrium (w1, w2) = (-g(c), c), with
tau c = g(c) (I = 0), located numerically as the zero crossing of the real part of the
rightmost non-zero root of s^2 + b s + 1 - exp(-s tau) = 0 (b = -g'(c): 0 for Filippov and
the switch model, small for the smoothing), and the eigenvector w2 = c + A sin(omega theta)
with a small amplitude A, tangent (sin(omega theta), 0, 0).

Folds: where the tangent's p component changes sign, the fold is solved for: a secant
(Newton with a difference quotient) iteration on the scalar fold condition t_p(s) = 0 along
the branch, each iterate a point of the augmented system converged at arclength s from the
last point before the turn; the smallest singular value of F_X there is reported (0 at a
fold). Threshold: the largest p with a bounded stable cycle, by bisection on simulations
started from the nearest branch cycle, to ``threshold_tol``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from fmu_drill.errors import ParameterError, check_int, check_positive, check_range
from fmu_drill.numerics import axial_model as K
from fmu_drill.numerics.integrators import AxialIntegrator, IntegrationError
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import (
    METHODS,
    AxialParams,
    MethodOptions,
    characteristic,
    friction_slope,
    param_vector,
)

from . import shooting as S
from . import variational as V
from .problem import AxialProblem

PARAMETERS = ("tau", "lambda", "v0")
FREEZE_BREAKS = S.FREEZE_BREAKS
# corrector: the run's moved events are kept for the next iterate (no second run) while they
# moved by less than LAG_SHIFT times the residual and the residual is above the tolerance
LAG_SHIFT = 100.0


def jsonable(o):
    """Plain JSON types (numpy scalars and arrays converted, non-finite floats to None)."""
    if isinstance(o, dict):
        return {k: jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    return o


# -- results --------------------------------------------------------------------------------
@dataclass
class HopfPoint:
    """Crossing of the imaginary axis by the rightmost non-zero characteristic root."""

    tau: float
    omega: float
    period: float
    dre_dtau: float  # d Re(s)/d tau at the crossing
    equilibrium_w2: float  # c: the equilibrium's w2 (0 unless smoothed)
    damping: float  # b = -g'(c) in s^2 + b s + 1 - exp(-s tau)


@dataclass
class BranchPoint:
    tau: float
    lambda_: float
    v0: float
    period: float
    stable: bool
    max_multiplier: float  # largest non-trivial |mu|
    trivial_error: float  # |mu - 1| of the multiplier nearest 1
    w2_min: float
    w2_max: float
    w1_min: float
    w1_max: float
    tangent_p: float  # parameter component of the unit tangent (sign change: fold)
    step: float  # arclength step that reached the point
    iterations: int
    residual: float
    multipliers: list = field(default_factory=list)  # largest few, [re, im]

    def param(self, name: str) -> float:
        return {"tau": self.tau, "lambda": self.lambda_, "v0": self.v0}[name]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lambda"] = d.pop("lambda_")
        return d


@dataclass
class Fold:
    value: float  # the parameter at the fold
    period: float
    w2_max: float
    tangent_p: float  # |t_p| at the solution (0 at a fold)
    sigma_min: float  # smallest singular value of F_X (y, T) there, relative to the largest
    iterations: int
    converged: bool


@dataclass
class Threshold:
    value: float  # largest parameter with a bounded stable cycle (midpoint of the bracket)
    bracket: tuple  # (bounded stable, not)
    tol: float
    how: str
    simulations: int = 0
    simulation_value: float = math.nan  # midpoint of the simulation bracket


@dataclass
class Branch:
    """One continuation run; ``to_dict``/``to_json`` serialise it, ``plot`` draws it."""

    param: str
    method: str
    eps: float
    base: dict  # the fixed parameters (tau, lambda, v0)
    points: list
    hopf: HopfPoint | None = None
    folds: list = field(default_factory=list)
    threshold: Threshold | None = None
    end_reason: str = ""
    settings: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    corners: list = field(default_factory=list)  # p where a natural step passed a corner
    orbits: list = field(default_factory=list, repr=False)  # (t, w2, T) per point, not saved

    def values(self, key: str) -> np.ndarray:
        return np.array([getattr(p, key) if key != "lambda" else p.lambda_
                         for p in self.points], dtype=float)

    def slope(self, lo: float = 4.0, hi: float = 10.0) -> dict:
        """dT/dtau from consecutive points with tau in [lo, hi] (the paper's slope one)."""
        if self.param != "tau" or len(self.points) < 2:
            return {"slope_points": 0}
        tau, T = self.values("tau"), self.values("period")
        # the stable part before the first turn (the unstable return is not Fig 9's branch)
        stable = np.array([p.stable for p in self.points])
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

    def to_dict(self) -> dict:
        d = {"param": self.param, "method": self.method, "eps": self.eps, "base": self.base,
             "hopf_tau": self.hopf.tau if self.hopf else None,
             "hopf": asdict(self.hopf) if self.hopf else None,
             "threshold_tau": (self.threshold.value if self.threshold and self.param == "tau"
                               else None),
             "threshold": asdict(self.threshold) if self.threshold else None,
             "folds": [f.value for f in self.folds],
             "fold_details": [asdict(f) for f in self.folds],
             "corners": self.corners,
             "n_points": len(self.points), "end_reason": self.end_reason,
             "settings": self.settings, "timings": self.timings, **self.slope(),
             "branch": [p.to_dict() for p in self.points]}
        return d

    def to_json(self) -> str:
        return json.dumps(jsonable(self.to_dict()), allow_nan=False)

    def plot(self, path) -> None:
        from fmu_drill.plotting.continuation import plot_branch

        plot_branch(self.plot_data(), path)

    def plot_data(self) -> dict:
        """Plain arrays for :mod:`fmu_drill.plotting.continuation`."""
        key = "lambda_" if self.param == "lambda" else self.param
        return {"param": self.param, "p": self.values(key), "period": self.values("period"),
                "w2_max": self.values("w2_max"), "max_multiplier": self.values("max_multiplier"),
                "stable": np.array([p.stable for p in self.points], dtype=bool),
                "folds": [(f.value, f.period, f.w2_max) for f in self.folds],
                "hopf": (self.hopf.tau, self.hopf.period) if self.hopf else None,
                "threshold": self.threshold.value if self.threshold else None,
                "title": f"{self.method}{'' if self.method != 'smooth' else f' eps={self.eps:g}'}"
                         f", {', '.join(f'{k}={v:g}' for k, v in self.base.items() if k != key)}"}


@dataclass
class Settings:
    """Numerical settings of a branch (dimensionless)."""

    m: int = 200  # history samples - 1, fixed along the branch
    h: float = 0.01  # integrator step
    ds: float = 0.05  # first arclength step
    ds_min: float = 1e-4
    ds_max: float = 0.12
    tol: float = 1e-9  # corrector tolerance on max |F|
    max_iter: int = 10  # chord iterations per step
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


# -- the equilibrium and its Hopf point -----------------------------------------------------
def equilibrium(tau: float, lambda_: float, v0: float, options: MethodOptions):
    """(c, b): the equilibrium's w2 with I = 0 (tau c = g(c)) and b = -g'(c)."""
    if options.method != "smooth":
        return 0.0, 0.0
    P = param_vector(AxialParams(tau, lambda_, v0), options)
    c = brentq(lambda x: tau * x - K.friction(K.SMOOTH, x, P), -v0, lambda_ / tau + 1.0,
               xtol=1e-15)
    b = -float(friction_slope(K.SMOOTH, c, AxialParams(tau, lambda_, v0), options))
    return float(c), b


def _root(tau: float, b: float, s: complex) -> complex | None:
    for _ in range(60):
        e = np.exp(-s * tau)
        step = (characteristic(s, tau) + b * s) / (2.0 * s + b + tau * e)
        s -= step
        if abs(step) < 1e-14 * max(1.0, abs(s)):
            return complex(s)
        if not np.isfinite(s) or abs(s) > 1e3:
            return None
    return None


def rightmost_root(tau: float, b: float = 0.0) -> complex:
    """Rightmost root with Im > 0 of s^2 + b s + 1 - exp(-s tau) (s = 0 excluded), Newton
    from a grid of starts."""
    best = None
    for x in (-1.0, -0.3, 0.0, 0.3, 1.0):
        for y in (0.3, 0.8, 1.3, 2.0, 3.0, 5.0):
            s = _root(tau, b, complex(x, y))
            if s is None or abs(s) < 1e-6 or s.imag <= 1e-9:
                continue
            if best is None or s.real > best.real:
                best = s
    if best is None:
        raise ArithmeticError(f"no complex characteristic root found at tau = {tau:g}")
    return best


def hopf_point(lambda_: float, v0: float, options: MethodOptions, tau_max: float = 50.0,
               dtau: float = 0.1) -> HopfPoint:
    """First tau where the rightmost complex root crosses Re s = 0 (scan, then Brent on the
    real part of the root followed by Newton)."""
    def b_of(tau):
        return equilibrium(tau, lambda_, v0, options)[1]

    # small delays: the complex roots are far in the left half plane (s ~ -tau is the
    # rightmost); scan from the first delay where the grid of Newton starts finds one
    tau0, s0 = 0.0, None
    while s0 is None or s0.real >= 0:
        tau0 += dtau
        if tau0 > tau_max:
            raise ArithmeticError(f"no stable start below tau = {tau_max:g}")
        try:
            s0 = rightmost_root(tau0, b_of(tau0))
        except ArithmeticError:
            s0 = None
        if s0 is not None and s0.real >= 0:
            raise ArithmeticError("the equilibrium is unstable already at the smallest delay")
    while True:
        tau1 = tau0 + dtau
        if tau1 > tau_max:
            raise ArithmeticError(f"no Hopf point below tau = {tau_max:g}")
        s1 = rightmost_root(tau1, b_of(tau1))
        if s1.real >= 0:
            break
        tau0, s0 = tau1, s1
    memo = {"s": s0}

    def re(tau):
        s = _root(tau, b_of(tau), memo["s"])
        if s is None:
            s = rightmost_root(tau, b_of(tau))
        memo["s"] = s
        return s.real

    tau_c = brentq(re, tau0, tau1, xtol=1e-14, rtol=1e-15)
    b = b_of(tau_c)
    s = _root(tau_c, b, memo["s"])
    e = np.exp(-s * tau_c)
    ds_dtau = -(s * e) / (2.0 * s + b + tau_c * e)
    c, b = equilibrium(tau_c, lambda_, v0, options)
    return HopfPoint(float(tau_c), float(s.imag), float(2 * math.pi / s.imag),
                     float(ds_dtau.real), c, b)


# -- the augmented shooting system ----------------------------------------------------------
class _System:
    def __init__(self, base: AxialParams, options: MethodOptions, param: str, m: int, c: float):
        self.base, self.options, self.param, self.m, self.c = base, options, param, m, c
        self.w = np.ones(m + 3)
        self.w[: m + 1] = 1.0 / (m + 1)
        self.runs = 0
        self.jacobians = 0

    def params(self, p: float) -> AxialParams:
        b = self.base
        if self.param == "tau":
            return AxialParams(p, b.lambda_, b.v0)
        if self.param == "lambda":
            return AxialParams(b.tau, p, b.v0)
        return AxialParams(b.tau, b.lambda_, p)

    def problem(self, p: float) -> AxialProblem:
        return AxialProblem(self.params(p), self.options, True)

    def split(self, X):
        return X[: self.m + 1], float(X[self.m + 1]), float(X[self.m + 2])

    def evaluate(self, X, breaks=None, refresh=True, exact_below: float = 0.0):
        """(residual, trajectory, breaks) at X; raises RuntimeError on an unbounded run.

        ``refresh``: the history is re-split at the run's own events when they moved (a
        second run); "lagged": the run's events are returned for the next call instead
        (the corrector converges only once they stop moving). ``exact_below`` > 0 (the
        corrector): while the residual is above it and the events moved by less than
        LAG_SHIFT times the residual, the moved events are returned for the next iterate
        instead of a second run (far from convergence the residual dominates the small
        change of the split); below it the run is made consistent as with True."""
        y, T, p = self.split(X)
        if not (p > 0 and np.isfinite(p)):
            raise RuntimeError(f"parameter left (0, inf): {p:g}")
        prob = self.problem(p)
        if not T > prob.params.tau:
            raise RuntimeError(f"period {T:g} below the delay")
        if not T < 5.0 * (prob.params.tau + 2.0 * math.pi):  # a diverged iterate: no long run
            raise RuntimeError(f"period {T:g} far above the delay {prob.params.tau:g}")
        tr, b = S.period_map(prob, y, T, breaks=breaks)
        self.runs += 2 if breaks is None else 1
        moved = False
        if refresh and breaks is not None:
            nb = S.orbit_breaks(tr, T, prob.params.tau)
            moved = nb.size != b.size or bool(np.any(np.abs(nb - b) > 1e-13))
            if moved and exact_below > 0 and nb.size == b.size:
                r = S.residual(prob, tr, y, T, self.c)
                norm = float(np.abs(r).max())
                if norm > exact_below and float(np.abs(nb - b).max()) < LAG_SHIFT * norm:
                    return r, tr, nb
            if moved and refresh == "lagged":
                r = S.residual(prob, tr, y, T, self.c)
                r[-1] = max(abs(r[-1]), 10.0 * FREEZE_BREAKS)  # not converged yet
                return r, tr, nb
            if moved:
                tr, b = S.period_map(prob, y, T, breaks=nb)
                self.runs += 1
        return S.residual(prob, tr, y, T, self.c), tr, b

    def jacobian(self, X, tr, breaks):
        """[F_(y,T) F_p] ((m+2) x (m+3)) and the monodromy dict.

        F_p by a forward difference against the residual of the run ``tr`` (made with the
        same ``breaks``, so the two residuals are of one smooth map): one run. Its O(d)
        error does not move a fold (t_p = 0 exactly where F_(y,T) is singular, whatever
        F_p) and only tilts the predictor tangent by ~1e-6."""
        y, T, p = self.split(X)
        prob = self.problem(p)
        J, mono = S.newton_matrix(prob, tr, y, T, breaks)
        r0 = S.residual(prob, tr, y, T, self.c)
        d = 1e-6 * max(1.0, abs(p))
        q = p + d
        bq = breaks * (q / p) if self.param == "tau" else breaks
        Xq = X.copy()
        Xq[-1] = q
        r, _, _ = self.evaluate(Xq, bq, refresh=False)
        self.jacobians += 1
        return np.hstack([J, ((r - r0) / d)[:, None]]), mono

    def tangent(self, A, t_prev):
        Z = np.vstack([A, (self.w * t_prev)[None, :]])
        rhs = np.zeros(A.shape[0] + 1)
        rhs[-1] = 1.0
        t = np.linalg.solve(Z, rhs)
        return t / math.sqrt(float(t @ (self.w * t)))


@dataclass
class _State:
    X: np.ndarray
    t: np.ndarray  # unit tangent
    A: np.ndarray  # augmented Jacobian at X
    tr: object
    breaks: np.ndarray
    point: BranchPoint


def _point(sysm: _System, X, tr, mono, t, ds, it, res) -> BranchPoint:
    y, T, p = sysm.split(X)
    pr = sysm.params(p)
    mu = np.linalg.eigvals(V.constrained(mono["M2"], mono["q"]))
    mu = mu[np.argsort(-np.abs(mu))]
    k = int(np.argmin(np.abs(mu - 1.0)))
    rest = np.delete(mu, k)
    mx = float(np.abs(rest).max()) if rest.size else 0.0
    sel = tr.t <= T + 1e-12 * (1 + T)
    w1, w2 = tr.y[sel, 0], tr.y[sel, 1]
    return BranchPoint(pr.tau, pr.lambda_, pr.v0, T, bool(mx < 1.0 - 1e-9), mx,
                       float(abs(mu[k] - 1.0)), float(w2.min()), float(w2.max()),
                       float(w1.min()), float(w1.max()), float(t[-1]), float(ds), int(it),
                       float(res), [[float(z.real), float(z.imag)] for z in mu[:4]])


def _correct(sysm: _System, X_pred, t, A, breaks, tol, max_iter):
    """Chord Newton on [F; <W t, X - X_pred>] = 0; returns (X, r, tr, breaks, its) or None.

    One run per iterate: the history split (event times) lags one iterate behind until the
    residual is below tol, then the run is made consistent with its own events (a converged
    point is always a consistent run)."""
    wt = sysm.w * t
    lu = sla.lu_factor(np.vstack([A, wt[None, :]]))
    X = X_pred.copy()
    refreshed = False
    prev = math.inf
    for it in range(1, max_iter + 1):
        try:
            r, tr, breaks = sysm.evaluate(X, breaks, refresh=True, exact_below=tol)
        except (RuntimeError, IntegrationError, ValueError):
            return None
        norm = float(np.abs(r).max())
        if not np.isfinite(norm):
            return None
        if norm < tol:
            return X, norm, tr, breaks, it
        if norm > 0.5 * prev:  # the chord stalls: one fresh Jacobian here, then give up
            if refreshed:
                return None
            try:
                A, _ = sysm.jacobian(X, tr, breaks)
            except (RuntimeError, IntegrationError, ValueError):
                return None
            lu = sla.lu_factor(np.vstack([A, wt[None, :]]))
            refreshed = True
        prev = norm
        n = float(wt @ (X - X_pred))
        X = X - sla.lu_solve(lu, np.concatenate([r, [n]]))
    return None


def _converged_state(sysm, X, tr, breaks, t_prev, ds, it, res) -> _State:
    A, mono = sysm.jacobian(X, tr, breaks)
    t = sysm.tangent(A, t_prev)
    return _State(X, t, A, tr, breaks, _point(sysm, X, tr, mono, t, ds, it, res))


def _step(sysm, st: _State, ds, cfg: Settings) -> _State | None:
    out = _correct(sysm, st.X + ds * st.t, st.t, st.A, st.breaks, cfg.tol, cfg.max_iter)
    if out is None:
        return None
    X, res, tr, breaks, it = out
    try:
        return _converged_state(sysm, X, tr, breaks, st.t, ds, it, res)
    except (RuntimeError, IntegrationError, ValueError, np.linalg.LinAlgError):
        return None


def _natural_step(sysm, st: _State, dp: float, cfg: Settings) -> _State | None:
    """Corner recovery: p fixed at p + dp, full Newton from the last point; the new tangent
    is oriented along the secant. Used where the branch is not smooth (a Filippov cycle that
    starts to touch Sigma: the linear centre ends in a corner)."""
    X = st.X.copy()
    X[-1] += dp
    e = np.zeros(X.size)
    e[-1] = 1.0
    breaks = st.breaks * (X[-1] / st.X[-1]) if sysm.param == "tau" else st.breaks
    prev = math.inf
    try:
        for it in range(1, 2 * cfg.max_iter):
            r, tr, breaks = sysm.evaluate(X, breaks, refresh=True)
            norm = float(np.abs(r).max())
            if norm < cfg.tol:
                sec = X - st.X
                sec /= math.sqrt(float(sec @ (sysm.w * sec)))
                return _converged_state(sysm, X, tr, breaks, sec, abs(dp), it, norm)
            if not norm < prev or not np.isfinite(norm):
                return None
            prev = norm
            A, _ = sysm.jacobian(X, tr, breaks)
            X = X - np.linalg.solve(np.vstack([A, e[None, :]]), np.concatenate([r, [0.0]]))
    except (RuntimeError, IntegrationError, ValueError, np.linalg.LinAlgError):
        return None
    return None


def _locate_fold(sysm, st: _State, ds_hi: float, cfg: Settings) -> Fold:
    """Secant on t_p(s) = 0, s the arclength from the state before the turn, each iterate a
    converged point of the augmented system (same predictor tangent and chord matrix)."""
    s0, f0 = 0.0, st.t[-1]
    s1 = ds_hi
    new = _step(sysm, st, s1, cfg)
    if new is None:
        return Fold(math.nan, math.nan, math.nan, math.nan, math.nan, 0, False)
    f1 = new.t[-1]
    best = new
    it = 0
    while it < 30:
        it += 1
        if abs(f1) < 1e-10 or abs(s1 - s0) < 1e-12:
            break
        s2 = s1 - f1 * (s1 - s0) / (f1 - f0)
        if not 0.0 < s2 < 2.0 * ds_hi:
            s2 = 0.5 * (s0 + s1)
        new = _step(sysm, st, s2, cfg)
        if new is None:
            break
        s0, f0, s1, f1 = s1, f1, s2, new.t[-1]
        best = new
    y, T, p = sysm.split(best.X)
    s = np.linalg.svd(best.A[:, :-1], compute_uv=False)
    return Fold(p, T, best.point.w2_max, abs(float(best.t[-1])), float(s[-1] / s[0]), it,
                bool(abs(best.t[-1]) < 1e-7))


# -- driver ---------------------------------------------------------------------------------
def _hopf_start(sysm: _System, hopf: HopfPoint, cfg: Settings):
    m = sysm.m
    th = -hopf.tau + (hopf.tau / m) * np.arange(m + 1)
    phi = np.sin(hopf.omega * th)
    A0 = cfg.amplitude * sysm.base.v0
    X = np.concatenate([hopf.equilibrium_w2 + A0 * phi, [hopf.period, hopf.tau]])
    t = np.concatenate([phi, [0.0, 0.0]])
    t /= math.sqrt(float(t @ (sysm.w * t)))
    return X, t


def _initial_state(sysm: _System, X, t, cfg: Settings) -> _State:
    """Correct X on the hyperplane through X orthogonal to t (full Newton each step)."""
    wt = sysm.w * t
    X0 = X.copy()
    breaks = None
    for it in range(1, 4 * cfg.max_iter):
        r, tr, breaks = sysm.evaluate(X, breaks, refresh=True)
        norm = float(np.abs(r).max())
        if norm < cfg.tol:
            return _converged_state(sysm, X, tr, breaks, t, 0.0, it, norm)
        A, _ = sysm.jacobian(X, tr, breaks)
        Z = np.vstack([A, wt[None, :]])
        X = X - np.linalg.solve(Z, np.concatenate([r, [float(wt @ (X - X0))]]))
    raise RuntimeError(f"the start point did not converge (residual {norm:.3g})")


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

    param tau: from the Hopf point (detected) until p leaves [p_min, p_max] (defaults
    [0, 30]) or the corrector fails at ds_min (branch end); then folds and the threshold.
    param lambda or v0: from the cycle at (tau, lambda, v0) found by shooting, in the
    direction of increasing (``direction`` 1) or decreasing (-1) parameter.
    ``eta``, ``tau_s``: the switch model's band half-width and relaxation time.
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
    hopf = None
    if param == "tau":
        hopf = hopf_point(lambda_, v0, opts)
        base = AxialParams(hopf.tau, lambda_, v0)
        sysm = _System(base, opts, param, cfg.m, hopf.equilibrium_w2)
        X, t = _hopf_start(sysm, hopf, cfg)
    else:
        if tau is None:
            raise ParameterError("tau", None, "given (the delay of the start cycle)")
        base = AxialParams(check_positive("tau", tau), lambda_, v0)
        start = S.shoot(AxialProblem(base, opts), m=cfg.m, svd=False, floquet=False)
        if not start.converged:
            raise RuntimeError(f"no start cycle at {base}: {start.reason}")
        y, _, T, _ = S.guess_from_result(start, base.tau, cfg.m)
        c = float(start.diagnostics["anchor_w2_0"])
        sysm = _System(base, opts, param, cfg.m, c)
        X = np.concatenate([y, [T, {"lambda": lambda_, "v0": v0}[param]]])
        t = np.zeros(cfg.m + 3)
        t[-1] = float(direction)
    t_hopf = time.perf_counter() - t_start
    w2_stop = cfg.w2_stop if cfg.w2_stop > 0 else 3.0 * (lambda_ + v0)
    st = _initial_state(sysm, X, t, cfg)
    points = [st.point]
    orbits = [_light_orbit(st)]
    corners = []  # parameter values where the branch had a corner (natural step taken)
    turns = []  # (state before a sign change of t_p, step that crossed it)
    ds = cfg.ds
    end = ""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, desc=f"continuation in {param}", unit="pt", leave=False)
    while len(points) < cfg.max_points:
        new = _step(sysm, st, ds, cfg)
        if new is None:
            ds *= 0.5
            if ds >= cfg.ds_min:
                continue
            # a corner of the piecewise-smooth branch? one natural step in p
            sign = math.copysign(1.0, st.t[-1]) if abs(st.t[-1]) > 1e-3 else float(direction)
            for dp in (cfg.ds, 0.25 * cfg.ds, 0.0625 * cfg.ds):
                new = _natural_step(sysm, st, sign * dp, cfg)
                if new is not None:
                    break
            if new is None:
                end = (f"corrector failed at ds < ds_min = {cfg.ds_min:g} after "
                       f"{param} = {st.point.param(param):.6g}")
                break
            corners.append(st.point.param(param))
            ds = cfg.ds
        p = new.point.param(param)
        a, b = st.t[-1], new.t[-1]
        # a turn: the parameter component changes sign away from vertical stretches
        # (the linear centre at a Filippov Hopf point is an exactly vertical segment)
        if a * b < 0 and min(abs(a), abs(b)) > 1e-6:
            turns.append((st, new.point.step))
        st = new
        points.append(new.point)
        orbits.append(_light_orbit(new))
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{param}={p:.4f}")
        if new.point.iterations <= 4:
            ds = min(1.3 * ds, cfg.ds_max)
        elif new.point.iterations >= 8:
            ds = max(0.7 * ds, cfg.ds_min)
        if not lo <= p <= hi:
            end = f"{param} left [{lo:g}, {hi:g}]"
            break
        if new.point.w2_max > w2_stop:
            end = f"w2_max above {w2_stop:g}"
            break
        if turns and len(points) - points.index(turns[-1][0].point) > cfg.after_fold:
            end = f"followed {cfg.after_fold} points past the fold"
            break
    else:
        end = f"max_points = {cfg.max_points} reached"
    if bar is not None:
        bar.close()
    t_branch = time.perf_counter() - t_start - t_hopf
    folds = [_locate_fold(sysm, s0, step, cfg) for s0, step in turns]
    t_folds = time.perf_counter() - t_start - t_hopf - t_branch
    br = Branch(param, method, eps, {"tau": base.tau, "lambda": lambda_, "v0": v0}
                if param != "tau" else {"lambda": lambda_, "v0": v0}, points, hopf, folds,
                None, end, {**asdict(cfg), "eta": eta, "tau_s": tau_s} if method == "switch"
                else asdict(cfg), {})
    br.orbits = orbits
    br.corners = corners
    if threshold and param == "tau":
        br.threshold = locate_threshold(br, opts, cfg)
    t_thr = time.perf_counter() - t_start - t_hopf - t_branch - t_folds
    br.timings = {"hopf_s": t_hopf, "branch_s": t_branch, "folds_s": t_folds,
                  "threshold_s": t_thr, "total_s": time.perf_counter() - t_start,
                  "map_runs": sysm.runs, "jacobians": sysm.jacobians,
                  "points_per_s": len(points) / max(t_branch, 1e-9)}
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


def _light_orbit(st: _State):
    T = st.point.period
    sel = st.tr.t <= T + 1e-12 * (1 + T)
    return st.tr.t[sel].copy(), st.tr.y[sel, 1].copy(), T


def locate_threshold(br: Branch, options: MethodOptions, cfg: Settings) -> Threshold | None:
    """Largest tau with a bounded stable cycle: bisection on simulations between the largest
    stable point of the branch and the first delay where the simulation is not bounded."""
    stable = [k for k, p in enumerate(br.points) if p.stable]
    if not stable:
        return None
    k = max(stable, key=lambda j: br.points[j].tau)
    # a fold where the stable branch meets the unstable one is the threshold itself (solved
    # for by Newton); the simulations past a saddle-node of cycles linger near its ghost,
    # so their bisection lands slightly above it (reported as a cross-check)
    fold = next((f for f in br.folds if f.converged
                 and abs(f.value - br.points[k].tau) < 0.1 + 2 * cfg.ds_max), None)
    pt = br.points[k]
    orbit = br.orbits[k] if k < len(br.orbits) else None
    if orbit is None:
        return None
    n = 0

    def ok(tau):
        nonlocal n
        n += 1
        return bounded_stable(AxialParams(tau, pt.lambda_, pt.v0), options, orbit,
                              cfg.threshold_periods)

    lo = pt.tau
    step = max(4 * cfg.threshold_tol, 0.02)
    hi = lo + step
    while ok(hi):
        lo, hi = hi, hi + step
        step *= 2
        if hi > 100:
            return Threshold(math.nan, (lo, math.inf), cfg.threshold_tol, "no end found", n)
    while hi - lo > cfg.threshold_tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    how = (f"bisection on simulations ({cfg.threshold_periods} periods) from the "
           f"cycle at tau = {pt.tau:.6g}")
    if fold is not None:
        return Threshold(fold.value, (lo, hi), cfg.threshold_tol,
                         "fold of the branch (stable meets unstable), Newton on t_p = 0; "
                         f"bracket: {how}", n, 0.5 * (lo + hi))
    return Threshold(0.5 * (lo + hi), (lo, hi), cfg.threshold_tol, how, n, 0.5 * (lo + hi))


COARSE = Settings(m=60, h=0.02, ds_max=0.3, tol=1e-8)  # threshold curve, tests: ~1 s a branch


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
        out["hopf_tau"].append(br.hopf.tau)
        out["folds"].append([f.value for f in br.folds])
        out["n_points"].append(len(br.points))
        out["seconds"].append(time.perf_counter() - t1)
    return out


def refine(br_kwargs: dict, settings: Settings, **changes) -> Branch:
    """The same branch with some settings changed (convergence studies)."""
    return continue_branch(**br_kwargs, settings=replace(settings, **changes))


def join_branches(down: Branch, up: Branch) -> Branch:
    """One branch from two legs started at the same cycle (decreasing, increasing p)."""
    pts = down.points[::-1] + up.points[1:]
    orbits = down.orbits[::-1] + up.orbits[1:]
    br = Branch(up.param, up.method, up.eps, up.base, pts, None, down.folds + up.folds,
                None, f"down: {down.end_reason}; up: {up.end_reason}", up.settings,
                {k: down.timings.get(k, 0) + up.timings.get(k, 0) for k in up.timings},
                down.corners + up.corners, orbits)
    return br


def fig9_from_branch(br: Branch, path: str) -> dict:
    """The paper's Fig 9 (period against delay, slope one) from a tau branch."""
    from fmu_drill.plotting.continuation import plot_fig9_branch

    sl = br.slope()
    tau = br.values("tau")
    plot_fig9_branch(tau, br.values("period"), np.array([p.stable for p in br.points]), sl,
                     path, f"Fig 9 from the continuation ({br.method}, lambda="
                     f"{br.base['lambda']:g}, v0={br.base['v0']:g}): T against taubar")
    return {"figure": "fig9", **sl}
