"""The decoupled axial equation (27)-(28) of MODEL.md section 3 as a model of the engine.

    w1' = w2(t - tau) - w2(t)                                   (27)
    w2' = w1 + g(w2),   g(w2) = (lambda/2) (1 - sign(w2 + v0))  (28)

The engine (:mod:`.stepper`) steps it; this module says what is particular to (27)-(28), for
the three friction treatments (``METHOD_*`` of :mod:`fmu_drill.physics.friction`). The modes,
the parameter layout and the vector field of each mode (``field``) are defined once, in
:mod:`fmu_drill.physics.axial` (with the zones, Jacobians and saltation matrices).

* ``w1`` is advanced by the exact integral of (27) over the Hermite interpolants of the delayed
  and current ``w2`` (:func:`finish`), so the discrete invariant ``I = w1 + int_{t-tau}^{t} w2``
  is conserved to round-off in every mode and every method, and the local error stays O(h^5)
  (the interpolants are fourth order): the method keeps order 4.
* Sliding (Filippov) and the stick band of the switch model are integrated in closed form:
  ``w2 = -v0`` (resp. ``-v0 + r0 exp(-s/tau_s)``), ``w1`` by the exact integral.
* The delay is constant: breaking points are *known* times ``t_e + k tau`` (k = 1 ..
  ``N_BP_LEVELS``) that the grid steps on exactly.
* Events on a w2 surface (Sigma, the band's edges) snap w2 onto it at the event.

State y = (w1, w2), derivatives f = (w1', w2'), aux = (w2(t - tau),) at the point evaluated.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from ..jit import njit
from ..physics.axial import (  # noqa: F401 (re-exported: the model's modes and P layout)
    BANDDOWN,
    BANDUP,
    MODE_NAMES,
    P_BOUND,
    P_EPS,
    P_ETA,
    P_H,
    P_LAM,
    P_TAU,
    P_TAUS,
    P_V0,
    SLIDE,
    SMOOTH,
    STICK,
    VMINUS,
    VPLUS,
    AxialMode,
    friction,
)
from ..physics.axial import field as axial_field
from ..physics.friction import METHOD_FILIPPOV, METHOD_SMOOTH, METHOD_SWITCH  # noqa: F401
from . import stepper
from .hermite import hist_find, hist_integral, hist_value
from .stepper import (  # noqa: F401 (re-exported: the engine's header and statuses)
    S_BPDROP,
    S_BPHIT,
    S_BPL,
    S_HINT,
    S_METHOD,
    S_MODE,
    S_N,
    S_NBP,
    S_NEV,
    S_NEVTOTAL,
    S_NREC,
    S_SINCE,
    S_STEPS,
    S_STRIDE,
    S_ZENO,
    ST_DONE,
    ST_EV_FULL,
    ST_HIST_FULL,
    ST_NO_HISTORY,
    ST_OUT_FULL,
    ST_UNBOUNDED,
    ST_ZENO,
)

NC = 2  # history columns: w1, w2
N_BP = 256
N_BP_LEVELS = 3
FS_BP = 0  # no model slots in FS: the queue starts at 0
MAX_EVENTS = 3
KNOWN_BP = True  # constant delay: breaking points at known times
BREAKING_POINTS = True
GRAZING = False  # an event function that starts on its surface fires at the node
EVENT_ALWAYS = False  # an event that keeps the mode is not an event
PUSH_BP_AT_NODE_SWITCH = False
RECORD_BP_NODES = True  # every node is recorded (the variational equation needs them all)

OUT_COLS = 8  # t, w1, w2, fm1, fm2, fp1, fp2, mode
EV_COLS = 7  # t, from, to, w1, w2, w2(t - tau), event index


@njit(inline=True)
def delayed(HT, HY, HFM, HFP, S, s):
    """w2(s) on the history (nan outside it); the segment index is kept in S[S_HINT]."""
    n = S[S_N]
    k = hist_find(HT, np.int64(0), n, S[S_HINT], s)
    if k < 0:
        return math.nan
    S[S_HINT] = k
    return hist_value(HT, HY, HFM, HFP, k, s, np.int64(1))


# -- the model's state algebra and field ----------------------------------------------------
@njit(inline=True)
def node(HT, HY, HFM, HFP, S, FS, P):
    n = S[S_N] - 1
    return HT[n], (HY[n, 0], HY[n, 1]), (HFP[n, 0], HFP[n, 1]), (0.0,)


@njit(inline=True)
def axpy(y, a, k):
    return y[0] + a * k[0], y[1] + a * k[1]


@njit(inline=True)
def combine(y, s, k1, k2, k3, k4):
    """RK4's combination for w2 (w1 is replaced by the exact integral in :func:`finish`)."""
    return y[0], y[1] + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]) / 6.0


