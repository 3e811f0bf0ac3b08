"""Shooting (paper section 3.2.3): Newton on H(x0, T) = x_T - x0 = 0 for the sampled history.

Unknowns: the initial history (33), w2 at theta_i = -tau + i hs (i = 0..m, hs = tau/m), the
period T and, without the constraint (34), w1(0). The history between samples is the cubic
spline the integrator builds from samples; the map x0 -> x_T is one run of the core
integrator (``AxialIntegrator``) over [0, T], read at T + theta_i. Newton solves (32),

    (Phi_T - I) dx0 + f(x_T) dT = x0 - x_T,

with the anchor (phase) condition w2(0) = c (one coordinate of one node fixed, at the middle
level of the orbit, crossed upwards). Phi_T, the monodromy of the sampled map, comes from the
variational equation along the orbit (:mod:`.variational`, with the exported Jacobians and
saltation matrices). With (34), w1(0) = -int w2 removes the continuum (the invariant I is
fixed at 0); without it the Newton matrix is singular (rank deficiency 1) and the steps are
least-squares (minimum-norm) steps, which land on the member of the continuum nearest to the
guess. The multipliers are recomputed at the solution with a history basis split at the
orbit's events (see :func:`.variational.history_basis`), which resolves the jump of the
perturbations at the entry into sliding.
"""

from __future__ import annotations

import math
import time

import numpy as np

from fmu_drill.errors import ParameterError, check_int, check_range
from fmu_drill.numerics.budget import KEEP_TIME
from fmu_drill.numerics.integrators import (
    AxialIntegrator,
    HistoryNodes,
    IntegrationError,
    check_work,
    default_keep_nodes,
)
from fmu_drill.numerics.measure import measure, section_crossings

from . import variational as V
from .hookspec import AnalyzerInfo, hookimpl
from .problem import AxialProblem
from .result import AnalysisResult, failure

NAME = "shooting"
RANK_TOL = 1e-9  # singular values below RANK_TOL * sigma_max count as rank deficiency
# Below this residual the history breaks (event times) are frozen: the map is then one fixed
# smooth map, on which Newton converges (moving breaks make it only piecewise consistent).
FREEZE_BREAKS = 1e-8


# -- dense output helpers ------------------------------------------------------------------
def dense_slope(tr, s: np.ndarray, component: int = 1) -> np.ndarray:
    """Slope of the Hermite dense output of ``tr`` at s (left limit at nodes)."""
    return tr.slope(s, component)


# -- starting guesses -----------------------------------------------------------------------
def simulate_guess(problem: AxialProblem, t_end: float | None = None, w1_0: float | None = None,
                   amplitude: float = 1.5):
    """A settled trajectory to start from: a sine history of amplitude ``amplitude * v0`` at
    the frequency of the slope-one law T ~ tau + 2.1 (it touches Sigma at once, so the strongly
    contracting cycle is reached in a few periods); ``w1_0`` None applies (34)."""
    p = problem.params
    omega = 2.0 * math.pi / (p.tau + 2.1)
    amp = amplitude * p.v0

    def hist(theta):
        return amp * np.sin(omega * np.asarray(theta, dtype=float))

    if t_end is None:
        t_end = 30.0 * (p.tau + 2.1)
    # memory bounded for any delay: the last 10 periods (at least 1000 time units) are kept;
    # the history is checked first (names tau or h), then the work (names eps or h)
    integ = AxialIntegrator(p, problem.options, hist, w1_0, record_stride=1,
                            keep=max(KEEP_TIME, 10.0 * (p.tau + 2.1)),
                            keep_nodes=default_keep_nodes())
    check_work(p, problem.options, t_end)
    integ.advance(t_end)
    return integ.trajectory()


def guess_from_trajectory(tr, m: int):
    """(y, w1_0, T, c) from the last settled cycle of a trajectory: t0 is the last upward
    crossing of the middle level c with a full period after it."""
    p = tr.params
    ms = measure(tr)
    if not (ms.bounded and np.isfinite(ms.period)):
        raise RuntimeError("the starting trajectory has no bounded periodic cycle "
                           f"(bounded={ms.bounded}, period={ms.period})")
    c = 0.5 * (ms.w2_min + ms.w2_max)
    cr = section_crossings(tr, c, ms.t_settle)
    cr = cr[cr + ms.period <= tr.t[-1]]
    if cr.size == 0:
        raise RuntimeError("no full cycle after an upward crossing in the starting trajectory")
    t0 = float(cr[-1])
    th = -p.tau + (p.tau / m) * np.arange(m + 1)
    y = tr(t0 + th)
    y[-1] = c
    return y, float(tr(t0, 0)), float(ms.period), float(c)


