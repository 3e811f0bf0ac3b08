"""Variational equation of (27)-(28) along a recorded orbit: the monodromy of the history map.

Along a solution x(t) = (w1, w2) the perturbation dx obeys the linear DDE

    dw1' = dw2(t - tau) - dw2(t)                       (variation of (27))
    dw2' = a(t) dw1 + b(t) dw2                         (variation of (28))

with a = A[1, 0], b = A[1, 1] from the exported Jacobians (``physics.axial.jacobians``: a = 1,
b = g'(w2) in the slipping modes, a = b = 0 in sliding, b = -1/tau_s in the stick band) and a
jump dx+ = S dx- at every event (``physics.axial.saltation``: diag(1, 0) on entering sliding).

The state of the DDE at time t0 is discretized as in (33): w2 on m+1 uniform nodes of
[t0 - tau, t0] (a cubic spline through them, the same interpolant the integrator builds from
samples) and w1(t0). The kernel integrates all m+2 basis perturbations at once on the nodes of
the orbit with the scheme of the core kernel (RK4 for dw2, exact Hermite integral for dw1, so
that the perturbed invariant dI = dw1 + int dw2 is conserved to round-off), and samples the
result on [t0 + T - tau, t0 + T]: the (m+2) x (m+2) monodromy matrix of the sampled map.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from scipy.interpolate import CubicSpline

from fmu_drill.jit import njit
from fmu_drill.numerics import axial_model as K
from fmu_drill.numerics.hermite import hist_integrals, hist_values
from fmu_drill.physics.axial import jacobians

KIND_RK4 = 0  # dw2 coupled to dw1 (slipping modes): classical RK4
KIND_EXP = 1  # dw2' = b dw2 alone (sliding b = 0, stick band b = -1/tau_s): exact exponential


@cache
def _cardinal_slopes(n: int) -> np.ndarray:
    """Slopes at the knots 0..n-1 (unit spacing) of the n not-a-knot cubic cardinal splines:
    row i, column j is the slope of cardinal function j at knot i (one factorization per n,
    reused by every history basis; the spline with spacing hs has slopes D / hs)."""
    x = np.arange(n, dtype=float)
    D = CubicSpline(x, np.eye(n))(x, 1)
    D.setflags(write=False)
    return D


def _hermite_rows(D: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Values and slopes (unit spacing) at z of the cardinal splines with knot slopes D: the
    cubic of the interval containing z (the end interval for z outside [0, n-1], as the
    spline extrapolates), in Hermite form."""
    n = D.shape[0]
    k = min(max(int(math.floor(z)), 0), n - 2)
    t = z - k
    t2, t3 = t * t, t * t * t
    val = (2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, -2 * t3 + 3 * t2, t3 - t2)
    der = (6 * t2 - 6 * t, 3 * t2 - 4 * t + 1, -6 * t2 + 6 * t, 3 * t2 - 2 * t)
    rows = []
    for h00, h10, h01, h11 in (val, der):
        r = h10 * D[k] + h11 * D[k + 1]
        r[k] += h00
        r[k + 1] += h01
        rows.append(r)
    return rows[0], rows[1]


_BASIS_CACHE: dict = {}
_BASIS_CACHE_SIZE = 64


def history_basis(m: int, hs: float, breaks=()) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                         np.ndarray]:
    """Cardinal interpolants of m+1 samples spaced hs on [0, m hs], split at ``breaks``.

    Between consecutive breaks (event times of the orbit, where w2 has a kink and a
    perturbation of it a jump) each piece is a not-a-knot cubic spline through the samples of
    that piece, extrapolated to the break. Without breaks this is the spline the integrator
    builds from samples (``tabulate_history``). Returns the nodes theta (with each break
    twice: end of one piece, start of the next), the values Y and slopes D (n_nodes, m+1) of
    the cardinal functions there, and the weights q (m+1) of the exact integral of the
    Hermite interpolant over [0, m hs] (so (34) reads w1(0) = -q @ y).

    Cached: the knot slopes of the cardinal splines per number of samples (unit spacing,
    scaled by 1/hs), and the last results per (m, hs, breaks) (read-only arrays; a
    continuation calls this with the same mesh and breaks many times).
    """
    br = np.asarray(sorted(float(b) for b in breaks), dtype=float)
    key = (int(m), float(hs), br.tobytes())
    hit = _BASIS_CACHE.get(key)
    if hit is not None:
        return hit
    out = _history_basis(int(m), float(hs), br)
    for a in out:
        a.setflags(write=False)
    if len(_BASIS_CACHE) >= _BASIS_CACHE_SIZE:
        _BASIS_CACHE.pop(next(iter(_BASIS_CACHE)))
    _BASIS_CACHE[key] = out
    return out


