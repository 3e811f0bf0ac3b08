"""Floquet multipliers of a recorded cycle: the trajectory plus its exported Jacobians.

Works on any ``Trajectory`` (fmu_drill.numerics.trajectory) recorded with every node (a simulation,
a file, later a run of the FMU): the period comes from ``measure``, the monodromy of the
sampled history map over the last full period from the variational equation along the
recorded nodes (``Trajectory.jacobians`` / ``saltation_matrices`` through
:mod:`.variational`). The multipliers are the eigenvalues; with the constraint (34) the
perturbations keep dI = 0 and exactly one multiplier is trivial (the phase), without it two
(the phase and the invariant I: the continuum of cycles). The same multipliers can be
computed from the discretized history map by finite differences
(:func:`monodromy_finite_difference`), which checks the variational route.
"""

from __future__ import annotations

import math
import time

import numpy as np

from fmu_drill.errors import ParameterError, check_int
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import MethodOptions

from . import variational as V
from .hookspec import AnalyzerInfo, hookimpl
from .problem import AxialProblem
from .result import AnalysisResult, failure

NAME = "floquet"
TRIVIAL_TOL = 1e-6


M_MAX = 20000  # history nodes of the monodromy (a dense (m + 1)^2 matrix)


def check_history_size(p, options) -> None:
    """Refuse, naming tau (or h), a default history map m = tau/h beyond :data:`M_MAX` nodes."""
    h = min(options.h, 0.5 * p.tau)
    if p.tau / h <= M_MAX + 0.5:
        return
    why = (f"the monodromy has one history node per step, tau/h = {p.tau / h:.3g}; at most "
           f"{M_MAX}, or give --m")
    if options.h < MethodOptions.h and p.tau / MethodOptions.h <= M_MAX:
        raise ParameterError("h", options.h, f">= {p.tau / M_MAX:.3g} at tau = {p.tau:g} "
                             f"({why})")
    raise ParameterError("tau", p.tau, f"<= {M_MAX * h:.3g} at h = {h:g} ({why})")


def floquet_from_trajectory(tr, constraint: bool = True, m: int | None = None,
                            period: float | None = None) -> AnalysisResult:
    """Multipliers of the last full cycle of ``tr`` (needs ``record_stride = 1``)."""
    t_start = time.perf_counter()
    p = tr.params
    if tr.record_stride != 1:
        raise ParameterError("trajectory", f"record_stride {tr.record_stride}",
                             "a trajectory with every node recorded (record_stride = 1)")
    h = min(tr.options.h, 0.5 * p.tau)
    if m is None:
        check_history_size(p, tr.options)
    m = check_int("m", m if m is not None else max(8, int(round(p.tau / h))), 8, M_MAX)
    params = p.to_dict()
    opts = dict(tr.options.__dict__, constraint=constraint)
    ms = measure(tr)
    T = ms.period if period is None else float(period)
    if not (ms.bounded and np.isfinite(T)):
        return AnalysisResult(NAME, False, reason="the trajectory has no bounded cycle",
                              params=params, options=opts)
    k0 = int(np.searchsorted(tr.t, tr.t[-1] - T - 1e-9)) - 1
    if k0 < 0 or tr.t[k0] < max(ms.t_settle, 0.0):
        return AnalysisResult(NAME, False, reason="the trajectory is shorter than one settled "
                              "period", params=params, options=opts)
    t0 = float(tr.t[k0])
    mono = V.monodromy(tr, t0, T, m)
    M = V.constrained(mono["M2"], mono["q"]) if constraint else mono["M"]
    mu = np.linalg.eigvals(M)
    mu = mu[np.argsort(-np.abs(mu))]
    settled = bool(ms.period_spread <= 1e-6 * T)
    sel = (tr.t >= t0) & (tr.t <= t0 + T)
    nontrivial = mu[np.abs(mu - 1.0) >= TRIVIAL_TOL]
    diag = {"m": m, "hs": p.tau / m, "t0": t0, "period_spread": ms.period_spread,
            "trivial_multipliers": int(np.sum(np.abs(mu - 1.0) < TRIVIAL_TOL)),
            "multiplier_one_error": float(np.min(np.abs(mu - 1.0))),
            "max_nontrivial_modulus": float(np.abs(nontrivial).max()) if nontrivial.size
            else 0.0, "history_breaks": mono["breaks"].tolist(),
            "invariant": float(tr.invariant0), "time_s": time.perf_counter() - t_start}
    return AnalysisResult(NAME, settled, period=float(T), multipliers=mu,
                          orbit_t=tr.t[sel] - t0, orbit_w1=tr.y[sel, 0].copy(),
                          orbit_w2=tr.y[sel, 1].copy(), diagnostics=diag,
                          reason="" if settled else
                          f"the cycle is not settled (period spread {ms.period_spread:.3g})",
                          params=params, options=opts)


def monodromy_finite_difference(problem: AxialProblem, y: np.ndarray, w1_0: float, T: float,
                                breaks=(), delta: float = 1e-6) -> np.ndarray:
    """Monodromy of the discretized history map (w1(0), w2(theta_i)) -> (w1(T), w2(T+theta_i))
    by central differences of the core integrator (2 (m+2) runs); unconstrained unknowns."""
    from .shooting import run_orbit

    m = y.size - 1
    th = -problem.params.tau + (problem.params.tau / m) * np.arange(m + 1)
    free = AxialProblem(problem.params, problem.options, constraint=False)

    def image(yy, w1):
        tr = run_orbit(free, yy, w1, T, breaks)
        return np.concatenate([[float(tr(T, 0))], tr(T + th)])

    M = np.zeros((m + 2, m + 2))
    for j in range(m + 2):
        e = np.zeros(m + 2)
        e[j] = delta
        plus = image(y + e[1:], w1_0 + e[0])
        minus = image(y - e[1:], w1_0 - e[0])
        M[:, j] = (plus - minus) / (2 * delta)
    return M


@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "Floquet multipliers of a simulated or recorded cycle from "
                         "its exported Jacobians and saltation matrices", True)]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--trajectory", default=None,
                        help="trajectory .npz (from 'axial simulate --out'); default: simulate")
    parser.add_argument("--m", type=int, default=None,
                        help="history nodes m in [8, 20000] (default tau/h)")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    from fmu_drill.numerics.trajectory import Trajectory

    from .shooting import simulate_guess

    path = settings.get("trajectory")
    if path:
        guess = Trajectory.load(path)
    if guess is None:
        if settings.get("m") is None:
            check_history_size(problem.params, problem.options)  # before simulating
        guess = simulate_guess(problem)
    if not isinstance(guess, Trajectory):
        return failure(NAME, "floquet needs a trajectory", problem)
    res = floquet_from_trajectory(guess, problem.constraint, settings.get("m"))
    if not math.isfinite(res.period):
        res.period = math.nan
    return res