@njit(inline=True)
def zero_f(f):
    return 0.0, 0.0


field = axial_field  # (27)-(28) of one mode: (w1', w2') from (w1, w2, w2(t - tau))


@njit(inline=True)
def rhs(mode, t, y, a_prev, same_time, HT, HY, HFM, HFP, S, FS, P):
    """(w1', w2') of (27)-(28) at the stage (t, y); the delayed w2 is looked up once per
    stage time (``same_time``: the previous stage's)."""
    wd = a_prev[0] if same_time else delayed(HT, HY, HFM, HFP, S, t - P[P_TAU])
    return axial_field(mode, y[0], y[1], wd, P), (wd,)


@njit(inline=True)
def snap_target(mode, method, j, P):
    """(snap?, value) of w2 at event j of the mode (events on a w2 surface are snapped)."""
    v0 = P[P_V0]
    eta = P[P_ETA] if method == METHOD_SWITCH else 0.0
    if mode == VPLUS:
        return True, -v0 + eta
    if mode == VMINUS:
        return True, -v0 - eta
    if mode == BANDUP or mode == BANDDOWN:
        if j == 0:
            return True, (-v0 + eta) if mode == BANDUP else (-v0 - eta)
        if j == 2:
            return True, (-v0 - eta) if mode == BANDUP else (-v0 + eta)
    return False, 0.0


@njit(inline=True)
def _exact_w1(mode, s, t, w1, w2, k1b, w2e, a, b, HT, HY, HFM, HFP, S, P):
    """w1 at the step end by the exact integral of (27) over the Hermite interpolants, and
    the end derivatives (module docstring); a = 1 for RK4 modes, 0 for the closed forms."""
    tau = P[P_TAU]
    if a == 1.0:
        b = friction(mode, w2e, P)
    D = hist_integral(HT, HY, HFM, HFP, np.int64(0), S[S_N], t - tau, t + s - tau, np.int64(1))
    w1e = (w1 + D - 0.5 * s * (w2 + w2e) - s * s * (k1b - b) / 12.0) / (1.0 - a * s * s / 12.0)
    return w1e


@njit(inline=True)
def finish(mode, s, et, t, y0, f0, ye, a4, HT, HY, HFM, HFP, S, FS, P):
    """End of an RK4 step: w2 snapped onto the event's surface (``et``), w1 exact."""
    w2e = ye[1]
    if et >= 0:
        snap, val = snap_target(mode, S[stepper.S_METHOD], et, P)
        if snap:
            w2e = val
    w1e = _exact_w1(mode, s, t, y0[0], y0[1], f0[1], w2e, 1.0, 0.0, HT, HY, HFM, HFP, S, P)
    wd = a4[0]
    return (w1e, w2e), axial_field(mode, w1e, w2e, wd, P), (wd,)


@njit(inline=True)
def closed(mode):
    return mode == SLIDE or mode == STICK


@njit(inline=True)
def closed_step(mode, s, et, t, y0, f0, a0, HT, HY, HFM, HFP, S, FS, P):
    """Sliding (w2 = -v0) and the stick band (w2 + v0 decays with tau_s) in closed form."""
    v0 = P[P_V0]
    w2 = y0[1]
    if mode == SLIDE:
        w2e = -v0
        b = 0.0
    else:
        w2e = -v0 + (w2 + v0) * math.exp(-s / P[P_TAUS])
        b = -(w2e + v0) / P[P_TAUS]
    w1e = _exact_w1(mode, s, t, y0[0], w2, f0[1], w2e, 0.0, b, HT, HY, HFM, HFP, S, P)
    wd = delayed(HT, HY, HFM, HFP, S, t + s - P[P_TAU])
    return (w1e, w2e), axial_field(mode, w1e, w2e, wd, P), (wd,)


@njit(inline=True)
def valid(aux):
    return True


@njit(inline=True)
def too_long(aux):
    return False


@njit(inline=True)
def check(r, P):
    w1e, w2e = r[0]
    bound = P[P_BOUND]
    if not (abs(w1e) < bound and abs(w2e) < bound):
        if math.isfinite(w1e) and math.isfinite(w2e):
            return ST_UNBOUNDED
        return ST_NO_HISTORY if math.isnan(w1e) or math.isnan(w2e) else ST_UNBOUNDED
    return ST_DONE