def _history_basis(m: int, hs: float, breaks: np.ndarray):
    grid = hs * np.arange(m + 1)
    cuts = [0.0] + [b for b in breaks if hs < b < m * hs - hs] + [m * hs]
    pieces = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        idx = np.flatnonzero((grid >= a - 1e-12 * hs) & (grid <= b + 1e-12 * hs))
        if pieces and idx.size < 4:  # too few samples for a cubic: merge with the previous
            pieces[-1] = (pieces[-1][0], b, np.union1d(pieces[-1][2], idx))
        else:
            pieces.append((a, b, idx))
    if len(pieces) > 1 and pieces[-1][2].size < 4:
        a, _, idx = pieces.pop()
        pieces[-1] = (pieces[-1][0], m * hs, np.union1d(pieces[-1][2], idx))
    th, Y, D = [], [], []
    for a, b, idx in pieces:
        x = grid[idx]
        left = x[0] > a + 1e-12 * hs
        right = x[-1] < b - 1e-12 * hs
        nodes = np.concatenate([[a] if left else [], x, [b] if right else []])
        n = idx.size
        vals = np.zeros((nodes.size, m + 1))
        slopes = np.zeros((nodes.size, m + 1))
        i0 = int(idx[0])
        if idx[-1] - i0 + 1 == n:  # contiguous samples: the cached cardinal slopes
            Dn = _cardinal_slopes(n)
            j = 1 if left else 0
            vals[j: j + n, i0: i0 + n] = np.eye(n)
            slopes[j: j + n, i0: i0 + n] = Dn / hs
            for row, z, extra in ((0, a, left), (nodes.size - 1, b, right)):
                if extra:  # a break between samples: the end cubic, extrapolated
                    v, d = _hermite_rows(Dn, (z - x[0]) / hs)
                    vals[row, i0: i0 + n] = v
                    slopes[row, i0: i0 + n] = d / hs
        else:  # pragma: no cover - the pieces are always contiguous
            sp = CubicSpline(x, np.eye(n))
            vals[:, idx] = sp(nodes)
            slopes[:, idx] = sp(nodes, 1)
        th.append(nodes)
        Y.append(vals)
        D.append(slopes)
    th = np.concatenate(th)
    Y = np.vstack(Y)
    D = np.vstack(D)
    dt = np.diff(th)[:, None]
    q = (0.5 * dt * (Y[:-1] + Y[1:]) + dt * dt / 12.0 * (D[:-1] - D[1:])).sum(axis=0)
    return th, Y, D, q


@njit
def _apply_saltation(S, w1, w2, nc):
    """Apply the 2x2 saltation matrix S to the perturbations (w1[c], w2[c]) in place;
    False (nothing done) when S is the identity."""
    if S[0, 0] == 1.0 and S[0, 1] == 0.0 and S[1, 0] == 0.0 and S[1, 1] == 1.0:
        return False
    for c in range(nc):
        u1 = S[0, 0] * w1[c] + S[0, 1] * w2[c]
        u2 = S[1, 0] * w1[c] + S[1, 1] * w2[c]
        w1[c] = u1
        w2[c] = u2
    return True


