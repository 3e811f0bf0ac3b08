"""Dense delay history: piecewise cubic Hermite interpolation on the integrator's own nodes.

The history is stored as nodes ``T[k]`` with values ``Y[k, :]`` and the left and right
derivatives ``FM[k, :]`` and ``FP[k, :]`` (they differ at events, where the vector field jumps).
Segment ``k`` joins node ``k`` (value, right derivative) to node ``k+1`` (value, left
derivative). A cubic Hermite interpolant has error O(h^4), the order of the classical RK4
integrator that produces the nodes, so the delayed terms do not lower the method's order.

All functions take plain arrays so that numba compiles them; ``lo`` and ``n`` delimit the live
part ``[lo, n)`` of the buffers.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit


@njit(inline=True)
def hermite_weights(th):
    """The cubic Hermite basis at th in [0, 1]: the weights of (y0, h f0, y1, h f1). Also
    evaluated on numpy arrays (its plain-Python source, :func:`hist_sample`)."""
    th2 = th * th
    th3 = th2 * th
    return (2.0 * th3 - 3.0 * th2 + 1.0, th3 - 2.0 * th2 + th, -2.0 * th3 + 3.0 * th2,
            th3 - th2)


@njit
def hermite_value(t0, t1, y0, f0, y1, f1, t):
    """Value at ``t`` of the cubic with values y0, y1 and slopes f0, f1 at t0, t1."""
    h = t1 - t0
    if h <= 0.0:
        return y1
    a, b, c, d = hermite_weights((t - t0) / h)
    return a * y0 + b * h * f0 + c * y1 + d * h * f1


@njit
def hermite_slope(t0, t1, y0, f0, y1, f1, t):
    """Derivative at ``t`` of the same cubic."""
    h = t1 - t0
    if h <= 0.0:
        return f1
    th = (t - t0) / h
    th2 = th * th
    return ((6.0 * th2 - 6.0 * th) * (y0 - y1) / h + (3.0 * th2 - 4.0 * th + 1.0) * f0
            + (3.0 * th2 - 2.0 * th) * f1)


@njit
def hermite_curvature(t0, t1, y0, f0, y1, f1, t):
    """Second derivative at ``t`` of the same cubic."""
    h = t1 - t0
    if h <= 0.0:
        return 0.0
    th = (t - t0) / h
    return ((12.0 * th - 6.0) * (y0 - y1) / (h * h) + ((6.0 * th - 4.0) * f0
            + (6.0 * th - 2.0) * f1) / h)


@njit
def _hermite_antideriv(th, h, y0, f0, y1, f1):
    th2 = th * th
    th3 = th2 * th
    th4 = th3 * th
    return h * ((0.5 * th4 - th3 + th) * y0 + (0.25 * th4 - 2.0 * th3 / 3.0 + 0.5 * th2) * h * f0
                + (-0.5 * th4 + th3) * y1 + (0.25 * th4 - th3 / 3.0) * h * f1)


@njit
def hermite_integral(t0, t1, y0, f0, y1, f1, a, b):
    """Exact integral of the cubic over [a, b] (a, b inside [t0, t1])."""
    h = t1 - t0
    if h <= 0.0:
        return 0.0
    return (_hermite_antideriv((b - t0) / h, h, y0, f0, y1, f1)
            - _hermite_antideriv((a - t0) / h, h, y0, f0, y1, f1))


@njit
def hist_find(T, lo, n, hint, s):
    """Index k in [lo, n-2] of the segment with T[k] <= s <= T[k+1]; -1 if s is outside."""
    if n - lo < 2:
        return -1
    if s < T[lo] - 1e-12 * (1.0 + abs(T[lo])) or s > T[n - 1] + 1e-12 * (1.0 + abs(T[n - 1])):
        return -1
    if lo <= hint < n - 1 and T[hint] <= s <= T[hint + 1]:
        return hint
    if lo <= hint + 1 < n - 1 and T[hint + 1] <= s <= T[hint + 2]:
        return hint + 1
    a = lo
    b = n - 1
    while b - a > 1:
        m = (a + b) // 2
        if T[m] <= s:
            a = m
        else:
            b = m
    return a


@njit
def hist_value(T, Y, FM, FP, k, s, c):
    """Component ``c`` of the interpolant of segment ``k`` at time ``s``."""
    return hermite_value(T[k], T[k + 1], Y[k, c], FP[k, c], Y[k + 1, c], FM[k + 1, c], s)


@njit
def hist_slope(T, Y, FM, FP, k, s, c):
    return hermite_slope(T[k], T[k + 1], Y[k, c], FP[k, c], Y[k + 1, c], FM[k + 1, c], s)


@njit
def hist_integral(T, Y, FM, FP, lo, n, a, b, c):
    """Exact integral over [a, b] of component ``c`` of the history interpolant (a <= b)."""
    if b <= a:
        return 0.0
    k = hist_find(T, lo, n, lo, a)
    if k < 0:
        return 0.0 * a + 1e300
    total = 0.0
    while k < n - 1:
        t0 = T[k]
        t1 = T[k + 1]
        lo_ = a if a > t0 else t0
        hi_ = b if b < t1 else t1
        if hi_ > lo_:
            total += hermite_integral(t0, t1, Y[k, c], FP[k, c], Y[k + 1, c], FM[k + 1, c],
                                      lo_, hi_)
        if t1 >= b:
            break
        k += 1
    return total


# -- one-sided lookups and all columns at once (the variational equations) -----------------
@njit
def hist_find_side(T, n, s, left):
    """Segment k of nodes T[:n] containing s; ``left`` picks T[k] < s <= T[k+1] (the left
    limit at a node written twice, i.e. a jump), else T[k] <= s < T[k+1].

    Times within round-off of a node count as the node: a breaking point t_e + tau minus tau
    must find the side of the jump at t_e that the caller asks for.
    """
    a = 0
    b = n - 1
    tol = 1e-11 * (1.0 + abs(s))
    if left:
        while b - a > 1:
            c = (a + b) // 2
            if T[c] < s - tol:
                a = c
            else:
                b = c
    else:
        while b - a > 1:
            c = (a + b) // 2
            if T[c] <= s + tol:
                a = c
            else:
                b = c
    return a


@njit
def hist_values(T, Y, FM, FP, n, s, left, out):
    """Every column of the interpolant at s (one-sided, :func:`hist_find_side`) into out."""
    k = hist_find_side(T, n, s, left)
    t0 = T[k]
    t1 = T[k + 1]
    for c in range(Y.shape[1]):
        out[c] = hermite_value(t0, t1, Y[k, c], FP[k, c], Y[k + 1, c], FM[k + 1, c], s)


@njit
def hist_integrals(T, Y, FM, FP, n, a, b, out):
    """Every column's exact integral over [a, b] of the interpolant into out."""
    for c in range(Y.shape[1]):
        out[c] = 0.0
    k = hist_find_side(T, n, a, False)
    while k < n - 1:
        t0 = T[k]
        t1 = T[k + 1]
        lo = a if a > t0 else t0
        hi = b if b < t1 else t1
        if hi > lo:
            for c in range(Y.shape[1]):
                out[c] += hermite_integral(t0, t1, Y[k, c], FP[k, c], Y[k + 1, c],
                                           FM[k + 1, c], lo, hi)
        if t1 >= b:
            break
        k += 1


