"""Measurements on an axial trajectory: period, extrema, sliding fraction, boundedness.

The period is measured on a Poincare section (upward crossings of w2 = c, located on the
dense Hermite output by bisection), checked over several cycles: a signal's fundamental
period, not an FFT peak (MODEL.md section 2).

On a trajectory that keeps only a trailing window of a long run (``Trajectory.window``), the
settled part is the part of [settle t_end, t_end] inside the window; on a complete one it is
exactly [settle t_end, t_end]. Only the last few section crossings are located on the dense
output, so the cost is linear in the number of kept nodes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from . import axial_model as K
from .trajectory import Trajectory


@dataclass
class AxialMeasures:
    """Measures over the settled part [t_settle, t_end] of a trajectory (dimensionless)."""

    period: float  # mean of the last section intervals (nan if none)
    period_spread: float  # max deviation of the last intervals from their mean
    cycles: int  # section intervals used
    w1_min: float
    w1_max: float
    w2_min: float
    w2_max: float
    sliding_fraction: float  # time fraction in sliding (Filippov) or the stick band (switch)
    bounded: bool
    growth_ratio: float  # amplitude of the last window over the one before
    t_settle: float

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in asdict(self).items()}


def section_crossings(tr: Trajectory, level: float, t_min: float = 0.0,
                      last: int | None = None) -> np.ndarray:
    """Times of the upward crossings of w2 = level after t_min (located on the dense output);
    ``last``: only the last ``last`` of them."""
    w2 = tr.w2
    idx = np.nonzero((w2[:-1] < level) & (w2[1:] >= level) & (tr.t[:-1] >= t_min))[0]
    idx = idx[tr.t[idx + 1] > tr.t[idx]]
    if last is not None:
        idx = idx[-last:] if last > 0 else idx[:0]
    out = []
    for k in idx:
        a, b = tr.t[k], tr.t[k + 1]
        if b <= a:
            continue
        fa = float(tr(a) - level)
        fb = float(tr(b) - level)
        if fa == 0.0:
            out.append(a)
        elif fa * fb < 0:
            out.append(brentq(lambda s: float(tr(s)) - level, a, b, xtol=1e-14, rtol=1e-15))
        else:
            out.append(b)
    return np.asarray(out)


def dense_extremum(tr: Trajectory, component: int, sel: np.ndarray, sign: float) -> float:
    """Max (sign=+1) or min (sign=-1) of a component over the selected nodes, refined on the
    dense output around the extreme node (node values alone carry an O(h^2) phase error)."""
    idx = np.flatnonzero(sel)
    v = tr.y[idx, component]
    k = idx[np.argmax(sign * v)]
    best = sign * tr.y[k, component]
    lo, hi = tr.t[max(k - 1, idx[0])], tr.t[min(k + 1, idx[-1])]
    if hi > lo:
        r = minimize_scalar(lambda s: -sign * float(tr(s, component)), bounds=(lo, hi),
                            method="bounded", options={"xatol": 1e-12})
        best = max(best, -r.fun)
    return float(sign * best)


def measure(tr: Trajectory, settle: float = 0.5, n_cycles: int = 6) -> AxialMeasures:
    """Measures over the last ``1 - settle`` fraction of the run (inside the kept window)."""
    t_end = tr.t[-1]
    t_w = 0.0 if tr.complete else tr.t_start
    t_set = max(settle * t_end, t_w)
    sel = tr.t >= t_set
    w2 = tr.w2[sel]
    level = 0.5 * (w2.min() + w2.max())
    w2_all = tr.w2
    n_cross = int(np.count_nonzero((w2_all[:-1] < level) & (w2_all[1:] >= level)
                                   & (tr.t[:-1] >= t_set) & (tr.t[1:] > tr.t[:-1])))
    crossings = section_crossings(tr, level, t_set, last=n_cycles + 1)
    d = np.diff(crossings)
    n_int = max(n_cross - 1, 0)
    if d.size >= 1:
        last = d[-n_cycles:]
        period = float(last.mean())
        spread = float(np.abs(last - period).max())
    else:
        period, spread = float("nan"), float("nan")
    dur = np.diff(tr.t)
    mid = tr.t[:-1] >= t_set
    stuck = np.isin(tr.mode[:-1], (K.SLIDE, K.STICK))
    total = dur[mid].sum()
    frac = float(dur[mid & stuck].sum() / total) if total > 0 else 0.0
    # growth: amplitude of w2 over the last quarter against the quarter before
    q = min(t_end * 0.25, (t_end - t_w) * 0.5)  # t_end/4 on a complete record
    late = tr.t >= t_end - q
    prev = (tr.t >= t_end - 2 * q) & ~late
    amp = np.ptp(tr.w2[late]) if late.sum() > 1 else 0.0
    amp0 = np.ptp(tr.w2[prev]) if prev.sum() > 1 else 0.0
    growth = float(amp / amp0) if amp0 > 0 else float("nan")
    bounded = bool(tr.bounded and not (np.isfinite(growth) and growth > 1.05 and amp > 1.0))
    ext = [dense_extremum(tr, c, sel, sg) for c in (0, 1) for sg in (-1.0, 1.0)]
    return AxialMeasures(period, spread, int(min(n_int, n_cycles)), *ext, frac, bounded,
                         growth, float(t_set))