@njit
def propagate(tau, TH, Y0, D0, W10, TF, KIND, AC, SAL, TS):
    """Integrate the basis perturbations along the nodes TF; sample dw2 at TS (left limits).

    TH (n_h) history nodes ending at TF[0]; Y0, D0 (n_h, nc) their values and slopes; W10 (nc)
    dw1 at TF[0]; KIND (N-1) step kinds; AC (N-1, 3, 2) (a, b) at start, middle and end of
    each step; SAL (N, 2, 2) jump applied on arrival at each node (identity if none).
    Returns (dw2 at TS (len(TS), nc), dw1 at TF[-1] (nc), dw2 at TF[-1] (nc)).
    """
    nc = Y0.shape[1]
    m1 = TH.shape[0]
    N = TF.shape[0]
    cap = m1 + 2 * N + 2
    VT = np.zeros(cap)
    VY = np.zeros((cap, nc))
    VFM = np.zeros((cap, nc))
    VFP = np.zeros((cap, nc))
    for i in range(m1):
        VT[i] = TH[i]
        for c in range(nc):
            VY[i, c] = Y0[i, c]
            VFM[i, c] = D0[i, c]
            VFP[i, c] = D0[i, c]
    n = m1
    w1 = W10.copy()
    w2 = Y0[m1 - 1].copy()
    # jump at the first node (an event exactly at t0)
    if _apply_saltation(SAL[0], w1, w2, nc):
        VT[n] = TF[0]
        for c in range(nc):
            VY[n, c] = w2[c]
        n += 1
    wd0 = np.zeros(nc)
    wdh = np.zeros(nc)
    wde = np.zeros(nc)
    dd = np.zeros(nc)
    for k in range(N - 1):
        t = TF[k]
        s = TF[k + 1] - t
        a0 = AC[k, 0, 0]
        b0 = AC[k, 0, 1]
        am = AC[k, 1, 0]
        bm = AC[k, 1, 1]
        a1 = AC[k, 2, 0]
        b1 = AC[k, 2, 1]
        hist_values(VT, VY, VFM, VFP, n, t - tau, False, wd0)
        hist_values(VT, VY, VFM, VFP, n, t + 0.5 * s - tau, False, wdh)
        hist_values(VT, VY, VFM, VFP, n, t + s - tau, True, wde)
        hist_integrals(VT, VY, VFM, VFP, n, t - tau, t + s - tau, dd)
        kind = KIND[k]
        ex = math.exp(b0 * s) if kind == KIND_EXP else 1.0
        for c in range(nc):
            k1b = a0 * w1[c] + b0 * w2[c]
            VFP[n - 1, c] = k1b
            if kind == KIND_EXP:
                w2e = w2[c] * ex
            else:
                k1a = wd0[c] - w2[c]
                y1 = w1[c] + 0.5 * s * k1a
                y2 = w2[c] + 0.5 * s * k1b
                k2a = wdh[c] - y2
                k2b = am * y1 + bm * y2
                y1 = w1[c] + 0.5 * s * k2a
                y2 = w2[c] + 0.5 * s * k2b
                k3a = wdh[c] - y2
                k3b = am * y1 + bm * y2
                y1 = w1[c] + s * k3a
                y2 = w2[c] + s * k3b
                k4b = a1 * y1 + b1 * y2
                w2e = w2[c] + s * (k1b + 2.0 * k2b + 2.0 * k3b + k4b) / 6.0
            # dw1 by the exact integral of the variation of (27) (as the core kernel does)
            w1e = ((w1[c] + dd[c] - 0.5 * s * (w2[c] + w2e) - s * s * (k1b - b1 * w2e) / 12.0)
                   / (1.0 - a1 * s * s / 12.0))
            VY[n, c] = w2e
            VFM[n, c] = a1 * w1e + b1 * w2e
            w1[c] = w1e
            w2[c] = w2e
        VT[n] = TF[k + 1]
        n += 1
        if _apply_saltation(SAL[k + 1], w1, w2, nc):
            for c in range(nc):
                VY[n, c] = w2[c]
            VT[n] = TF[k + 1]
            n += 1
    # right slope of the last node (needed by samples that end exactly there)
    for c in range(nc):
        VFP[n - 1, c] = VFM[n - 1, c]
    out = np.zeros((TS.shape[0], nc))
    tmp = np.zeros(nc)
    for i in range(TS.shape[0]):
        hist_values(VT, VY, VFM, VFP, n, TS[i], True, tmp)
        for c in range(nc):
            out[i, c] = tmp[c]
    return out, w1, w2