def guess_from_result(res: AnalysisResult, tau: float, m: int):
    """(y, w1_0, T, c) from a neighbouring orbit (continuation in tau): its w2 read as a
    T-periodic function, the period shifted by the change of delay (slope-one law)."""
    t, w1, w2 = res.orbit_t, res.orbit_w1, res.orbit_w2
    T = res.period
    th = -tau + (tau / m) * np.arange(m + 1)
    y = np.interp(np.mod(th, T), t, w2)
    return y, float(w1[0]), float(T + (tau - res.params["tau"])), float(w2[0])


# -- the sampled map ------------------------------------------------------------------------
def start_integrator(problem: AxialProblem, y: np.ndarray, w1_0: float, breaks=()):
    """Integrator started from the history interpolant of the samples y, split at ``breaks``.

    A history with a kink (the entry into sliding) needs the split interpolant of
    :func:`.variational.history_basis` (each break a node with one-sided slopes); the core
    schedules the breaking points break + tau. Without breaks this is exactly
    ``AxialIntegrator(params, options, y, w1_0)``.
    """
    p = problem.params
    m = y.size - 1
    hs = p.tau / m
    th, Yb, Db, q = V.history_basis(m, hs, breaks)
    if problem.constraint:
        w1_0 = -float(q @ y)
    if len(breaks) == 0 or th.size == m + 1:
        return AxialIntegrator(p, problem.options, y, w1_0, record_stride=1)
    nodes = HistoryNodes.from_duplicated(th - p.tau, Yb @ y, Db @ y)
    return AxialIntegrator(p, problem.options, nodes, w1_0, record_stride=1)


def run_orbit(problem: AxialProblem, y: np.ndarray, w1_0: float, T: float, breaks=()):
    """Trajectory of ``problem`` from the history ``y`` (w1(0) = w1_0) over [0, T]."""
    integ = start_integrator(problem, y, w1_0, breaks)
    integ.advance(T)
    if not integ.bounded:
        raise RuntimeError(f"the orbit left the bound |w| < {integ.P[7]:g} before T = {T:g}")
    return integ.trajectory()


def _breaks(tr, T, tau):
    return V.window_breaks(tr, T - tau, T)


def _residual(problem, tr, y, w1_0, T, c):
    th = -problem.params.tau + (problem.params.tau / (y.size - 1)) * np.arange(y.size)
    r2 = tr(T + th) - y
    parts = [] if problem.constraint else [float(tr(T, 0)) - w1_0]
    return np.concatenate([parts, r2, [y[-1] - c]])


def _jacobian(problem, tr, y, T, breaks=()):
    m = y.size - 1
    tau = problem.params.tau
    mono = V.monodromy(tr, 0.0, T, m, breaks=breaks)
    th = -tau + (tau / m) * np.arange(m + 1)
    fT = dense_slope(tr, T + th)
    n = m + 2 if problem.constraint else m + 3
    J = np.zeros((n, n))
    if problem.constraint:
        J[: m + 1, : m + 1] = V.constrained(mono["M2"], mono["q"]) - np.eye(m + 1)
        J[: m + 1, m + 1] = fT
        J[m + 1, m] = 1.0
    else:
        J[0, : m + 2] = mono["dw1"]
        J[0, 0] -= 1.0
        J[0, m + 2] = float(dense_slope(tr, np.array([T]), 0)[0])
        J[1: m + 2, : m + 2] = mono["M2"]
        J[1: m + 2, 1: m + 2] -= np.eye(m + 1)
        J[1: m + 2, m + 2] = fT
        J[m + 2, m + 1] = 1.0
    return J, mono


# -- public entry points of the sampled map (used by the continuation) ---------------------
def period_map(problem: AxialProblem, y: np.ndarray, T: float, w1_0: float = 0.0,
               breaks=None):
    """One run of the sampled history map from the samples ``y`` over [0, T].

    Returns (trajectory, breaks). ``breaks`` None: the history is split at the events of the
    run's last window (one run to find them, a second split at them, as :func:`shoot` does);
    otherwise it is split at the given breaks (times in [0, tau] after -tau). Raises
    RuntimeError when the orbit leaves the bound, IntegrationError when it cannot go on.
    With the constraint (34) ``w1_0`` is ignored.
    """
    y = np.asarray(y, dtype=float)
    tau = problem.params.tau
    if breaks is None:
        tr = run_orbit(problem, y, w1_0, T)
        breaks = _breaks(tr, T, tau)
    tr = run_orbit(problem, y, w1_0, T, breaks)
    return tr, np.asarray(breaks, dtype=float)


def orbit_breaks(tr, T: float, tau: float) -> np.ndarray:
    """Events of the run ``tr`` in its last window [T - tau, T], relative to T - tau (where
    the history of a periodic orbit has its kinks)."""
    return _breaks(tr, T, tau)


