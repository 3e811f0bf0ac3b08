"""Describing function (paper section 3.2.1) and harmonic balance with K harmonics.

Eliminating w1 from (27)-(28) gives w2'' = w2(t - tau) - w2(t) + d/dt g(w2). With the ansatz
w2 = b + sum_k (W_k e^{i k theta} + c.c.), theta = omega t, each harmonic k >= 1 balances

    (1 - k^2 omega^2 - e^{-i k omega tau}) W_k = i k omega G_k,                      (HB_k)

G_k the Fourier coefficients of g(w2(theta)). The mean of (28) gives mean(w1) = -G_0, which
does not fix the bias b (the continuum of cycles); the constraint (34), I = 0, gives
mean(w1) = -tau b, hence tau b = G_0                                                (HB_0).

K = 1 with the sign law is the describing function of the paper: with c = (b + v0)/a (a the
amplitude of w2) the first harmonic gives N = -(2 lambda / (pi a)) sqrt(1 - c^2) and omega
from 1 - omega^2 = cos(omega tau) (independent of the amplitude, and of the law for any
single-valued g(w2)) with sin(omega tau) = omega N < 0; then (HB_0) is one equation in c,
which may have no root (the method then reports no solution).

K > 1: a finite Fourier series cannot balance the sliding phase with the single-valued sign
law (Newton on the exact-crossing coefficients converged only for K = 2 at one delay), so
the harmonic balance (module :mod:`.harmonic_balance`, AFT) uses the smoothing (30) for a
'smooth' problem and the projected, Filippov-consistent law for a Filippov problem.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from fmu_drill.errors import ParameterError, check_int, check_positive

from . import harmonic_balance as hb
from .hookspec import AnalyzerInfo, hookimpl
from .problem import AxialProblem
from .result import AnalysisResult, failure

NAME = "dfm"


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


def powers_of_two(K: int) -> list[int]:
    """The continuation sequence 1, 2, 4, ... below K, then K."""
    out = [1]
    while out[-1] * 2 < K:
        out.append(out[-1] * 2)
    return out + ([K] if K > 1 else [])


def hb_law(problem: AxialProblem) -> tuple[str, float]:
    """The friction law of the harmonic balance for the problem's method: the smoothing (30)
    at the problem's eps for 'smooth', the projected (Filippov-consistent) law otherwise."""
    if problem.options.method == "smooth":
        return "smooth", problem.options.eps
    return "projected", math.nan


