"""The paper's Figs 4, 7, 8 and 9 from the analyzers; each returns the numbers it drew.

Parameters are the paper's (taubar = 4.5, lambda = 10, vbar0 = 1) unless given.
"""

from __future__ import annotations

import numpy as np

from fmu_drill.physics.axial import AxialParams

from .problem import AxialProblem
from .shooting import shoot, simulate_guess

PAPER = AxialParams(4.5, 10.0, 1.0)
# initial data of the coexisting cycles of Figs 7 and 9: w1(0) for the sine history
W1_STARTS = (None, 0.5, 1.5, 3.0, 4.5)
# (with w1(0) <= -1.5 at tau = 3, or -3 at tau = 4.5, I is so negative that the solution ends
# in a sliding equilibrium: no cycle)


def _progress(iterable, on: bool, desc: str):
    if not on:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, desc=desc, leave=False)


def fig4(path: str, params: AxialParams = PAPER, progress: bool = False) -> dict:
    """A limit cycle (shooting with (34)) in the (w1, w2) plane, zones and events."""
    from fmu_drill.plotting import plot_fig4

    res = shoot(AxialProblem(params))
    ev = {}
    w1, w2 = res.orbit_w1, res.orbit_w2
    i_max = int(np.argmax(w2))
    ev["w2 max"] = (w1[i_max], w2[i_max])
    slide = np.flatnonzero(np.isclose(w2, -params.v0, atol=1e-12))
    if slide.size:
        ev["enter sliding"] = (w1[slide[0]], w2[slide[0]])
        ev["leave sliding (w1 = 0)"] = (w1[slide[-1]], w2[slide[-1]])
    plot_fig4(res, ev, path)
    return {"figure": "fig4", "period": res.period, "converged": res.converged,
            **res.extrema(), "sliding_nodes": int(slide.size)}


def coexisting_cycles(params: AxialParams = PAPER, w1_starts=W1_STARTS, progress=False):
    """Settled cycles from different initial data without (34): (w1_0, I, trajectory)."""
    out = []
    for w1_0 in _progress(w1_starts, progress, "cycles"):
        tr = simulate_guess(AxialProblem(params, constraint=w1_0 is None), w1_0=w1_0)
        out.append((w1_0, float(tr.invariant0), tr))
    return out


def fig7(path: str, params: AxialParams = PAPER, progress: bool = False) -> dict:
    """Coexisting cycles from different initial data without the constraint (34); the cycle
    with I = 0 (the solution of (8), the one shooting with (34) finds) is drawn bold."""
    from fmu_drill.numerics.measure import measure
    from fmu_drill.plotting import plot_fig7

    orbits, rows = [], []
    for w1_0, inv, tr in coexisting_cycles(params, progress=progress):
        ms = measure(tr)
        if not np.isfinite(ms.period):
            rows.append({"w1_0": w1_0, "invariant": inv, "period": None})
            continue
        sel = tr.t >= tr.t[-1] - ms.period
        label = f"I = {inv:+.3f}, T = {ms.period:.6f}"
        orbits.append((label, tr.w1[sel], tr.w2[sel], params.lambda_, params.v0,
                       w1_0 is None))
        rows.append({"w1_0": w1_0, "invariant": inv, "period": ms.period,
                     "w1_min": ms.w1_min, "w1_max": ms.w1_max, "w2_max": ms.w2_max})
    plot_fig7(orbits, path, f"Fig 7: coexisting cycles without (34), tau={params.tau:g}, "
              f"lambda={params.lambda_:g}, v0={params.v0:g} (bold: I = 0)")
    return {"figure": "fig7", "cycles": rows}


def fig8(path: str, params: AxialParams = PAPER, progress: bool = False) -> dict:
    """Floquet multipliers from shooting, without and with the constraint (34)."""
    from fmu_drill.plotting import plot_fig8

    free = shoot(AxialProblem(params, constraint=False))
    con = shoot(AxialProblem(params, constraint=True))
    plot_fig8(con.multipliers, free.multipliers, path,
              f"Fig 8: multipliers, tau={params.tau:g}, lambda={params.lambda_:g}, "
              f"v0={params.v0:g}")
    return {"figure": "fig8", "trivial_free": free.trivial_multipliers(),
            "trivial_constrained": con.trivial_multipliers(),
            "largest_free": [[z.real, z.imag] for z in free.multipliers[:4]],
            "largest_constrained": [[z.real, z.imag] for z in con.multipliers[:3]]}


def period_vs_delay(taus, params: AxialParams = PAPER, w1_starts=W1_STARTS, progress=False):
    """Periods (len(w1_starts), len(taus)) of the cycles reached from the sine history with
    w1(0) = w1_starts[i] (None: constraint (34)), refined by shooting (without (34) for the
    others, so each keeps its own invariant I)."""
    T = np.full((len(w1_starts), len(taus)), np.nan)
    jobs = [(i, j) for i in range(len(w1_starts)) for j in range(len(taus))]
    for i, j in _progress(jobs, progress, "shooting"):
        w1_0 = w1_starts[i]
        prob = AxialProblem(AxialParams(float(taus[j]), params.lambda_, params.v0),
                            constraint=w1_0 is None)
        res = shoot(prob, simulate_guess(prob, w1_0=w1_0), svd=False, floquet=False)
        T[i, j] = res.period
    return T


def fig9(path: str, params: AxialParams = PAPER, progress: bool = False,
         taus=None) -> dict:
    """Periods of five cycles against the delay (paper: slope 1)."""
    from fmu_drill.plotting import plot_fig9

    taus = np.arange(3.0, 10.01, 1.0) if taus is None else np.asarray(taus, dtype=float)
    T = period_vs_delay(taus, params, progress=progress)
    labels = ["I = 0 (with (34))" if w is None else f"w1(0) = {w:+g}" for w in W1_STARTS]
    plot_fig9(taus, T, labels, path, f"Fig 9: period against delay, lambda={params.lambda_:g},"
              f" v0={params.v0:g}")
    sel = (taus >= 4.0 - 1e-12) & (taus <= 8.0 + 1e-12)
    slopes = np.diff(T[:, sel], axis=1) / np.diff(taus[sel])
    return {"figure": "fig9", "taus": taus.tolist(), "periods": T.tolist(),
            "max_abs_slope_minus_1_tau_4_to_8": float(np.nanmax(np.abs(slopes - 1.0))),
            "period_minus_tau": (T - taus).tolist()}


__all__ = ["coexisting_cycles", "fig4", "fig7", "fig8", "fig9", "period_vs_delay"]