class HermiteHistory:
    """A growing history of array-valued nodes (values, left and right slopes of any shape),
    evaluated with the same cubic Hermite basis (:func:`hermite_weights`): the perturbation
    histories of the coupled Floquet analysis."""

    def __init__(self, cap: int, shape: tuple[int, ...]):
        self.T = np.zeros(cap)
        self.Y = np.zeros((cap, *shape))
        self.FM = np.zeros((cap, *shape))
        self.FP = np.zeros((cap, *shape))
        self.n = 0

    def append(self, t, y, fm, fp) -> None:
        i = self.n
        self.T[i] = t
        self.Y[i] = y
        self.FM[i] = fm
        self.FP[i] = fp
        self.n = i + 1

    def value(self, s: float) -> np.ndarray:
        """The interpolant at s (segments k with T[k] <= s < T[k+1], the end ones outside)."""
        n = self.n
        k = int(np.searchsorted(self.T[:n], s, side="right")) - 1
        k = min(max(k, 0), n - 2)
        h = self.T[k + 1] - self.T[k]
        a, b, c, d = _WEIGHTS_ARRAYS((s - self.T[k]) / h)
        return a * self.Y[k] + b * h * self.FP[k] + c * self.Y[k + 1] + d * h * self.FM[k + 1]


def hist_sample(T, Y, FM, FP, n: int, s, c: int) -> np.ndarray:
    """Column c of the history interpolant at the times s (numpy, vectorised; segments k with
    T[k] <= s < T[k+1], the end ones outside the nodes)."""
    s = np.asarray(s, dtype=float)
    T = T[:n]
    k = np.clip(np.searchsorted(T, s, side="right") - 1, 0, n - 2)
    h = T[k + 1] - T[k]
    a, b, cc, d = _WEIGHTS_ARRAYS((s - T[k]) / h)
    return a * Y[k, c] + b * h * FP[k, c] + cc * Y[k + 1, c] + d * h * FM[k + 1, c]


_WEIGHTS_ARRAYS = getattr(hermite_weights, "py_func", hermite_weights)  # the source, on arrays
