"""Finite differences on a periodic mesh (paper section 3.2.2), smoothed friction (30).

N nodes t_j = j T/N on one period, unknowns w1_j, w2_j and T. Each interval gives the
trapezoidal rule x_{j+1} - x_j = (h/2)(f_j + f_{j+1}) (second order), the delayed value
w2(t_j - tau) is the periodic linear interpolant of the nodes, the anchor is w2_0 = c.
Summing the w1 equations gives 0 = h sum_j (w2(t_j - tau) - w2_j), which linear periodic
interpolation makes an identity: one equation is redundant and the (2N+1)-square Newton
matrix is singular (the continuum of cycles indexed by I). With the constraint (34),
w1_0 + int_{-tau}^0 w2 = 0, one redundant w1 equation is replaced by it and the matrix is
regular. Newton uses sparse LU; the smallest singular values come from inverse subspace
iteration with that LU (a singular matrix is reported, not hidden).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fmu_drill.errors import ParameterError, check_int, check_range
from fmu_drill.physics.axial import SMOOTH, MethodOptions, field_array, friction_slope, param_vector

from .hookspec import AnalyzerInfo, hookimpl
from .problem import AxialProblem
from .result import AnalysisResult, failure

NAME = "fdm"
RANK_TOL = 1e-9


def _field(w1, w2, w2d, p, eps):
    """(27)-(28) with the smoothed law (30) at the nodes (physics.axial.field, mode SMOOTH)."""
    P = param_vector(p, MethodOptions("smooth", eps=eps))
    return field_array(SMOOTH, np.ascontiguousarray(w1, dtype=float),
                       np.ascontiguousarray(w2, dtype=float),
                       np.ascontiguousarray(w2d, dtype=float), P)


def _dg(w2, p, eps):
    """d g_eps/d w2 of (30) at the nodes."""
    return friction_slope(np.full(np.shape(w2), SMOOTH), w2, p, MethodOptions("smooth", eps=eps))


def _delay(N, T, tau):
    pos = np.mod(np.arange(N) - tau * N / T, N)
    i0 = np.floor(pos).astype(int) % N
    return i0, (i0 + 1) % N, pos - np.floor(pos)


def _window_weights(N, T, tau):
    """Weights of int_{T - tau}^{T} of the periodic linear interpolant (node N = node 0)."""
    h = T / N
    u_a = (T - tau) / h - np.arange(N + 1)
    u_b = T / h - np.arange(N + 1)

    def H(u):
        return np.where(u < -1, 0.0, np.where(u < 0, 0.5 * (u + 1) ** 2,
                                              np.where(u < 1, 1 - 0.5 * (1 - u) ** 2, 1.0)))

    w = h * (H(u_b) - H(u_a))
    w[0] += w[N]
    return w[:N]


def _residual(x, N, p, eps, c, constraint):
    w1, w2, T = x[:N], x[N:2 * N], x[-1]
    h = T / N
    i0, i1, a = _delay(N, T, p.tau)
    d = (1 - a) * w2[i0] + a * w2[i1]
    f1, f2 = _field(w1, w2, d, p, eps)
    E1 = np.roll(w1, -1) - w1 - 0.5 * h * (f1 + np.roll(f1, -1))
    E2 = np.roll(w2, -1) - w2 - 0.5 * h * (f2 + np.roll(f2, -1))
    if constraint:
        E1[-1] = w1[0] + _window_weights(N, T, p.tau) @ w2
    return np.concatenate([E1, E2, [w2[0] - c]])


def _jacobian(x, N, p, eps, c, constraint):
    w2, T = x[N:2 * N], x[-1]
    h = T / N
    j = np.arange(N)
    jp = (j + 1) % N
    i0, i1, a = _delay(N, T, p.tau)
    rows, cols, vals = [], [], []

    def add(r, cc, v):
        rows.append(np.broadcast_to(r, np.shape(v)).ravel())
        cols.append(np.broadcast_to(cc, np.shape(v)).ravel())
        vals.append(np.asarray(v, dtype=float).ravel())

    # E1_j = w1_jp - w1_j - h/2 (d_j - w2_j + d_jp - w2_jp)
    add(j, jp, np.ones(N))
    add(j, j, -np.ones(N))
    add(j, N + j, 0.5 * h * np.ones(N))
    add(j, N + jp, 0.5 * h * np.ones(N))
    for k in (j, jp):
        add(j, N + i0[k], -0.5 * h * (1 - a[k]))
        add(j, N + i1[k], -0.5 * h * a[k])
    # E2_j = w2_jp - w2_j - h/2 (w1_j + g_j + w1_jp + g_jp)
    dg = _dg(w2, p, eps)
    add(N + j, N + jp, 1 - 0.5 * h * dg[jp])
    add(N + j, N + j, -1 - 0.5 * h * dg[j])
    add(N + j, j, -0.5 * h * np.ones(N))
    add(N + j, jp, -0.5 * h * np.ones(N))
    add(np.array([2 * N]), np.array([N]), np.ones(1))
    J = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(2 * N + 1, 2 * N + 1)).tolil()
    if constraint:
        J[N - 1, :] = 0.0
        J[N - 1, 0] = 1.0
        J[N - 1, N:2 * N] = _window_weights(N, T, p.tau)
    # d/dT by central differences (the mesh and the delay shift depend on T)
    dT = 1e-7 * max(1.0, T)
    xp, xm = x.copy(), x.copy()
    xp[-1] += dT
    xm[-1] -= dT
    J[:, 2 * N] = ((_residual(xp, N, p, eps, c, constraint)
                    - _residual(xm, N, p, eps, c, constraint)) / (2 * dT))[:, None]
    return J.tocsc()


def smallest_singular_values(J, k: int = 3, iters: int = 30) -> np.ndarray:
    """k smallest singular values of sparse J by inverse subspace iteration on J^T J (sparse
    LU); zeros if the LU finds the matrix exactly singular."""
    n = J.shape[0]
    try:
        lu = spla.splu(J.tocsc())
    except RuntimeError:
        return np.zeros(k)
    rng = np.random.default_rng(0)
    X = np.linalg.qr(rng.standard_normal((n, k)))[0]
    for _ in range(iters):
        X, _ = np.linalg.qr(lu.solve(lu.solve(X, trans="T")))  # (J^T J)^-1 X
    return np.sort(np.linalg.svd(J @ X, compute_uv=False))


def _largest_singular_value(J, iters: int = 30) -> float:
    x = np.random.default_rng(1).standard_normal(J.shape[0])
    for _ in range(iters):
        x = J.T @ (J @ x)
        x /= np.linalg.norm(x)
    return float(np.linalg.norm(J @ x))


def fdm(problem: AxialProblem, n_nodes: int = 800, guess=None, tol: float = 1e-10,
        max_iter: int = 40) -> AnalysisResult:
    """Periodic orbit of the smoothed equation (30) by finite differences and Newton."""
    t0 = time.perf_counter()
    p, o = problem.params, problem.options
    N = check_int("n_nodes", n_nodes, 16, 200000)
    tol = check_range("tol", tol, 1e-14, 1e-2)
    max_iter = check_int("max_iter", max_iter, 1, 500)
    if o.method != "smooth":
        raise ParameterError("method", o.method, "'smooth' for the FDM (it needs a smooth law)")
    eps = o.eps
    from .shooting import simulate_guess

    if guess is None:
        guess = simulate_guess(AxialProblem(p, MethodOptions("smooth", o.h, eps), True))
    from fmu_drill.numerics.measure import measure, section_crossings

    ms = measure(guess)
    if not (ms.bounded and np.isfinite(ms.period)):
        return failure(NAME, "the starting simulation has no bounded cycle", problem)
    T = ms.period
    c = 0.5 * (ms.w2_min + ms.w2_max)
    cr = section_crossings(guess, c, ms.t_settle)
    ts = cr[cr + T <= guess.t[-1]][-1] + T * np.arange(N) / N
    x = np.concatenate([guess(ts, 0), guess(ts, 1), [T]])
    x[N] = c
    history = []
    converged = False
    J = None
    for _ in range(max_iter):
        r = _residual(x, N, p, eps, c, problem.constraint)
        norm = float(np.abs(r).max())
        history.append(norm)
        if norm < tol:
            converged = True
            break
        J = _jacobian(x, N, p, eps, c, problem.constraint)
        if problem.constraint:
            dx = spla.spsolve(J, -r)
        else:
            dx = spla.lsqr(J, -r, atol=1e-14, btol=1e-14, iter_lim=20 * N)[0]
        if not np.all(np.isfinite(dx)):
            break
        x = x + dx
    J = _jacobian(x, N, p, eps, c, problem.constraint)
    smin = smallest_singular_values(J)
    smax = _largest_singular_value(J)
    diag = {"iterations": len(history), "residual_norm": history[-1],
            "residual_history": history, "n_nodes": N, "eps": eps, "mesh_h": x[-1] / N,
            "sigma_min": float(smin[0]), "sigma_smallest": smin.tolist(), "sigma_max": smax,
            "condition": smax / smin[0] if smin[0] > 0 else math.inf,
            "rank_deficiency": int(np.sum(smin < RANK_TOL * smax)), "rank_tol": RANK_TOL,
            "time_s": time.perf_counter() - t0}
    reason = ""
    if not converged:
        reason = f"Newton did not converge in {max_iter} iterations (residual {history[-1]:.3g})"
    if diag["rank_deficiency"]:
        reason = (reason + "; " if reason else "") + (
            f"the Newton matrix is singular: smallest singular value {smin[0]:.3g} "
            f"(sigma_max {smax:.3g}), rank deficiency {diag['rank_deficiency']}"
            + ("" if problem.constraint else " - the continuum of cycles: use the constraint"))
    params, opts = problem.describe()
    t = x[-1] * np.arange(N + 1) / N
    w1 = np.append(x[:N], x[0])
    w2 = np.append(x[N:2 * N], x[N])
    ok = converged and diag["rank_deficiency"] == 0
    return AnalysisResult(NAME, ok, period=float(x[-1]) if converged else math.nan,
                          orbit_t=t, orbit_w1=w1, orbit_w2=w2, diagnostics=diag,
                          reason=reason, params=params, options=opts)


@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "finite differences (trapezoidal, periodic mesh) and Newton on "
                         "the smoothed equation (30); reports a singular matrix", False,
                         ("smooth",))]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--nodes", dest="n_nodes", type=int, default=800,
                        help="mesh nodes N over one period in [16, 200000] (default 800)")
    parser.add_argument("--tol", type=float, default=1e-10, help="Newton tolerance")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    return fdm(problem, guess=guess, **settings)
