"""Illinois (modified regula falsi) bracketing, shared by the kernels' event location.

The caller owns the loop because the function evaluation (a full RK4 step of the kernel's
own mode, then an event function) differs per kernel; these two pieces are the method.
"""

from __future__ import annotations

from ..jit import njit


@njit
def illinois_point(sa, ea, sb, eb):
    """Next trial in the bracket (sa, sb) with ea > 0 >= eb (falls back to bisection)."""
    sc = sb - eb * (sb - sa) / (eb - ea)
    if not (sa < sc < sb):
        sc = 0.5 * (sa + sb)
    return sc


@njit
def illinois_update(sa, ea, sb, eb, sc, ec, side):
    """New bracket (sa, ea, sb, eb, side) after the trial (sc, ec): the end that is kept
    twice in a row has its function value halved (the Illinois modification)."""
    if ec <= 0.0:
        if side == -1:
            ea *= 0.5
        return sa, ea, sc, ec, -1
    if side == 1:
        eb *= 0.5
    return sc, ec, sb, eb, 1
