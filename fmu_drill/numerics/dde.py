"""A small general RK4 solver for DDEs with one constant delay, on the shared Hermite history.

    y'(t) = f(t, y(t), y(t - tau)),   y(t) = history(t) for t <= 0

It is the reference the project uses to check the history machinery on problems with known
exact solutions (MODEL.md section 5: y' = -y(t - 1); the relay DDE with a discontinuous
delayed term). Same scheme as the axial kernel: classical RK4 on a global grid, delayed values
from the cubic Hermite interpolant of the nodes, breaking points t_b + k tau propagated
(k <= ``levels``) from t = 0 and from the zero crossings of user event functions (where a
delayed argument makes the right-hand side jump), and one-sided (right/left limit) delayed
evaluations at the ends of a step, so that a jump in the delayed term is never straddled.
Pure Python: meant for small systems and tests; the production kernels are compiled.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import ParameterError, check_positive
from .hermite import hermite_value


@dataclass
class DDESolution:
    """Nodes t, values y (N, d), left/right slopes fm, fp (N, d), with dense output."""

    t: np.ndarray
    y: np.ndarray
    fm: np.ndarray
    fp: np.ndarray
    breaking_points: list

    def __call__(self, s, c: int = 0):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = np.clip(np.searchsorted(self.t, s, side="right") - 1, 0, self.t.size - 2)
        return np.array([hermite_value(self.t[i], self.t[i + 1], self.y[i, c], self.fp[i, c],
                                       self.y[i + 1, c], self.fm[i + 1, c], x)
                         for i, x in zip(k, s, strict=True)])


def solve_dde(f: Callable, tau: float, history: Callable, t_end: float, h: float,
              events: Sequence[Callable] = (), levels: int = 4) -> DDESolution:
    """Integrate on [0, t_end] with nominal step h (<= tau). See the module docstring.

    ``history(t)`` returns y(t) for t <= 0; ``events`` are functions e(y) whose zero crossings
    make the right-hand side jump one delay later.
    """
    tau = check_positive("tau", tau)
    h = check_positive("h", h)
    if h > tau:
        raise ParameterError("h", h, f"in (0, tau = {tau:g}]")
    t_end = check_positive("t_end", t_end)
    nh = max(8, int(np.ceil(tau / h)))
    th = np.linspace(-tau, 0.0, nh + 1)
    yh = np.array([np.atleast_1d(history(x)) for x in th], dtype=float)
    d = 1e-6 * max(1.0, tau)
    fh = np.array([(np.atleast_1d(history(min(x + d, 0.0))) - np.atleast_1d(history(x - d)))
                   / (min(x + d, 0.0) - x + d) for x in th])
    T = list(th)
    Y = list(yh)
    F_left = list(fh)
    F_right = list(fh)
    bps = sorted(k * tau for k in range(1, levels + 1))
    tiny = 1e-12 * max(1.0, t_end)

    def delayed(s, side):
        s = s + side * tiny
        k = max(0, min(bisect.bisect_right(T, s) - 1, len(T) - 2))
        return np.array([hermite_value(T[k], T[k + 1], Y[k][c], F_right[k][c], Y[k + 1][c],
                                       F_left[k + 1][c], s) for c in range(len(Y[0]))])

    y = Y[-1].copy()
    t = 0.0
    F_right[-1] = np.asarray(f(t, y, delayed(t - tau, +1)), dtype=float)
    while t < t_end - tiny:
        te = min((np.floor(t / h + 1e-9) + 1.0) * h, t_end)
        if bps and bps[0] < te - tiny:
            te = bps[0]
        s = te - t
        k1 = F_right[-1]
        yd_half = delayed(t + 0.5 * s - tau, 0)
        k2 = np.asarray(f(t + 0.5 * s, y + 0.5 * s * k1, yd_half), dtype=float)
        k3 = np.asarray(f(t + 0.5 * s, y + 0.5 * s * k2, yd_half), dtype=float)
        k4 = np.asarray(f(te, y + s * k3, delayed(te - tau, -1)), dtype=float)
        y_new = y + s * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        f_left = np.asarray(f(te, y_new, delayed(te - tau, -1)), dtype=float)
        T.append(te)
        Y.append(y_new)
        F_left.append(f_left)
        F_right.append(f_left)
        for ev in events:
            ea, eb = ev(y), ev(y_new)
            if ea * eb < 0 or (eb == 0 and ea != 0):
                k = len(T) - 2
                dim = len(y)

                def g(x, k=k, ev=ev, dim=dim):
                    return ev(np.array([hermite_value(T[k], T[k + 1], Y[k][c], F_right[k][c],
                                                      Y[k + 1][c], F_left[k + 1][c], x)
                                        for c in range(dim)]))

                tc = brentq(g, t, te, xtol=1e-15, rtol=1e-15) if ea * eb < 0 else te
                for lev in range(1, levels + 1):
                    bisect.insort(bps, tc + lev * tau)
        while bps and bps[0] <= te + tiny:
            bps.pop(0)
        t, y = te, y_new
        F_right[-1] = np.asarray(f(t, y, delayed(t - tau, +1)), dtype=float)
    i0 = nh
    return DDESolution(np.array(T[i0:]), np.array(Y[i0:]), np.array(F_left[i0:]),
                       np.array(F_right[i0:]), bps)
