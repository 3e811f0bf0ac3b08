"""Compiled kernel for the decoupled axial equation (27)-(28) of MODEL.md section 3.

    w1' = w2(t - tau) - w2(t)                                   (27)
    w2' = w1 + g(w2),   g(w2) = (lambda/2) (1 - sign(w2 + v0))  (28)

One kernel serves the three friction treatments (``METHOD_*`` of
:mod:`fmu_drill.physics.friction`); the modes, the parameter layout and the vector field of
each mode (``field``) are defined once, in :mod:`fmu_drill.physics.axial` (with the zones,
Jacobians and saltation matrices), and used here by the stages, by the node derivatives and by
the mode decisions; this module is the integrator.

Scheme
------
* Classical RK4 in every smooth mode, on a global grid ``k*h`` (so that results do not depend
  on how a run is cut into ``advance`` calls), cut at events, breaking points and ``t_end``.
* Delayed values come from the cubic Hermite history (:mod:`.hermite`), error O(h^4).
* ``w1`` is advanced by the exact integral of (27) over the Hermite interpolants of the delayed
  and current ``w2``. The discrete invariant ``I = w1 + int_{t-tau}^{t} w2`` (MODEL.md section 3)
  is therefore conserved to round-off in every mode and every method, and the local error stays
  O(h^5) (the interpolants are fourth order), so the method keeps order 4.
* Events (Filippov and switch model) are located by Illinois iteration on the step length,
  each trial being a full RK4 step, so the state at the event is of the method's order.
  Each event schedules breaking points ``t_e + k tau`` (k = 1..``N_BP_LEVELS``) where the
  delayed term has a derivative jump, and the grid steps on them exactly.
* Sliding (Filippov) and the stick band of the switch model are integrated in closed form:
  ``w2 = -v0`` (resp. ``-v0 + r0 exp(-s/tau_s)``), ``w1`` by the exact integral.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from ..physics.axial import (  # noqa: F401 (re-exported: the kernel's modes and P layout)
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
    field,
    friction,
)
from ..physics.friction import METHOD_FILIPPOV, METHOD_SMOOTH, METHOD_SWITCH  # noqa: F401
from .hermite import hist_find, hist_integral, hist_value
from .kernel_common import compact_rows, zeno_tick
from .rootfind import illinois_point, illinois_update

# integer state vector S
(S_MODE, S_N, S_HINT, S_NBP, S_STEPS, S_NREC, S_NEV, S_ZENO, S_STRIDE, S_SINCE,
 S_METHOD, S_NEVTOTAL) = range(12)
N_SINT = 12

ST_DONE, ST_OUT_FULL, ST_EV_FULL, ST_HIST_FULL, ST_UNBOUNDED, ST_NO_HISTORY, ST_ZENO = range(7)

N_BP_LEVELS = 3
OUT_COLS = 8  # t, w1, w2, fm1, fm2, fp1, fp2, mode
EV_COLS = 7  # t, from, to, w1, w2, w2(t - tau), event index


@njit
def _delayed(HT, HY, HFM, HFP, S, s):
    n = S[S_N]
    k = hist_find(HT, 0, n, S[S_HINT], s)
    if k < 0:
        return np.nan
    S[S_HINT] = k
    return hist_value(HT, HY, HFM, HFP, k, s, 1)


@njit
def step(mode, s, snap, snap_w2, HT, HY, HFM, HFP, S, P):
    """One step of length s from the last history node in mode ``mode``.

    Returns (w1, w2, f1, f2) at the step end (left derivatives). With ``snap`` the end value
    of w2 is set to ``snap_w2`` (an event on a w2 surface) before w1 is made consistent.
    """
    n = S[S_N]
    t = HT[n - 1]
    w1 = HY[n - 1, 0]
    w2 = HY[n - 1, 1]
    k1a = HFP[n - 1, 0]
    k1b = HFP[n - 1, 1]
    tau = P[P_TAU]
    v0 = P[P_V0]
    wd_end = _delayed(HT, HY, HFM, HFP, S, t + s - tau)
    D = hist_integral(HT, HY, HFM, HFP, 0, n, t - tau, t + s - tau, 1)
    if mode == SLIDE:
        w2e = -v0
        a = 0.0
        b = 0.0
    elif mode == STICK:
        w2e = -v0 + (w2 + v0) * math.exp(-s / P[P_TAUS])
        a = 0.0
        b = -(w2e + v0) / P[P_TAUS]
    else:
        wd_half = _delayed(HT, HY, HFM, HFP, S, t + 0.5 * s - tau)
        y1 = w1 + 0.5 * s * k1a
        y2 = w2 + 0.5 * s * k1b
        k2a, k2b = field(mode, y1, y2, wd_half, P)
        y1 = w1 + 0.5 * s * k2a
        y2 = w2 + 0.5 * s * k2b
        k3a, k3b = field(mode, y1, y2, wd_half, P)
        y1 = w1 + s * k3a
        y2 = w2 + s * k3b
        k4a, k4b = field(mode, y1, y2, wd_end, P)
        w2e = w2 + s * (k1b + 2.0 * k2b + 2.0 * k3b + k4b) / 6.0
        a = 1.0
        b = 0.0
    if snap:
        w2e = snap_w2
    if a == 1.0:
        b = friction(mode, w2e, P)
    # w1 by the exact integral of (27) over the Hermite interpolants (see module docstring)
    w1e = (w1 + D - 0.5 * s * (w2 + w2e) - s * s * (k1b - b) / 12.0) / (1.0 - a * s * s / 12.0)
    f1e, f2e = field(mode, w1e, w2e, wd_end, P)
    return w1e, w2e, f1e, f2e


@njit
def n_events(mode, method):
    if method == METHOD_SMOOTH:
        return 0
    if mode == VPLUS or mode == VMINUS:
        return 1
    if mode == SLIDE or mode == STICK:
        return 2
    return 3


@njit
def event_value(mode, method, j, w1, w2, P):
    """Event function j of the mode; an event happens where it falls from > 0 to <= 0."""
    lam = P[P_LAM]
    r = w2 + P[P_V0]
    eta = P[P_ETA] if method == METHOD_SWITCH else 0.0
    if mode == VPLUS:
        return r - eta
    if mode == VMINUS:
        return -r - eta
    if mode == SLIDE or mode == STICK:
        return -w1 if j == 0 else w1 + lam
    if mode == BANDUP:
        if j == 0:
            return eta - r
        if j == 1:
            return w1
        return r + eta
    if mode == BANDDOWN:
        if j == 0:
            return r + eta
        if j == 1:
            return -(w1 + lam)
        return eta - r
    return 1.0


@njit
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
    m = decide_on_sigma(method, w1, w2d, P)
    return m


@njit
def _push_bp(BPT, BPL, S, tb, level):
    nb = S[S_NBP]
    if nb >= BPT.shape[0]:
        return False
    i = nb
    while i > 0 and BPT[i - 1] > tb:
        BPT[i] = BPT[i - 1]
        BPL[i] = BPL[i - 1]
        i -= 1
    BPT[i] = tb
    BPL[i] = level
    S[S_NBP] = nb + 1
    return True


@njit
def _pop_bp(BPT, BPL, S):
    nb = S[S_NBP]
    for i in range(nb - 1):
        BPT[i] = BPT[i + 1]
        BPL[i] = BPL[i + 1]
    S[S_NBP] = nb - 1


@njit
def _compact(HT, HY, HFM, HFP, S, keep_from):
    """Drop history nodes older than ``keep_from`` (keeping one node before it)."""
    n = S[S_N]
    k = hist_find(HT, 0, n, 0, keep_from)
    if k <= 0:
        return False
    S[S_N] = compact_rows(HT, HY, HFM, HFP, k, n)
    S[S_HINT] = 0
    return True


@njit
def _record(OUT, S, HT, HY, HFM, HFP, k, mode):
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
def _locate(mode, method, j, s, e0, e1, HT, HY, HFM, HFP, S, P):
    """Step length in (0, s] at which event j happens (Illinois iteration on full steps)."""
    sa = 0.0
    ea = e0
    sb = s
    eb = e1
    tol = 1e-13 * (1.0 + P[P_LAM] + P[P_V0])
    side = 0
    for _ in range(100):
        if eb - ea == 0.0:
            break
        sc = illinois_point(sa, ea, sb, eb)
        w1, w2, f1, f2 = step(mode, sc, False, 0.0, HT, HY, HFM, HFP, S, P)
        ec = event_value(mode, method, j, w1, w2, P)
        sa, ea, sb, eb, side = illinois_update(sa, ea, sb, eb, sc, ec, side)
        if abs(ec) < tol:
            return sc
        if sb - sa < 1e-15 * (1.0 + s):
            break
    return sb


@njit
def advance(t_end, HT, HY, HFM, HFP, BPT, BPL, OUT, EV, S, P):
    """Integrate from the last history node to ``t_end``; returns a status code ``ST_*``.

    The buffers are modified in place; the caller flushes OUT/EV and grows the history on
    ``ST_OUT_FULL``/``ST_EV_FULL``/``ST_HIST_FULL`` and calls again.
    """
    method = S[S_METHOD]
    tau = P[P_TAU]
    h0 = P[P_H]
    bound = P[P_BOUND]
    cap = HT.shape[0]
    while True:
        n = S[S_N]
        t = HT[n - 1]
        if t >= t_end - 1e-13 * (1.0 + abs(t_end)):
            return ST_DONE
        if S[S_NREC] >= OUT.shape[0] - 2:
            return ST_OUT_FULL
        if S[S_NEV] >= EV.shape[0] - 2:
            return ST_EV_FULL
        if n >= cap - 1:
            if not _compact(HT, HY, HFM, HFP, S, t - tau - 2.0 * h0) or S[S_N] >= cap - 8:
                return ST_HIST_FULL
            n = S[S_N]
        mode = S[S_MODE]
        w1 = HY[n - 1, 0]
        w2 = HY[n - 1, 1]
        # step length: the global grid, breaking points, t_end, and mode-specific limits
        tg = (math.floor(t / h0 + 1e-9) + 1.0) * h0
        te = tg
        if mode == STICK and abs(w2 + P[P_V0]) > 1e-15 * (1.0 + P[P_V0]):
            te = min(te, t + P[P_TAUS])
        if mode == SMOOTH:
            # explicit RK4 on the stiff smoothed law: stay inside the stability interval
            # (1.5 / stiffness) and resolve the boundary layer |w2 + v0| ~ 1/eps (move by at
            # most 20 % of the distance to it per step)
            eps = P[P_EPS]
            r = eps * (w2 + P[P_V0])
            stiff = 1.0 + P[P_LAM] * eps / (math.pi * (1.0 + r * r))
            te = min(te, t + 1.5 / stiff)
            f2 = abs(HFP[n - 1, 1])
            if f2 > 0.0:
                te = min(te, t + 0.2 * (abs(w2 + P[P_V0]) + 1.0 / eps) / f2)
        if S[S_NBP] > 0 and BPT[0] < te:
            te = BPT[0]
        if t_end < te:
            te = t_end
        s = te - t
        if s <= 1e-13 * (1.0 + abs(t)):
            if S[S_NBP] > 0 and BPT[0] <= t + 1e-13 * (1.0 + abs(t)):
                lev = BPL[0]
                tb = BPT[0]
                _pop_bp(BPT, BPL, S)
                if lev < N_BP_LEVELS:
                    _push_bp(BPT, BPL, S, tb + tau, lev + 1)
                continue
            s = 1e-13 * (1.0 + abs(t))
        w1e, w2e, f1e, f2e = step(mode, s, False, 0.0, HT, HY, HFM, HFP, S, P)
        if not (abs(w1e) < bound and abs(w2e) < bound):
            return ST_UNBOUNDED if math.isfinite(w1e) and math.isfinite(w2e) else (
                ST_NO_HISTORY if math.isnan(w1e) or math.isnan(w2e) else ST_UNBOUNDED)
        # events
        jbest = -1
        sbest = s
        for j in range(n_events(mode, method)):
            e1 = event_value(mode, method, j, w1e, w2e, P)
            if e1 <= 0.0:
                e0 = event_value(mode, method, j, w1, w2, P)
                if e0 <= 0.0:
                    sj = 0.0
                else:
                    sj = _locate(mode, method, j, s, e0, e1, HT, HY, HFM, HFP, S, P)
                if jbest < 0 or sj < sbest:
                    jbest = j
                    sbest = sj
        if jbest >= 0:
            snap, snap_w2 = snap_target(mode, method, jbest, P)
            tnew = t + sbest
            wdn = _delayed(HT, HY, HFM, HFP, S, tnew - tau)
            if sbest <= 1e-13 * (1.0 + abs(t)):
                # event at the current node: switch mode in place (no zero-length segment)
                if zeno_tick(S, S_ZENO):
                    return ST_ZENO
                if snap:
                    HY[n - 1, 1] = snap_w2
                new = next_mode(mode, method, jbest, HY[n - 1, 0], wdn, P)
                fa, fb = field(new, HY[n - 1, 0], HY[n - 1, 1], wdn, P)
                HFP[n - 1, 0] = fa
                HFP[n - 1, 1] = fb
                _write_event(EV, S, t, mode, new, HY[n - 1, 0], HY[n - 1, 1], wdn, jbest)
                S[S_MODE] = new
                if S[S_STRIDE] > 0:
                    if S[S_NREC] > 0 and OUT[S[S_NREC] - 1, 0] == t:
                        S[S_NREC] -= 1
                    _record(OUT, S, HT, HY, HFM, HFP, n - 1, new)
                continue
            w1e, w2e, f1e, f2e = step(mode, sbest, snap, snap_w2, HT, HY, HFM, HFP, S, P)
            new = next_mode(mode, method, jbest, w1e, wdn, P)
        else:
            tnew = t + s
            new = mode
        S[S_ZENO] = 0
        HT[n] = tnew
        HY[n, 0] = w1e
        HY[n, 1] = w2e
        HFM[n, 0] = f1e
        HFM[n, 1] = f2e
        if new != mode:
            wdn = _delayed(HT, HY, HFM, HFP, S, tnew - tau)
            fa, fb = field(new, w1e, w2e, wdn, P)
            HFP[n, 0] = fa
            HFP[n, 1] = fb
            _write_event(EV, S, tnew, mode, new, w1e, w2e, wdn, jbest)
            _push_bp(BPT, BPL, S, tnew + tau, 1)
            S[S_MODE] = new
        else:
            HFP[n, 0] = f1e
            HFP[n, 1] = f2e
        S[S_N] = n + 1
        S[S_STEPS] += 1
        while S[S_NBP] > 0 and BPT[0] <= tnew + 1e-12 * (1.0 + abs(tnew)):
            lev = BPL[0]
            tb = BPT[0]
            _pop_bp(BPT, BPL, S)
            if lev < N_BP_LEVELS:
                _push_bp(BPT, BPL, S, tb + tau, lev + 1)
        stride = S[S_STRIDE]
        if stride > 0:
            S[S_SINCE] += 1
            if S[S_SINCE] >= stride or new != mode:
                _record(OUT, S, HT, HY, HFM, HFP, n, new)
                S[S_SINCE] = 0


@njit
def _write_event(EV, S, t, old, new, w1, w2, w2d, j):
    r = S[S_NEV]
    EV[r, 0] = t
    EV[r, 1] = old
    EV[r, 2] = new
    EV[r, 3] = w1
    EV[r, 4] = w2
    EV[r, 5] = w2d
    EV[r, 6] = j
    S[S_NEV] = r + 1
    S[S_NEVTOTAL] += 1