def residual(problem: AxialProblem, tr, y: np.ndarray, T: float, c: float,
             w1_0: float = 0.0) -> np.ndarray:
    """Shooting residual (32) with the anchor: [x_T - x0 (w1 row only without (34)),
    y[-1] - c]."""
    return _residual(problem, tr, np.asarray(y, dtype=float), w1_0, T, c)


def newton_matrix(problem: AxialProblem, tr, y: np.ndarray, T: float, breaks=()):
    """Jacobian of :func:`residual` with respect to (w1(0) without (34), y, T) and the
    monodromy dict it was built from (``mono['M2']``, ``mono['q']``: the multipliers with (34)
    are the eigenvalues of ``variational.constrained(M2, q)``)."""
    return _jacobian(problem, tr, np.asarray(y, dtype=float), T, breaks)


def multipliers(problem: AxialProblem, tr, T: float, m: int) -> tuple[np.ndarray, dict]:
    """Floquet multipliers of the orbit ``tr`` on [0, T] (a shooting run), largest first."""
    mono = V.monodromy(tr, 0.0, T, m)
    M = V.constrained(mono["M2"], mono["q"]) if problem.constraint else mono["M"]
    mu = np.linalg.eigvals(M)
    return mu[np.argsort(-np.abs(mu))], mono


def _orbit(tr, T):
    sel = tr.t <= T + 1e-12 * (1 + T)
    return tr.t[sel].copy(), tr.y[sel, 0].copy(), tr.y[sel, 1].copy()


def _start(problem: AxialProblem, guess, m: int):
    """(y, w1_0, T, c) of a starting guess (see :func:`shoot`); None for a neighbouring
    result that did not converge."""
    if guess is None:
        guess = simulate_guess(problem)
    if isinstance(guess, AnalysisResult):
        if not guess.converged:
            return None
        return guess_from_result(guess, problem.params.tau, m)
    if isinstance(guess, tuple):
        y, w1_0, T, c = guess
        y = np.asarray(y, dtype=float)
        if y.ndim != 1 or y.size != m + 1:
            raise ParameterError("guess", f"history of {y.size} samples", f"{m + 1} samples")
        return y, w1_0, T, c
    return guess_from_trajectory(guess, m)


def _damped_step(problem: AxialProblem, dx, y, w1_0, T, c, breaks, norm: float, tol: float):
    """The Newton step ``dx`` halved (at most seven times) until the residual decreases:
    (y, w1_0, T, orbit, residual, breaks) after it, or None when no step is accepted. While
    the residual is large the events move: the history is re-split at the new ones."""
    tau = problem.params.tau
    lam = 1.0
    while lam >= 1 / 128:
        dy = lam * dx
        lam *= 0.5
        if problem.constraint:
            y_n, w1_n, T_n = y + dy[:-1], w1_0, T + dy[-1]
        else:
            y_n, w1_n, T_n = y + dy[1:-1], w1_0 + dy[0], T + dy[-1]
        if T_n <= tau:
            continue
        try:
            tr_n = run_orbit(problem, y_n, w1_n, T_n, breaks)
            b_n = breaks
            if norm > FREEZE_BREAKS:  # the events moved: re-split the history
                b_n = _breaks(tr_n, T_n, tau)
                if b_n.size != breaks.size or np.any(np.abs(b_n - breaks) > 1e-13):
                    tr_n = run_orbit(problem, y_n, w1_n, T_n, b_n)
            r_n = _residual(problem, tr_n, y_n, w1_n, T_n, c)
        except RuntimeError:
            continue
        norm_n = float(np.abs(r_n).max())
        if norm_n < norm or norm_n < tol:
            return y_n, w1_n, T_n, tr_n, r_n, b_n
    return None


def _singular_values(J) -> dict:
    """The extreme singular values of the Newton Jacobian, its condition and rank deficiency."""
    s = np.linalg.svd(J, compute_uv=False)
    return {"sigma_min": float(s[-1]), "sigma_max": float(s[0]),
            "condition": float(s[0] / s[-1]) if s[-1] > 0 else math.inf,
            "rank_deficiency": int(np.sum(s < RANK_TOL * s[0])), "rank_tol": RANK_TOL}