def _stage_coefficients(tr, k0: int, k1: int, t_last: float):
    """(TF, KIND, AC) for the steps from node k0 to node k1, then to t_last if beyond."""
    TF = tr.t[k0:k1 + 1].copy()
    modes = tr.mode[k0:k1].copy()
    if t_last > TF[-1] + 1e-13 * (1 + abs(t_last)):
        TF = np.append(TF, t_last)
        modes = np.append(modes, tr.mode[k1])
    ns = TF.size - 1
    s = np.diff(TF)
    w2_start = tr(TF[:-1])
    w2_mid = tr(TF[:-1] + 0.5 * s)
    w2_end = tr(TF[1:] - 0.0)
    AC = np.zeros((ns, 3, 2))
    for j, w in enumerate((w2_start, w2_mid, w2_end)):
        A, _ = jacobians(modes, w, tr.params, tr.options)
        AC[:, j, 0] = A[:, 1, 0]
        AC[:, j, 1] = A[:, 1, 1]
    kind = np.where(np.isin(modes, (K.SLIDE, K.STICK)), KIND_EXP, KIND_RK4).astype(np.int64)
    return TF, kind, AC


def _node_saltations(tr, TF: np.ndarray) -> np.ndarray:
    """Composed saltation matrix of the events recorded at each node time of TF."""
    SAL = np.tile(np.eye(2), (TF.size, 1, 1))
    if len(tr.events) == 0:
        return SAL
    Ss = tr.saltation_matrices()
    tol = 1e-12 * (1.0 + np.abs(TF).max())
    for e, S in zip(tr.events, Ss, strict=True):
        j = np.searchsorted(TF, e["t"] - tol)
        if j < TF.size and abs(TF[j] - e["t"]) <= tol:
            SAL[j] = S @ SAL[j]
    return SAL


def window_breaks(tr, t_start: float, t_stop: float) -> np.ndarray:
    """Event times of ``tr`` inside (t_start, t_stop), relative to t_start."""
    et = tr.events["t"] if len(tr.events) else np.zeros(0)
    return np.unique(et[(et > t_start) & (et < t_stop)] - t_start)


def monodromy(tr, t0: float, period: float, m: int, breaks=None) -> dict:
    """Monodromy of the sampled history map over [t0, t0 + period] along the trajectory ``tr``.

    ``t0`` must be a node of ``tr`` (the start of a shooting run is one); the nodes of ``tr``
    must all be recorded (``record_stride = 1``). The history basis is split at ``breaks``
    (times in [0, tau] relative to t0 - tau); by default at the events of the last window
    [t0 + period - tau, t0 + period], which are those of the first window on a periodic orbit.
    Returns a dict with ``M`` ((m+2) x (m+2), unknowns (w1(t0), w2(t0 - tau + i hs))), ``M2``
    (dw2 samples at t0 + period - tau + i hs), ``dw1`` (dw1(t0 + period)), the weights ``q``
    of the invariant and the node step ``hs``.
    """
    p = tr.params
    hs = p.tau / m
    k0 = int(np.searchsorted(tr.t, t0 - 1e-12 * (1 + abs(t0))))
    t_end = t0 + period
    if t_end > tr.t[-1] + 1e-9 * (1 + abs(t_end)):
        raise ValueError(f"the trajectory ends at {tr.t[-1]:g} < t0 + period = {t_end:g}")
    k1 = min(int(np.searchsorted(tr.t, t_end + 1e-12 * (1 + abs(t_end)))) - 1, tr.t.size - 1)
    TF, kind, AC = _stage_coefficients(tr, k0, k1, t_end)
    SAL = _node_saltations(tr, TF)
    if breaks is None:
        breaks = window_breaks(tr, t_end - p.tau, t_end)
    th, Yb, Db, q = history_basis(m, hs, breaks)
    nc = m + 2
    Y0 = np.zeros((th.size, nc))
    Y0[:, 1:] = Yb
    D0 = np.zeros((th.size, nc))
    D0[:, 1:] = Db
    W10 = np.zeros(nc)
    W10[0] = 1.0
    TH = TF[0] - p.tau + th
    TH[-1] = TF[0]
    TS = t_end - p.tau + hs * np.arange(m + 1)
    TS[-1] = t_end
    M2, dw1, _ = propagate(p.tau, TH, Y0, D0, W10, TF, kind, AC, SAL, TS)
    M = np.vstack([dw1[None, :], M2])
    return {"M": M, "M2": M2, "dw1": dw1, "q": q, "hs": hs, "breaks": np.asarray(breaks)}


def constrained(M2: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Monodromy restricted to (34), dw1(t0) = -q @ dw2 (the perturbations with dI = 0)."""
    return M2[:, 1:] - np.outer(M2[:, 0], q)