@njit(inline=True)
def max_step(mode, method, t, y, f, aux, HT, HY, HFM, HFP, S, FS, P):
    """Mode-specific limit of the step: the band's relaxation time; for the smoothed law the
    stability interval of explicit RK4 (1.5 / stiffness) and the boundary layer |w2 + v0| ~
    1/eps (move by at most 20 % of the distance to it per step)."""
    w2 = y[1]
    lim = math.inf
    if mode == STICK and abs(w2 + P[P_V0]) > 1e-15 * (1.0 + P[P_V0]):
        lim = P[P_TAUS]
    if mode == SMOOTH:
        eps = P[P_EPS]
        r = eps * (w2 + P[P_V0])
        stiff = 1.0 + P[P_LAM] * eps / (math.pi * (1.0 + r * r))
        lim = 1.5 / stiff
        f2 = abs(f[1])
        if f2 > 0.0:
            lim = min(lim, 0.2 * (abs(w2 + P[P_V0]) + 1.0 / eps) / f2)
    return lim


# -- events ---------------------------------------------------------------------------------
@njit(inline=True)
def n_events(mode, method):
    if method == METHOD_SMOOTH:
        return 0
    if mode == VPLUS or mode == VMINUS:
        return 1
    if mode == SLIDE or mode == STICK:
        return 2
    return 3


@njit(inline=True)
def mode_event(mode, method, j, P):
    """Event j of the mode (its index: the events of a mode are numbered), -1 past the last."""
    return j if j < n_events(mode, method) else -1


@njit(inline=True)
def event_value(et, mode, method, y, f, aux, P):
    """Event function et of the mode; an event happens where it falls from > 0 to <= 0."""
    w1 = y[0]
    lam = P[P_LAM]
    r = y[1] + P[P_V0]
    eta = P[P_ETA] if method == METHOD_SWITCH else 0.0
    if mode == VPLUS:
        return r - eta
    if mode == VMINUS:
        return -r - eta
    if mode == SLIDE or mode == STICK:
        return -w1 if et == 0 else w1 + lam
    if mode == BANDUP:
        if et == 0:
            return eta - r
        if et == 1:
            return w1
        return r + eta
    if mode == BANDDOWN:
        if et == 0:
            return r + eta
        if et == 1:
            return -(w1 + lam)
        return eta - r
    return 1.0


@njit(inline=True)
def event_tol(P):
    return 1e-13 * (1.0 + P[P_LAM] + P[P_V0])


@njit
def decide_on_sigma(method, w1, w2d, P):
    """Mode taken on Sigma (Filippov) or on entering the stick band (switch model).

    Zones of MODEL.md section 3: w1 < -lambda (T-) continues into V-, w1 > 0 (T+) into V+,
    -lambda < w1 < 0 (U) slides/sticks. On a zone boundary the sign of w1' = w2d + v0 decides.
    """
    lam = P[P_LAM]
    grow = w2d + P[P_V0]
    if w1 > 0.0 or (w1 == 0.0 and grow > 0.0):
        return BANDUP if method == METHOD_SWITCH else VPLUS
    if w1 < -lam or (w1 == -lam and grow < 0.0):
        return BANDDOWN if method == METHOD_SWITCH else VMINUS
    return STICK if method == METHOD_SWITCH else SLIDE


@njit
def next_mode(mode, method, j, w1, w2d, P):
    if mode == VPLUS or mode == VMINUS:
        return decide_on_sigma(method, w1, w2d, P)
    if mode == SLIDE:
        return VPLUS if j == 0 else VMINUS
    if mode == STICK:
        return BANDUP if j == 0 else BANDDOWN
    if mode == BANDUP:
        return VPLUS if j == 0 else (STICK if j == 1 else VMINUS)
    if mode == BANDDOWN:
        return VMINUS if j == 0 else (STICK if j == 1 else VPLUS)
    return mode


@njit
def initial_mode(method, w1, w2, w2d, P):
    """Mode at t = 0 from the state and the delayed value."""
    r = w2 + P[P_V0]
    if method == METHOD_SMOOTH:
        return SMOOTH
    eta = P[P_ETA] if method == METHOD_SWITCH else 0.0
    if r > eta:
        return VPLUS
    if r < -eta:
        return VMINUS
    if method == METHOD_FILIPPOV:
        if r != 0.0:
            return VPLUS if r > 0.0 else VMINUS
        return decide_on_sigma(method, w1, w2d, P)
    return decide_on_sigma(method, w1, w2d, P)


@njit(inline=True)
def switch_changes(et, mode, method, y, f, aux, P):
    return True  # (not used: GRAZING is False)


@njit(inline=True)
def transition(et, mode, method, t, y, f, aux, HT, HY, HFM, HFP, S, FS, P):
    """(new mode, state and right derivatives) after event et at (t, y)."""
    wdn = delayed(HT, HY, HFM, HFP, S, t - P[P_TAU])
    new = next_mode(mode, method, et, y[0], wdn, P)
    if new != mode:
        wdn = delayed(HT, HY, HFM, HFP, S, t - P[P_TAU])
        return new, y, axial_field(new, y[0], y[1], wdn, P)
    return new, y, f