def shoot(problem: AxialProblem, guess=None, m: int | None = None, tol: float = 1e-10,
          max_iter: int = 30, svd: bool = True, floquet: bool = True) -> AnalysisResult:
    """Periodic orbit by shooting; see the module docstring. ``guess``: None (simulate), a
    Trajectory, a neighbouring AnalysisResult, or a tuple (y, w1_0, T, c)."""
    t_start = time.perf_counter()
    p, o = problem.params, problem.options
    h = min(o.h, 0.5 * p.tau)
    if m is None:
        from .floquet import check_history_size

        check_history_size(p, o)  # names tau (or h), not the derived m
        m = max(8, int(round(p.tau / h)))
    m = check_int("m", m, 8, 20000)
    tol = check_range("tol", tol, 1e-14, 1e-2)
    max_iter = check_int("max_iter", max_iter, 1, 500)
    params, opts = problem.describe()
    try:
        start = _start(problem, guess, m)
    except (RuntimeError, IntegrationError) as exc:
        return failure(NAME, f"no starting guess: {exc}", problem)
    if start is None:
        return failure(NAME, "the neighbouring solution did not converge", problem)
    y, w1_0, T, c = start
    t_guess = time.perf_counter() - t_start
    y = y.copy()
    y[-1] = c
    history = []
    J = None
    reason = ""
    converged = False
    tr = None
    it = 0
    try:
        tr = run_orbit(problem, y, w1_0, T)
        breaks = _breaks(tr, T, p.tau)
        tr = run_orbit(problem, y, w1_0, T, breaks)
        r = _residual(problem, tr, y, w1_0, T, c)
        for it in range(1, max_iter + 1):
            norm = float(np.abs(r).max())
            history.append(norm)
            if norm < tol:
                converged = True
                break
            J, _ = _jacobian(problem, tr, y, T, breaks)
            if problem.constraint:
                dx = np.linalg.solve(J, -r)
            else:
                dx = np.linalg.lstsq(J, -r, rcond=None)[0]
            step = _damped_step(problem, dx, y, w1_0, T, c, breaks, norm, tol)
            if step is None:
                reason = f"Newton step rejected at iteration {it} (residual {norm:.3g})"
                break
            y, w1_0, T, tr, r, breaks = step
        else:
            reason = f"no convergence in {max_iter} Newton iterations (residual {norm:.3g})"
    except (RuntimeError, IntegrationError, np.linalg.LinAlgError) as exc:
        reason = f"{type(exc).__name__}: {exc}"
    if tr is None:
        return failure(NAME, reason, problem, iterations=it)
    t_newton = time.perf_counter() - t_start - t_guess
    diag = {"iterations": it, "residual_norm": history[-1] if history else math.nan,
            "residual_history": history, "m": m, "hs": p.tau / m, "h": h, "tol": tol,
            "anchor_w2_0": c, "events_per_period": int(np.sum(tr.events["t"] <= T)),
            "invariant": float(tr(0.0, 0) + tr.integral_w2(-p.tau, 0.0)),
            "time_guess_s": t_guess, "time_newton_s": t_newton}
    if svd:
        if J is None or converged:  # at the solution, split at its own events
            J, _ = _jacobian(problem, tr, y, T, _breaks(tr, T, p.tau))
        diag.update(_singular_values(J))
    mu = None
    if floquet and converged:
        t1 = time.perf_counter()
        mu, mono = multipliers(problem, tr, T, m)
        nontrivial = mu[np.abs(mu - 1.0) >= 1e-6]
        diag.update({"trivial_multipliers": int(np.sum(np.abs(mu - 1.0) < 1e-6)),
                     "multiplier_one_error": float(np.min(np.abs(mu - 1.0))),
                     "max_nontrivial_modulus": float(np.abs(nontrivial).max())
                     if nontrivial.size else 0.0,
                     "history_breaks": mono["breaks"].tolist(),
                     "time_floquet_s": time.perf_counter() - t1})
    diag["time_total_s"] = time.perf_counter() - t_start
    t, w1, w2 = _orbit(tr, T)
    return AnalysisResult(NAME, converged, period=float(T) if converged else math.nan,
                          multipliers=mu, orbit_t=t, orbit_w1=w1, orbit_w2=w2,
                          diagnostics=diag, reason=reason, params=params, options=opts)


def continuation(problem: AxialProblem, taus, guess=None, **kw) -> list[AnalysisResult]:
    """Shooting along a sequence of delays, each run started from the previous solution."""
    out = []
    prev = guess
    for tau in taus:
        res = shoot(problem.with_tau(float(tau)), prev, **kw)
        out.append(res)
        prev = res if res.converged else None
    return out


# -- plugin hooks ---------------------------------------------------------------------------
@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "periodic orbit by Newton shooting on the sampled history "
                         "(33) with anchor and constraint (34); Floquet multipliers", True)]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--m", type=int, default=None,
                        help="history nodes m in [8, 20000] (default tau/h)")
    parser.add_argument("--tol", type=float, default=1e-10,
                        help="Newton tolerance on max |x_T - x0| in [1e-14, 1e-2]")
    parser.add_argument("--max-iter", dest="max_iter", type=int, default=30,
                        help="Newton iterations in [1, 500]")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    return shoot(problem, guess, **settings)