def run_dfm(problem: AxialProblem, harmonics: int = 1, reference=None, kappa: float = 1e3,
            sweep=None, n_samples: int | None = None, progress=None,
            orbits: dict | None = None) -> AnalysisResult:
    """DFM (harmonics = 1, Filippov or switch problem) or harmonic balance (AFT, module
    :mod:`.harmonic_balance`) with K = ``harmonics``, continued through K = 1, 2, 4, ...

    ``reference``: the true cycle (a converged AnalysisResult of the same problem, e.g. from
    shooting) to report the estimate against; with it diagnostics["error_vs_k"] holds the
    errors of every K of the continuation (and of ``sweep``, extra K values). ``orbits``: a
    dict to fill with {K: (t, w1, w2)} of every converged K (for the figure)."""
    p = problem.params
    K = check_int("harmonics", harmonics, 1, hb.K_MAX)
    kappa = check_positive("kappa", kappa)
    Ks = sorted(set(powers_of_two(K)) | {check_int("harmonics", int(k), 1, hb.K_MAX)
                                          for k in (sweep or ())})
    params, opts = problem.describe()
    if not problem.constraint:
        return failure(NAME, "without the constraint (34) the bias b is free (a continuum): "
                       "the balance of the mean is 0 = 0", problem)
    d = describing_function(p)
    classic = K == 1 and problem.options.method != "smooth" and not sweep
    diag = {"harmonics": K}
    if "none" in d:
        r = failure(NAME, "no solution: " + d["none"], problem, **diag)
        _compare(r, reference, None)
        return r
    if classic:
        sol = {"b": d["b"], "W": np.array([d["a"] / 2], dtype=complex), "omega": d["omega"],
               "residual": 0.0}
    else:
        law, eps = hb_law(problem)
        diag.update({"law": law, "eps": eps if law == "smooth" else None,
                     "kappa": kappa if law == "projected" else None})
        spec = hb.reference_spectrum(reference) if _usable(reference) else None
        guess = None if spec is None else (spec["C2"][0].real, spec["C2"][1:],
                                           2 * math.pi / spec["T"])
        sols = hb.harmonic_balance(p, Ks, (d["b"], np.array([d["a"] / 2]), d["omega"]), law,
                                   eps if law == "smooth" else 10.0, kappa, n_samples,
                                   progress=progress, spectrum=guess)
        rows = []
        for s in sols:
            row = {"K": s["K"], "converged": bool(s["converged"]), "reason": s["reason"],
                   "start": s.get("start", "")}
            if s["converged"]:
                row.update({"N": s["N"], "residual": s["residual"], "tail": s["tail"],
                            "period": 2 * math.pi / s["omega"]})
                if spec is not None:
                    row.update(hb.orbit_errors(p, s, spec))
                if orbits is not None:
                    orbits[s["K"]] = hb.sample_orbit(p, s, 512)
            rows.append(row)
        diag["error_vs_k"] = rows
        sol = next(s for s in sols if s["K"] == K)
        if not sol["converged"]:
            r = failure(NAME, "harmonic balance: " + sol["reason"], problem, **diag)
            _compare(r, reference, None)
            return r
    t, w1, w2 = hb.sample_orbit(p, sol)
    diag.update({"omega": float(sol["omega"]), "bias_w2": float(sol["b"]),
                 "amplitude_w2": 0.5 * float(w2.max() - w2.min()),
                 "first_harmonic_amplitude": 2 * abs(sol["W"][0]),
                 "residual": sol.get("residual", 0.0)})
    r = AnalysisResult(NAME, True, period=2 * math.pi / sol["omega"], orbit_t=t, orbit_w1=w1,
                       orbit_w2=w2, diagnostics=diag, params=params, options=opts)
    _compare(r, reference, diag)
    return r


def _usable(ref) -> bool:
    return ref is not None and ref.converged and ref.orbit_t.size > 8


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
        k: float(abs(est[k] - true[k]) / max(abs(true[k]), 1e-300)) for k in est}


@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "describing function (bias + first harmonic) or harmonic "
                         "balance (AFT) with K harmonics; errors against the true cycle", False)]


def _k_list(text: str) -> list[int]:
    try:
        return [int(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise ParameterError("sweep", text, "comma-separated integers, e.g. 1,2,4,8") from None


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--harmonics", type=int, default=1,
                        help=f"number of harmonics K in [1, {hb.K_MAX}] (1 = the paper's DFM; "
                        "K > 1: harmonic balance, smoothing (30) with --method smooth --eps, "
                        "else the projected Filippov-consistent law)")
    parser.add_argument("--kappa", type=float, default=1e3,
                        help="rate kappa > 0 of the projected law (Filippov problems; 1e3)")
    parser.add_argument("--sweep", type=_k_list, default=None,
                        help="extra K values for the error-vs-K table, e.g. 1,2,4,...,64")
    parser.add_argument("--samples", type=int, default=None,
                        help="time samples N >= 4K of the AFT (default max(8K, 256))")
    parser.add_argument("--hb-figure", dest="hb_figure", default=None,
                        help="write the error-vs-K figure (log-log, and orbits) to this PNG")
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
    samples = settings.get("samples")
    if samples is not None:
        check_int("samples", samples, 4, 1 << 16)
    fig = settings.get("hb_figure")
    orbits = {} if fig else None
    res = run_dfm(problem, settings.get("harmonics", 1), ref, settings.get("kappa", 1e3),
                  settings.get("sweep"), samples, orbits=orbits)
    if fig:
        from fmu_drill.plotting import plot_hb_error

        plot_hb_error(res, orbits, ref, fig)
    return res