@njit(inline=True)
def commit(HT, HY, HFM, HFP, S, FS, P, t, yl, fl, yr, fr, aux, mode_left, mode_right):
    """Append a node (left derivatives fl, right fr)."""
    n = S[S_N]
    HT[n] = t
    HY[n, 0] = yl[0]
    HY[n, 1] = yl[1]
    HFM[n, 0] = fl[0]
    HFM[n, 1] = fl[1]
    HFP[n, 0] = fr[0]
    HFP[n, 1] = fr[1]
    S[S_N] = n + 1


@njit
def write_event(EV, S, t, old, new, et, yl, yr, aux, P):
    r = S[S_NEV]
    EV[r, 0] = t
    EV[r, 1] = old
    EV[r, 2] = new
    EV[r, 3] = yr[0]
    EV[r, 4] = yr[1]
    EV[r, 5] = aux[0]
    EV[r, 6] = et
    S[S_NEV] = r + 1
    S[S_NEVTOTAL] += 1


@njit
def switch_at_node(et, mode, method, t, sbest, y, f, aux, HT, HY, HFM, HFP, EV, S, FS, P):
    """Event at the current node: snap w2, new mode, its right derivatives, the event."""
    n = S[S_N]
    wdn = delayed(HT, HY, HFM, HFP, S, t + sbest - P[P_TAU])
    snap, val = snap_target(mode, method, et, P)
    if snap:
        HY[n - 1, 1] = val
    new = next_mode(mode, method, et, HY[n - 1, 0], wdn, P)
    fa, fb = axial_field(new, HY[n - 1, 0], HY[n - 1, 1], wdn, P)
    HFP[n - 1, 0] = fa
    HFP[n - 1, 1] = fb
    write_event(EV, S, t, mode, new, et, (HY[n - 1, 0], HY[n - 1, 1]),
                (HY[n - 1, 0], HY[n - 1, 1]), (wdn,), P)
    return new


@njit
def record(OUT, S, HT, HY, HFM, HFP, FS, P, k, mode):
    r = S[S_NREC]
    OUT[r, 0] = HT[k]
    OUT[r, 1] = HY[k, 0]
    OUT[r, 2] = HY[k, 1]
    OUT[r, 3] = HFM[k, 0]
    OUT[r, 4] = HFM[k, 1]
    OUT[r, 5] = HFP[k, 0]
    OUT[r, 6] = HFP[k, 1]
    OUT[r, 7] = mode
    S[S_NREC] = r + 1


@njit
def compact(HT, HY, HFM, HFP, S, FS, P):
    """Drop history nodes older than t - tau - 2h (keeping one node before it)."""
    n = S[S_N]
    keep_from = HT[n - 1] - P[P_TAU] - 2.0 * P[P_H]
    k = hist_find(HT, np.int64(0), n, np.int64(0), keep_from)
    if k <= 0:
        return False
    S[S_N] = stepper.compact_rows(HT, HY, HFM, HFP, k, n)
    S[S_HINT] = 0
    return True


# -- breaking points (known times) ----------------------------------------------------------
@njit(inline=True)
def phase_event(t, y, P):
    """Queue value of a jump at t: the time t + tau at which the delayed term has it."""
    return t + P[P_TAU]


@njit(inline=True)
def bp_next(v, t, y, P):
    return v + P[P_TAU]


@njit(inline=True)
def bp_arrived(v, t, y, P):
    return v <= t + 1e-12 * (1.0 + abs(t))


@njit(inline=True)
def bp_carry(mode):
    return False


@njit(inline=True)
def bp_tol(x):
    return 1e-10 * (1.0 + abs(x))


@njit(inline=True)
def bp_dedupe(x):
    return 0.0  # only equal times merge (the grid steps on each distinct one)


@njit(inline=True)
def delayed_phase(t, y, P):
    return t - P[P_TAU]


@njit(inline=True)
def bp_guess(xb, t, s, y0, f0, y1, f1, P):
    return -1.0


def _key() -> str:
    from .sources import source_key

    return source_key("numerics/stepper.py", "numerics/axial_model.py", "physics/axial.py",
                      "physics/friction.py", "numerics/hermite.py", "numerics/rootfind.py",
                      "jit.py")


stepper.build(sys.modules[__name__], _key())
N_SINT = stepper.sint_size(sys.modules[__name__])
N_FS = stepper.fs_size(sys.modules[__name__])
