"""Describing function (paper section 3.2.1) and harmonic balance with K harmonics.

Eliminating w1 from (27)-(28) gives w2'' = w2(t - tau) - w2(t) + d/dt g(w2). With the ansatz
w2 = b + sum_k (W_k e^{i k theta} + c.c.), theta = omega t, each harmonic k >= 1 balances

    (1 - k^2 omega^2 - e^{-i k omega tau}) W_k = i k omega G_k,                      (HB_k)

G_k the Fourier coefficients of g(w2(theta)) = lambda [w2 < -v0], computed exactly from the
crossings of w2 = -v0. The mean of (28) gives mean(w1) = -G_0, which does not fix the bias b
(the continuum of cycles); the constraint (34), I = 0, gives mean(w1) = -tau b, hence

    tau b = G_0.                                                                  (HB_0)

K = 1 is the describing function of the paper: with c = (b + v0)/a (a = 2|W_1|, the
amplitude of w2) the first harmonic gives N = -(2 lambda / (pi a)) sqrt(1 - c^2) and
omega from 1 - omega^2 = cos(omega tau) (independent of the amplitude) with
sin(omega tau) = omega N < 0; then (HB_0) is one equation in c, which may have no root:
then the method finds no solution although a cycle exists. K > 1 is solved by Newton-type
iteration (scipy ``root``), continued from K - 1, with the phase fixed by Im W_1 = 0.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, root

from fmu_drill.errors import ParameterError, check_int

from .hookspec import AnalyzerInfo, hookimpl
from .problem import AxialProblem
from .result import AnalysisResult, failure

NAME = "dfm"
N_THETA = 4096  # samples of one period used to locate the crossings of Sigma


def dfm_frequencies(tau: float) -> np.ndarray:
    """Roots omega in (0, sqrt 2] of 1 - omega^2 = cos(omega tau) with sin(omega tau) < 0."""
    w = np.linspace(1e-6, math.sqrt(2.0), 20001)
    f = 1.0 - w * w - np.cos(w * tau)
    out = []
    for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
        r = brentq(lambda x: 1.0 - x * x - math.cos(x * tau), w[i], w[i + 1], xtol=1e-15)
        if math.sin(r * tau) < 0:
            out.append(r)
    return np.asarray(out)


def describing_function(p) -> dict:
    """First-harmonic-plus-bias estimate (K = 1). Returns omega, b, a, c or ``none``: why not."""
    for omega in dfm_frequencies(p.tau):  # lowest first: the fundamental
        N = math.sin(omega * p.tau) / omega
        kappa = -math.pi * N / (2.0 * p.lambda_)

        def F(c, kappa=kappa):
            return (p.tau * (c * math.sqrt(1 - c * c) / kappa - p.v0)
                    - p.lambda_ * math.acos(c) / math.pi)

        cs = np.linspace(-1 + 1e-12, 1 - 1e-12, 4001)
        vals = np.array([F(c) for c in cs])
        idx = np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)
        if idx.size:
            c = brentq(F, cs[idx[-1]], cs[idx[-1] + 1], xtol=1e-15)
            a = math.sqrt(1 - c * c) / kappa
            return {"omega": omega, "a": a, "b": a * c - p.v0, "c": c, "roots": int(idx.size)}
    return {"none": "the bias equation tau b = G_0 has no root for any DF frequency "
            f"(frequencies tried: {dfm_frequencies(p.tau).round(6).tolist()})"}


def _w2(theta, b, W):
    k = np.arange(1, W.size + 1)
    return b + 2.0 * np.real(np.exp(1j * np.outer(theta, k)) @ W)


def _friction_coeffs(b, W, p, K):
    """G_0..G_K of lambda [w2 < -v0] over one period, from the located crossings."""
    th = np.linspace(0.0, 2 * math.pi, N_THETA + 1)
    r = _w2(th, b, W) + p.v0
    idx = np.flatnonzero(np.sign(r[:-1]) != np.sign(r[1:]))
    cross = []
    for i in idx:
        if r[i] == 0.0:
            cross.append(th[i])
            continue
        cross.append(brentq(lambda x: float(_w2(np.array([x]), b, W)[0]) + p.v0, th[i],
                            th[i + 1], xtol=1e-14))
    edges = np.concatenate([[0.0], cross, [2 * math.pi]])
    mids = 0.5 * (edges[:-1] + edges[1:])
    on = _w2(mids, b, W) + p.v0 < 0
    k = np.arange(K + 1)
    G = np.zeros(K + 1, dtype=complex)
    for (lo, hi), o in zip(zip(edges[:-1], edges[1:], strict=True), on, strict=True):
        if not o:
            continue
        G[0] += (hi - lo)
        kk = k[1:]
        G[1:] += (np.exp(-1j * kk * hi) - np.exp(-1j * kk * lo)) / (-1j * kk)
    return p.lambda_ * G / (2 * math.pi)


def harmonic_balance(p, K: int, start: tuple | None = None) -> dict:
    """Solve (HB_0), (HB_1..K) for (b, W_1..W_K, omega); ``start`` = (b, W, omega)."""
    if start is None:
        d = describing_function(p)
        if "none" in d:
            return d
        start = (d["b"], np.array([d["a"] / 2]), d["omega"])
    b0, W0, om0 = start
    W0 = np.concatenate([W0, np.zeros(max(0, K - W0.size), dtype=complex)])[:K]

    def pack(b, W, om):
        rest = np.column_stack([W[1:].real, W[1:].imag]).ravel()
        return np.concatenate([[b, math.log(max(W[0].real, 1e-300))], rest, [om]])

    def unpack(x):
        W = np.zeros(K, dtype=complex)
        W[0] = math.exp(min(x[1], 50.0))  # log keeps W_1 > 0: no collapse onto w2 = 0
        if K > 1:
            W[1:] = x[2:-1:2] + 1j * x[3:-1:2]
        return x[0], W, x[-1]

    def F(x):
        b, W, om = unpack(x)
        G = _friction_coeffs(b, W, p, K)
        k = np.arange(1, K + 1)
        R = (1 - k**2 * om**2 - np.exp(-1j * k * om * p.tau)) * W - 1j * k * om * G[1:]
        out = np.concatenate([[p.tau * b - G[0].real], np.column_stack([R.real, R.imag]).ravel()])
        return out

    sol = root(F, pack(b0, W0.astype(complex), om0), method="hybr", options={"xtol": 1e-12})
    b, W, om = unpack(sol.x)
    res = float(np.abs(F(sol.x)).max())
    if not sol.success or res > 1e-8 or om <= 0:
        return {"none": f"harmonic balance K={K} did not converge ({sol.message.strip()}, "
                f"residual {res:.3g})", "b": b, "W": W, "omega": om, "residual": res}
    return {"b": b, "W": W, "omega": om, "residual": res, "nfev": int(sol.nfev)}


def _estimate(p, b, W, omega):
    T = 2 * math.pi / omega
    th = np.linspace(0, 2 * math.pi, 1024, endpoint=False)
    w2 = _w2(th, b, W)
    k = np.arange(1, W.size + 1)
    # w1 from (27) harmonic by harmonic, mean -tau b from (34)
    W1 = (np.exp(-1j * k * omega * p.tau) - 1.0) * W / (1j * k * omega)
    w1 = -p.tau * b + 2.0 * np.real(np.exp(1j * np.outer(th, k)) @ W1)
    return T, th / omega, w1, w2


def run_dfm(problem: AxialProblem, harmonics: int = 1, reference=None) -> AnalysisResult:
    """DFM (harmonics = 1) or harmonic balance; ``reference``: the true cycle (a converged
    AnalysisResult, e.g. from shooting) to report the estimate against."""
    p = problem.params
    K = check_int("harmonics", harmonics, 1, 200)
    params, opts = problem.describe()
    if not problem.constraint:
        return failure(NAME, "without the constraint (34) the bias b is free (a continuum): "
                       "the balance of the mean is 0 = 0", problem)
    sol = describing_function(p)
    if "none" not in sol:
        sol = {"b": sol["b"], "W": np.array([sol["a"] / 2], dtype=complex),
               "omega": sol["omega"]}
        for k in range(2, K + 1):
            nxt = harmonic_balance(p, k, (sol["b"], sol["W"], sol["omega"]))
            if "none" in nxt:
                sol = nxt
                break
            sol = nxt
    diag = {"harmonics": K}
    if "none" in sol:
        r = failure(NAME, "no solution: " + sol["none"], problem, **diag)
        _compare(r, reference, None)
        return r
    T, t, w1, w2 = _estimate(p, sol["b"], sol["W"], sol["omega"])
    diag.update({"omega": sol["omega"], "bias_w2": sol["b"],
                 "amplitude_w2": 0.5 * float(w2.max() - w2.min()),
                 "first_harmonic_amplitude": 2 * abs(sol["W"][0]),
                 "residual": sol.get("residual", 0.0)})
    r = AnalysisResult(NAME, True, period=T, orbit_t=t, orbit_w1=w1, orbit_w2=w2,
                       diagnostics=diag, params=params, options=opts)
    _compare(r, reference, diag)
    return r


def cycle_measures(res: AnalysisResult) -> dict:
    """Period, time-mean and half range of w2 of an orbit over one period."""
    t, w2 = res.orbit_t, res.orbit_w2
    mean = float(np.trapezoid(w2, t) / (t[-1] - t[0]))
    return {"period": res.period, "omega": 2 * math.pi / res.period, "mean_w2": mean,
            "amplitude_w2": 0.5 * float(w2.max() - w2.min())}


def _compare(r: AnalysisResult, reference, diag) -> None:
    if reference is None or not reference.converged:
        return
    true = cycle_measures(reference)
    r.diagnostics["true_cycle"] = true
    if diag is None:
        return
    est = {"omega": diag["omega"], "mean_w2": diag["bias_w2"],
           "amplitude_w2": diag["amplitude_w2"]}
    r.diagnostics["estimate"] = est
    r.diagnostics["relative_error"] = {
        k: abs(est[k] - true[k]) / max(abs(true[k]), 1e-300) for k in est}


@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "describing function (bias + first harmonic) or harmonic "
                         "balance with K harmonics; compared with the true cycle", False)]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--harmonics", type=int, default=1,
                        help="number of harmonics K in [1, 200] (1 = the paper's DFM)")
    parser.add_argument("--no-reference", dest="reference", action="store_false",
                        help="do not compute the true cycle by shooting for comparison")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    ref = guess
    if settings.get("reference", True) and ref is None:
        from .shooting import shoot

        ref = shoot(AxialProblem(problem.params, problem.options, True), svd=False,
                    floquet=False)
    if ref is not None and not isinstance(ref, AnalysisResult):
        raise ParameterError("guess", type(ref).__name__, "an AnalysisResult (the true cycle)")
    return run_dfm(problem, settings.get("harmonics", 1), ref)
