"""Kernel of the coupled model (8)-(11) with state-dependent delay, stick phase and bouncing.

The vector field comes from :mod:`fmu_drill.physics.coupled` (``accelerations``); this module
is its integrator. All quantities are dimensionless (MODEL.md section 2).

History (cubic Hermite on the integrator's nodes, :mod:`.hermite`), columns::

    0 u, 1 u', 2 phi, 3 phi', 4 rho (rock surface, perturbed like u), 5 phi_top

with left/right derivatives FM/FP (u' jumps at the stick entry: FM holds the value before).

Per evaluation of the field at (t, state):

* the delay: sigma = t - tau_n solves theta(sigma) = theta(t) - 2 pi/n with the bit angle
  theta = omega0 t + phi, equation (10), by a safeguarded Newton iteration on the dense
  history (theta is non-decreasing: the bit never turns backwards). No root (the target lies
  before the stored history) is an error; a root beyond the last node means the step is too
  long for the delay and the step is halved;
* the surface: rho~ = rho(sigma). On bottom the surface is the bit path (rho = u); off bottom
  it is carried over, rho(t) = rho(sigma) - v0 tau_n (the same absolute depth at the same
  angle), so rho is the deepest cut ever made at that angle;
* D = v0 (tau_n - tau_n0) + u - rho~ and the accelerations of the mode.

RK4 on a global grid k*h (so results do not depend on how a run is cut into ``advance``
calls), cut at events, at breaking points, at ``t_end`` and at half the current delay. Events
are located by Illinois iteration on full RK4 steps (as the axial kernel), recorded with the
state before and after. The STICK mode is integrated in closed form (both velocities held).

Breaking points: every event (and t = 0) leaves a derivative jump at its node, which the delayed
terms carry again when sigma(t) passes that node. A bounded queue (``N_BP`` entries in FS/S,
part of the state) holds the bit angles theta of recent jumps; "the delayed angle theta(t) -
2 pi/n reaches the next one" is an event without a mode change, located like the others, at
which the step ends (the node is not recorded). Reaching a level-k point makes the node a
level-(k+1) point, up to ``N_BP_LEVELS``; entries leave the queue when reached, so it only
holds points inside the delay window. With these nodes the order stays 4 across events
(docs/coupled-model.md section 7).
"""

from __future__ import annotations

import math

from ..jit import njit
from ..physics.coupled import (
    AIR,
    AIRSTICK,
    BDOWN,
    BSTICK,
    BUP,
    P_BOUND,
    P_DELTA0,
    P_EPS,
    P_ETA,
    P_FROZEN,
    P_H,
    P_HMAX,
    P_LAM,
    P_N,
    P_OM0,
    P_OMTOP,
    P_PSI,
    P_TAUN0,
    P_TAUS,
    P_V0,
    P_WIN,
    SLIDE,
    SMOOTH,
    STICK,
    VMINUS,
    VPLUS,
    accelerations,
    depth_offset,
    net_torque,
    sigma_decision,
)
from ..physics.friction import METHOD_FILIPPOV, METHOD_SMOOTH, METHOD_SWITCH  # noqa: F401
from .hermite import hermite_slope, hermite_value, hist_find
from .hermite import hist_slope as _hslope
from .hermite import hist_value as _hval
from .kernel_common import compact_rows, zeno_tick
from .rootfind import illinois_point, illinois_update

NC = 6
C_U, C_UP, C_PHI, C_PHIP, C_RHO, C_PHIT = range(NC)

(S_MODE, S_N, S_SHINT, S_STEPS, S_NREC, S_NEV, S_ZENO, S_STRIDE, S_SINCE, S_METHOD,
 S_NEVTOTAL, S_HALVINGS, S_NBP, S_BPHIT, S_BPDROP) = range(15)
# breaking points: a queue of N_BP pending times (FS[FS_BP:], non-decreasing) and their levels
# (S[S_BPL:]); N_BP_LEVELS levels are stepped on, as in the axial kernel
N_BP = 72
N_BP_LEVELS = 3
# a weight jump |w_in - w_in,old| above this is a step input whose delayed images are tracked
# (breaking points); below it the input is a sampled signal (the string's weight on bit held
# over a communication step: 5e-6 median, 4.5e-4 largest per 1 ms step on well-3km) and its
# images are stepped over. w_in = 1e-2 changes the steady depth of cut by 1 % of L*.
# docs/coupled-model.md section 7 measures why: tracking them costs 3.9x the RK4 steps and
# changes the results by 3 % of the integrator's own error (section 7, "sampled inputs").
W_JUMP_TRACK = 1e-2
S_BPL = 15
N_SINT = S_BPL + N_BP
FS_SIG, FS_TAUN, FS_D = range(3)
FS_BP = 4
N_FS = FS_BP + N_BP

ST_DONE, ST_OUT_FULL, ST_EV_FULL, ST_HIST_FULL, ST_UNBOUNDED, ST_NO_ROOT, ST_ZENO = range(7)

# event types
(E_SIG_DOWN, E_SIG_UP, E_AIR, E_LAND, E_STICK, E_SLIP, E_F0, E_FLAM, E_BTOP, E_BBOT, E_NEGF,
 E_FLAM2) = range(12)
EVENT_NAMES = ("reach u'+v0=0 from above", "reach u'+v0=0 from below", "lift off (d=0)",
               "land (d=0)", "stick (Phi'=0)", "slip (net torque>0)", "leave sliding (F=0)",
               "leave sliding (F=lambda)", "leave band upward", "leave band downward",
               "band: F=0", "band: F=lambda")

OUT_COLS = 1 + 3 * NC + 8  # t, Y, FM, FP, mode, tau_n, sigma, D, omega_top, w_in, om~, v~
O_T = 0
O_Y = 1
O_FM = 1 + NC
O_FP = 1 + 2 * NC
O_MODE, O_TAUN, O_SIG, O_D, O_OMTOP, O_WIN, O_OMD, O_VELD = range(1 + 3 * NC, OUT_COLS)
EV_COLS = 12  # t, from, to, type, u, u'(before), u'(after), phi, phi', phi_top, D, tau_n

TWO_PI = 2.0 * math.pi


# -- delay ------------------------------------------------------------------------------------
@njit
def _theta(HT, HY, k, om0):
    return om0 * HT[k] + HY[k, C_PHI]


@njit(inline=True)  # four times a step (RK4), with six arrays: see jit.njit
def solve_sigma(HT, HY, HFM, HFP, S, t, phi, P):
    """sigma with theta(sigma) = theta(t) - 2 pi/n on the history, (10).

    Returns sigma; nan when the target angle lies before the stored history (no root);
    +inf when it lies after the last node (the step is too long for the delay). Leaves the
    segment index in S[S_SHINT].
    """
    n = S[S_N]
    if P[P_FROZEN] != 0.0:
        s = t - P[P_TAUN0]
        if s > HT[n - 1] + 1e-12 * (1.0 + abs(s)):
            return math.inf
        k = hist_find(HT, 0, n, S[S_SHINT], s)
        if k < 0:
            return math.nan
        S[S_SHINT] = k
        return s
    om0 = P[P_OM0]
    target = om0 * t + phi - TWO_PI / P[P_N]
    tol = 1e-13 * (1.0 + abs(target))
    k = S[S_SHINT]
    if k < 0 or k > n - 2:
        k = 0
    # walk from the hint to the segment with theta_k <= target <= theta_k+1 (theta is
    # non-decreasing); targets beyond either end have no root in the stored history
    tk = om0 * HT[k] + HY[k, C_PHI]
    while tk > target:
        if k == 0:
            if tk > target + tol:
                return math.nan
            break
        k -= 1
        tk = om0 * HT[k] + HY[k, C_PHI]
    tk1 = om0 * HT[k + 1] + HY[k + 1, C_PHI]
    while tk1 < target:
        if k == n - 2:
            if tk1 < target - tol:
                return math.inf
            break
        k += 1
        tk = tk1
        tk1 = om0 * HT[k + 1] + HY[k + 1, C_PHI]
    S[S_SHINT] = k
    a = HT[k]
    b = HT[k + 1]
    fa = tk - target
    fb = tk1 - target
    if fa >= 0.0:
        return a
    if fb <= 0.0:
        return b
    y0 = HY[k, C_PHI]
    f0 = HFP[k, C_PHI]
    y1 = HY[k + 1, C_PHI]
    f1 = HFM[k + 1, C_PHI]
    s = a - fa * (b - a) / (fb - fa)
    for _ in range(50):
        f = om0 * s + hermite_value(HT[k], HT[k + 1], y0, f0, y1, f1, s) - target
        if abs(f) <= tol:
            break
        if f > 0.0:
            b = s
        else:
            a = s
        d = om0 + hermite_slope(HT[k], HT[k + 1], y0, f0, y1, f1, s)
        sn = s - f / d if d > 0.0 else 0.5 * (a + b)
        if not (a < sn < b):
            sn = 0.5 * (a + b)
        if b - a < 1e-15 * (1.0 + abs(s)):
            break
        s = sn
    return s


@njit(inline=True)  # four times a step (RK4), with six arrays: see jit.njit
def evaluate(mode, t, u, up, phi, phit, HT, HY, HFM, HFP, S, P):
    """(u'', phi'', D, sigma) at (t, state) in ``mode``: delay, surface, depth, field."""
    sig = solve_sigma(HT, HY, HFM, HFP, S, t, phi, P)
    if not math.isfinite(sig):
        return math.nan, math.nan, math.nan, sig
    rho_d = _hval(HT, HY, HFM, HFP, S[S_SHINT], sig, C_RHO)
    D = depth_offset(u, t - sig, rho_d, P)
    upp, phipp = accelerations(mode, up, phi, phit, D, P)
    return upp, phipp, D, sig


@njit
def _bp_tol(xb):
    """Location tolerance of a breaking point in the phase (a point within twice this counts
    as reached). Misplacing the node by ~1e-10 (1 + |xi|)/(omega0 + phi') in time costs far
    less than the RK4 error it removes (local error ~ jump x offset x h^2 at a stick entry)."""
    return 1e-10 * (1.0 + abs(xb))


@njit
def _node_angle(HT, HY, j, om0):
    return om0 * HT[j] + HY[j, C_PHI]


@njit
def surface_node(on_bottom, side, t, u, up, phi, phip, sig, HT, HY, HFM, HFP, S, P):
    """(rho, rho') at a new node: the bit path on bottom, else the carried-over surface.

    ``side`` -1 gives the left slope, +1 the right one. Off bottom the absolute surface at
    the bit angle is the one left one blade earlier, R(theta(t)) = R(theta(sigma)), so its
    slope is R_theta omega with the angular slope R_theta = (d R/d sigma)/(d theta/d sigma)
    of the delayed pass (the chain rule d sigma/dt = om/om_d).

    One-sided: where the delayed angle sits on delayed nodes (a breaking point: the surface
    has a kink there, e.g. a lift-off or a landing one or more blades earlier, which the copy
    does not smooth; or a stuck interval of the history, all at one angle, which sigma jumps
    over) the slope of this side is taken: the left derivative of the first node at that
    angle, or the right derivative of the last one, so that each segment of the new pass
    interpolates one smooth piece.

    At a stick edge of the delayed pass (om_d < 1e-3 om: the bit stopped or restarted there,
    and d theta/d sigma -> 0) the ratio is 0/0 (a bit that stopped while moving axially even
    leaves a square-root profile against the angle, R_theta -> infinity): R_theta is then
    the angular secant over the delayed segment on this side, which is bounded and belongs
    to the right piece (the surface after the slip on the right of a stuck interval, the
    one before the stop on its left).
    """
    if on_bottom:
        return u, up
    k = S[S_SHINT]
    n = S[S_N]
    v0 = P[P_V0]
    om0 = P[P_OM0]
    rho_d = _hval(HT, HY, HFM, HFP, k, sig, C_RHO)
    rho = rho_d - v0 * (t - sig)
    om = om0 + phip
    if om <= 0.0:
        return rho, -v0  # the bit does not turn: the surface under it does not change
    xd = om0 * t + phi - TWO_PI / P[P_N]
    tol = 2.0 * _bp_tol(xd)
    j = k
    if side > 0:
        while j + 2 < n and _node_angle(HT, HY, j + 1, om0) <= xd + tol:
            j += 1
        at_node = _node_angle(HT, HY, j, om0) >= xd - tol
        if at_node:
            q_d = HFP[j, C_RHO] + v0
            om_d = om0 + HFP[j, C_PHI]
    else:
        while j > 0 and _node_angle(HT, HY, j, om0) >= xd - tol:
            j -= 1
        at_node = _node_angle(HT, HY, j + 1, om0) <= xd + tol
        if at_node:
            q_d = HFM[j + 1, C_RHO] + v0
            om_d = om0 + HFM[j + 1, C_PHI]
    if not at_node:
        q_d = _hslope(HT, HY, HFM, HFP, k, sig, C_RHO) + v0  # d(absolute surface)/d sigma
        om_d = om0 + _hslope(HT, HY, HFM, HFP, k, sig, C_PHI)
    if om_d > 1e-3 * om:
        return rho, q_d * om / om_d - v0
    dth = _node_angle(HT, HY, j + 1, om0) - _node_angle(HT, HY, j, om0)
    if dth <= 0.0:
        return rho, -v0
    r_th = (HY[j + 1, C_RHO] + v0 * HT[j + 1] - HY[j, C_RHO] - v0 * HT[j]) / dth
    return rho, r_th * om - v0


# -- one step ---------------------------------------------------------------------------------
@njit
def step(mode, s, HT, HY, HFM, HFP, S, P):
    """One step of length s from the last node in ``mode``.

    Returns (u, u', phi, phi', phi_top, u'', phi'', D, sigma) at the step end (sigma = +inf:
    step too long for the delay; nan: no root of (10)).
    """
    n = S[S_N]
    t = HT[n - 1]
    u = HY[n - 1, C_U]
    up = HY[n - 1, C_UP]
    phi = HY[n - 1, C_PHI]
    phip = HY[n - 1, C_PHIP]
    phit = HY[n - 1, C_PHIT]
    dphit = P[P_OMTOP] - P[P_OM0]
    if mode == STICK or mode == AIRSTICK:
        # rotation held; on bottom the bit is held axially, off bottom it falls freely
        acc = HFP[n - 1, C_UP]
        ue = u + s * up + 0.5 * s * s * acc
        upe = up + s * acc
        phie = phi - P[P_OM0] * s
        phite = phit + dphit * s
        a, b, D, sig = evaluate(mode, t + s, ue, upe, phie, phite, HT, HY, HFM, HFP, S, P)
        return ue, upe, phie, phip, phite, a, b, D, sig
    a1 = HFP[n - 1, C_UP]
    b1 = HFP[n - 1, C_PHIP]
    hs = 0.5 * s
    u2 = u + hs * up
    up2 = up + hs * a1
    phi2 = phi + hs * phip
    phip2 = phip + hs * b1
    phit2 = phit + hs * dphit
    a2, b2, D, sig = evaluate(mode, t + hs, u2, up2, phi2, phit2, HT, HY, HFM, HFP, S, P)
    if not math.isfinite(sig):
        return u, up, phi, phip, phit, 0.0, 0.0, D, sig
    u3 = u + hs * up2
    up3 = up + hs * a2
    phi3 = phi + hs * phip2
    phip3 = phip + hs * b2
    a3, b3, D, sig = evaluate(mode, t + hs, u3, up3, phi3, phit2, HT, HY, HFM, HFP, S, P)
    if not math.isfinite(sig):
        return u, up, phi, phip, phit, 0.0, 0.0, D, sig
    u4 = u + s * up3
    up4 = up + s * a3
    phi4 = phi + s * phip3
    phip4 = phip + s * b3
    phite = phit + s * dphit
    a4, b4, D, sig = evaluate(mode, t + s, u4, up4, phi4, phite, HT, HY, HFM, HFP, S, P)
    if not math.isfinite(sig):
        return u, up, phi, phip, phit, 0.0, 0.0, D, sig
    s6 = s / 6.0
    ue = u + s6 * (up + 2.0 * up2 + 2.0 * up3 + up4)
    upe = up + s6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    phie = phi + s6 * (phip + 2.0 * phip2 + 2.0 * phip3 + phip4)
    phipe = phip + s6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    ae, be, D, sig = evaluate(mode, t + s, ue, upe, phie, phite, HT, HY, HFM, HFP, S, P)
    return ue, upe, phie, phipe, phite, ae, be, D, sig


# -- events -----------------------------------------------------------------------------------
@njit(inline=True)  # every step: see jit.njit
def mode_event(mode, method, frozen, j):
    """Event type j of ``mode`` (-1 past the last). Frozen delay: no lift-off, no stick."""
    if mode == VPLUS:
        et = (E_SIG_DOWN, E_AIR, E_STICK)[j] if j < 3 else -1
    elif mode == VMINUS:
        et = (E_SIG_UP, E_AIR, E_STICK)[j] if j < 3 else -1
    elif mode == SLIDE or mode == BSTICK:
        et = (E_F0, E_FLAM, E_STICK)[j] if j < 3 else -1
    elif mode == AIR:
        et = (E_LAND, E_STICK)[j] if j < 2 else -1
    elif mode == STICK:
        et = E_SLIP if j == 0 else -1
    elif mode == AIRSTICK:
        et = (E_SLIP, E_LAND)[j] if j < 2 else -1
    elif mode == SMOOTH:
        et = (E_AIR, E_STICK)[j] if j < 2 else -1
    elif mode == BUP:
        et = (E_BTOP, E_NEGF, E_BBOT, E_AIR, E_STICK)[j] if j < 5 else -1
    elif mode == BDOWN:
        et = (E_BBOT, E_FLAM2, E_BTOP, E_AIR, E_STICK)[j] if j < 5 else -1
    else:
        et = -1
    if frozen and (et == E_AIR or et == E_STICK):
        return -1
    return et


@njit
def band_eta(method, P):
    """Half-width of the switch-model band in u' units (eta is given in w2 units)."""
    if method != METHOD_SWITCH:
        return 0.0
    return P[P_ETA] * math.sqrt(P[P_N] * P[P_PSI])


@njit(inline=True)  # every step: see jit.njit
def event_value(et, mode, method, up, phip, phi, phit, D, P):
    """Event function of type ``et``; the event happens where it falls from > 0 to <= 0."""
    r = up + P[P_V0]
    eta = band_eta(method, P)
    F = D - P[P_WIN]
    if et == E_SIG_DOWN:
        return r - eta
    if et == E_SIG_UP:
        return -r - eta
    if et == E_AIR:
        return D + P[P_DELTA0]
    if et == E_LAND:
        return -(D + P[P_DELTA0])
    # stick and slip fire a hair (1e-12 relative) past zero so that a slip at zero net torque
    # cannot re-stick at the same instant (no Zeno loop at a grazing stick/slip)
    if et == E_STICK:
        return phip + P[P_OM0] + 1e-12 * (1.0 + P[P_OM0])
    if et == E_SLIP:
        tol = 1e-12 * (1.0 + P[P_N] * (P[P_DELTA0] + P[P_LAM]))
        if method == METHOD_SMOOTH and mode == STICK:
            # slip when the smoothed slip dynamics at U' = 0 accelerates the bit forward
            return tol - accelerations(SMOOTH, -P[P_V0], phi, phit, D, P)[1]
        return tol - net_torque(mode, D, phi, phit, P)
    if et == E_F0:
        return F
    if et == E_FLAM:
        return P[P_LAM] - F
    if et == E_BTOP:
        return eta - r
    if et == E_BBOT:
        return r + eta
    if et == E_NEGF:
        return -F
    if et == E_FLAM2:
        return F - P[P_LAM]
    return 1.0


@njit
def band_decision(D, P):
    m = sigma_decision(D, P)
    if m == VPLUS:
        return BUP
    if m == VMINUS:
        return BDOWN
    return BSTICK


@njit
def contact_mode(method, r, D, P):
    """Slip mode on bottom for axial velocity r = u' + v0 (after landing or slip)."""
    if method == METHOD_SMOOTH:
        return SMOOTH
    eta = band_eta(method, P)
    if r > eta:
        return VPLUS
    if r < -eta:
        return VMINUS
    if method == METHOD_SWITCH:
        return band_decision(D, P)
    if r > 0.0:
        return VPLUS
    if r < 0.0:
        return VMINUS
    return sigma_decision(D, P)


@njit
def transition(et, mode, method, up, D, P):
    """(new mode, snapped u') after an event of type ``et`` (nan: u' unchanged; STICK also
    holds phi' = -omega0)."""
    v0 = P[P_V0]
    eta = band_eta(method, P)
    if et == E_SIG_DOWN or et == E_SIG_UP:
        snap = -v0 + eta if et == E_SIG_DOWN else -v0 - eta
        if method == METHOD_SWITCH:
            return band_decision(D, P), snap
        return sigma_decision(D, P), snap
    if et == E_AIR:
        return AIR, math.nan
    if et == E_LAND:
        if mode == AIRSTICK:
            return STICK, -v0  # landing while stuck: the bit is stopped (held)
        return contact_mode(method, up + v0, D, P), math.nan
    if et == E_STICK:
        if mode == AIR:
            return AIRSTICK, math.nan
        return STICK, -v0
    if et == E_SLIP:
        if mode == AIRSTICK:
            return AIR, math.nan
        return contact_mode(method, 0.0, D, P), math.nan
    if et == E_F0:
        return (BUP if method == METHOD_SWITCH else VPLUS), math.nan
    if et == E_FLAM:
        return (BDOWN if method == METHOD_SWITCH else VMINUS), math.nan
    if et == E_BTOP:
        return VPLUS, -v0 + eta
    if et == E_BBOT:
        return VMINUS, -v0 - eta
    return BSTICK, math.nan  # E_NEGF, E_FLAM2


@njit
def initial_mode(method, up, phip, D, P):
    """Mode at t = 0 from the state."""
    air = D + P[P_DELTA0] <= 0.0 and P[P_FROZEN] == 0.0
    if P[P_OM0] + phip <= 0.0 and P[P_FROZEN] == 0.0:
        return AIRSTICK if air else STICK
    if air:
        return AIR
    return contact_mode(method, up + P[P_V0], D, P)


# -- buffers ----------------------------------------------------------------------------------
@njit
def _compact(HT, HY, HFM, HFP, S):
    """Drop history nodes older than the delayed point (keeping two before it)."""
    n = S[S_N]
    k = S[S_SHINT] - 2
    if k <= 0:
        return False
    S[S_N] = compact_rows(HT, HY, HFM, HFP, k, n)
    S[S_SHINT] -= k
    return True


@njit
def record(OUT, S, HT, HY, HFM, HFP, FS, P, k, mode):
    r = S[S_NREC]
    OUT[r, O_T] = HT[k]
    for c in range(NC):
        OUT[r, O_Y + c] = HY[k, c]
        OUT[r, O_FM + c] = HFM[k, c]
        OUT[r, O_FP + c] = HFP[k, c]
    OUT[r, O_MODE] = mode
    OUT[r, O_TAUN] = FS[FS_TAUN]
    OUT[r, O_SIG] = FS[FS_SIG]
    OUT[r, O_D] = FS[FS_D]
    OUT[r, O_OMTOP] = P[P_OMTOP]
    OUT[r, O_WIN] = P[P_WIN]
    # delayed bit speed omega0 + phi'(sigma) and surface speed v0 + rho'(sigma) (Jacobians)
    sig = FS[FS_SIG]
    j = hist_find(HT, 0, S[S_N], S[S_SHINT], sig)
    if j >= 0:
        OUT[r, O_OMD] = P[P_OM0] + _hslope(HT, HY, HFM, HFP, j, sig, C_PHI)
        OUT[r, O_VELD] = P[P_V0] + _hslope(HT, HY, HFM, HFP, j, sig, C_RHO)
    else:
        OUT[r, O_OMD] = math.nan
        OUT[r, O_VELD] = math.nan
    S[S_NREC] = r + 1


@njit
def _write_event(EV, S, t, old, new, et, u, up0, up1, phi, phip, phit, D, taun):
    r = S[S_NEV]
    EV[r, 0] = t
    EV[r, 1] = old
    EV[r, 2] = new
    EV[r, 3] = et
    EV[r, 4] = u
    EV[r, 5] = up0
    EV[r, 6] = up1
    EV[r, 7] = phi
    EV[r, 8] = phip
    EV[r, 9] = phit
    EV[r, 10] = D
    EV[r, 11] = taun
    S[S_NEV] = r + 1
    S[S_NEVTOTAL] += 1


@njit
def _locate(mode, method, et, sa, ea, sb, eb, HT, HY, HFM, HFP, S, P):
    """Step length in (sa, sb] at which the event happens (Illinois on full RK4 steps);
    ea > 0 >= eb are the event values at sa and sb."""
    s = sb
    tol = 1e-13 * (1.0 + P[P_LAM] + P[P_V0] + P[P_OM0] + P[P_DELTA0])
    side = 0
    for _ in range(100):
        if eb - ea == 0.0:
            break
        sc = illinois_point(sa, ea, sb, eb)
        ue, upe, phie, phipe, phite, a, b, D, sig = step(mode, sc, HT, HY, HFM, HFP, S, P)
        ec = event_value(et, mode, method, upe, phipe, phie, phite, D, P)
        sa, ea, sb, eb, side = illinois_update(sa, ea, sb, eb, sc, ec, side)
        if abs(ec) < tol:
            return sc
        if sb - sa < 1e-15 * (1.0 + s):
            break
    return sb


@njit
def _grazing(mode, method, et, s, e1, D0, HT, HY, HFM, HFP, S, P):
    """Event time when the event function starts at <= 0 (the node is on the surface).

    If the field leaves the surface into the admissible side and comes back within the step
    (a grazing return), the first return inside the step is located; if the function never
    becomes positive the event happens at the node itself (0).

    When the switch at the node would keep the mode (e.g. V- decided at u' + v0 = 0 with F
    just above lambda and falling fast: the bit moves up for a moment and comes back while F
    crosses lambda), an excursion shorter than s/8 is looked for on s/8 2^-j, j = 1..40, so
    that the return, not the node, is the event (else the switch repeats in place: Zeno).
    """
    sprev = 0.0
    for i in range(1, 9):
        sc = s * i / 8.0
        ue, upe, phie, phipe, phite, a, b, D, sig = step(mode, sc, HT, HY, HFM, HFP, S, P)
        ec = event_value(et, mode, method, upe, phipe, phie, phite, D, P) if i < 8 else e1
        if ec > 0.0:
            sprev = sc
            epos = ec
        elif sprev > 0.0:
            return _locate(mode, method, et, sprev, epos, sc, ec, HT, HY, HFM, HFP, S, P)
        elif i == 1:
            n = S[S_N]
            new, snap = transition(et, mode, method, HY[n - 1, C_UP], D0, P)
            if new != mode or not (math.isnan(snap) or snap == HY[n - 1, C_UP]):
                return 0.0
            sb = sc
            eb = ec
            for _ in range(40):
                sc = 0.5 * sb
                r = step(mode, sc, HT, HY, HFM, HFP, S, P)
                ec = event_value(et, mode, method, r[1], r[3], r[2], r[4], r[7], P)
                if ec > 0.0:
                    return _locate(mode, method, et, sc, ec, sb, eb, HT, HY, HFM, HFP, S, P)
                sb = sc
                eb = ec
            return 0.0
    return 0.0


# -- breaking points --------------------------------------------------------------------------
# A derivative jump at a node t_b (an event, or t = 0) enters the delayed terms when the
# delayed argument sigma(t) passes t_b. By (10) that is when the delayed bit angle
# theta(t) - 2 pi/n reaches theta(t_b): the queue holds the phases xi_b = theta(t_b), and the
# event function xi_b - (theta(t) - 2 pi/n) is smooth and monotone in t even where sigma jumps
# (over a stick in the history theta is constant and sigma jumps across the stuck interval).
# With a frozen delay the phase is the time itself and the lag tau_n0 (t_b + k tau_n0).
@njit
def delay_phase(t, phi, P):
    """Phase xi in which the delay is a constant lag: theta = omega0 t + phi, or t (frozen)."""
    if P[P_FROZEN] != 0.0:
        return t
    return P[P_OM0] * t + phi


@njit
def delayed_phase(t, phi, P):
    """xi(sigma(t)): theta(t) - 2 pi/n by (10), or t - tau_n0 (frozen)."""
    if P[P_FROZEN] != 0.0:
        return t - P[P_TAUN0]
    return P[P_OM0] * t + phi - TWO_PI / P[P_N]


@njit
def set_weight(w_in, HT, HY, HFP, S, FS, P):
    """Hold the extra weight on bit w_in = (W - W0)/(n a zeta eps L*) from now on (in place).

    u'' depends on w_in directly: the right derivatives of the current node (the first RK4
    stage of the next step) must see the new weight. The jump they make in u'' is a breaking
    point of the delay (as at t = 0) when it is a step input, larger than
    :data:`W_JUMP_TRACK`; a smaller one (a sampled signal held over a communication step)
    leaves its delayed images untracked: the error there is O(|jump| h^3), far below the
    coupling error of the hold itself. No change, nothing done. The one definition used by
    :meth:`CoupledIntegrator.set_weight` and the fused drilling-system loop.
    """
    if w_in == P[P_WIN]:
        return
    step_input = abs(w_in - P[P_WIN]) > W_JUMP_TRACK
    P[P_WIN] = w_in
    n = S[S_N] - 1
    a, b = accelerations(S[S_MODE], HY[n, C_UP], HY[n, C_PHI], HY[n, C_PHIT], FS[FS_D], P)
    HFP[n, C_UP] = a
    HFP[n, C_PHIP] = b
    if step_input:
        push_breaking_point(FS, S, delay_phase(HT[n], HY[n, C_PHI], P), 1)


@njit
def push_breaking_point(FS, S, xb, level):
    """Queue the derivative jump at phase ``xb`` (of the current node) of level ``level``.

    Level 1 is an event (or t = 0). Phases are pushed at the current node and never decrease,
    so the queue stays sorted. A second jump at the same phase keeps the lower level. A full
    queue evicts its newest entry of the highest level above ``level``; if there is none the
    new point is dropped. Either way S[S_BPDROP] counts it.
    """
    nb = S[S_NBP]
    if nb > 0 and abs(FS[FS_BP + nb - 1] - xb) <= _bp_tol(xb):
        if level < S[S_BPL + nb - 1]:
            S[S_BPL + nb - 1] = level
        return
    if nb >= N_BP:
        j = -1
        for i in range(nb - 1, -1, -1):
            if S[S_BPL + i] > level and (j < 0 or S[S_BPL + i] > S[S_BPL + j]):
                j = i
        S[S_BPDROP] += 1
        if j < 0:
            return
        for i in range(j, nb - 1):
            FS[FS_BP + i] = FS[FS_BP + i + 1]
            S[S_BPL + i] = S[S_BPL + i + 1]
        nb -= 1
    FS[FS_BP + nb] = xb
    S[S_BPL + nb] = level
    S[S_NBP] = nb + 1


@njit
def _reach_breaking_points(FS, S, t, phi, P, carry):
    """Pop the breaking points the delayed phase at the node (t, phi) has reached; each of
    level k < N_BP_LEVELS makes this node a breaking point of level k + 1 (the jump it
    carries into the delayed terms here reappears when the delayed phase passes this one).

    ``carry``: the node is off bottom, where the surface is copied from one blade earlier
    unchanged (no integration smooths it): a kink of the surface at the reached point is a
    kink of the same order here, so the node keeps the level (at every level), and a kink
    carried over any number of airborne passes stays a node of every pass."""
    xd = delayed_phase(t, phi, P)
    while S[S_NBP] > 0 and FS[FS_BP] <= xd + 2.0 * _bp_tol(xd):
        nb = S[S_NBP]
        lev = S[S_BPL]
        for i in range(nb - 1):
            FS[FS_BP + i] = FS[FS_BP + i + 1]
            S[S_BPL + i] = S[S_BPL + i + 1]
        S[S_NBP] = nb - 1
        S[S_BPHIT] += 1
        if carry and lev == 1:
            push_breaking_point(FS, S, delay_phase(t, phi, P), 1)
        elif lev < N_BP_LEVELS:
            push_breaking_point(FS, S, delay_phase(t, phi, P), lev + 1)


@njit
def _bp_guess(xb, t, s, phi0, dphi0, phi1, dphi1, P):
    """First trial for :func:`_locate_bp`: the root in (0, s) of xb - xi(sigma) on the cubic
    Hermite interpolant of phi over the step (error O(s^4), so the full RK4 step at this
    trial usually meets the tolerance at once); -1 if Newton leaves the bracket."""
    if P[P_FROZEN] != 0.0:
        return t - P[P_TAUN0]  # the caller's secant is exact: xi is linear in t
    om0 = P[P_OM0]
    target = xb + TWO_PI / P[P_N] - om0 * t  # om0 x + phi(x) = target, x in (0, s)
    x = s * (target - phi0) / (om0 * s + phi1 - phi0)
    for _ in range(4):
        if not (0.0 < x < s):
            return -1.0
        f = om0 * x + hermite_value(0.0, s, phi0, dphi0, phi1, dphi1, x) - target
        d = om0 + hermite_slope(0.0, s, phi0, dphi0, phi1, dphi1, x)
        if d <= 0.0:
            return -1.0
        x -= f / d
    return x if 0.0 < x < s else -1.0


@njit
def _locate_bp(mode, xb, ea, sb, eb, phi0, dphi0, phi1, dphi1, HT, HY, HFM, HFP, S, P):
    """Step length in (0, sb] at which the delayed phase reaches ``xb``: Illinois on full RK4
    steps of the event function xb - xi(sigma(t + s)), with ea > 0 >= eb at 0 and sb; the
    first trial comes from :func:`_bp_guess` (phi, phi' at both ends of the full step).

    Returns (s, fresh, step result at s); fresh is False when the step result is not computed
    (the bracket end sb was returned: the caller steps again).
    """
    sa = 0.0
    t = HT[S[S_N] - 1]
    tol = _bp_tol(xb)
    side = 0
    sc = -1.0
    if P[P_FROZEN] == 0.0:
        sc = _bp_guess(xb, t, sb, phi0, dphi0, phi1, dphi1, P)
    for _ in range(60):
        if eb - ea == 0.0:
            break
        if sc <= sa or sc >= sb:
            sc = illinois_point(sa, ea, sb, eb)
        r = step(mode, sc, HT, HY, HFM, HFP, S, P)
        ec = xb - delayed_phase(t + sc, r[2], P)
        if abs(ec) < tol and math.isfinite(r[8]):
            return sc, True, r
        sa, ea, sb, eb, side = illinois_update(sa, ea, sb, eb, sc, ec, side)
        sc = -1.0
        if sb - sa < 1e-15 * (1.0 + sb):
            break
    return sb, False, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(inline=True)  # every step: see jit.njit
def _commit(HT, HY, HFM, HFP, FS, S, P, t, u, upl, up, phi, phip, phit, al, bl, ar, br,
            D, sig, mode_left, mode_right):
    """Append a node (left derivatives al, bl of mode_left; right ar, br of mode_right)."""
    n = S[S_N]
    dphit = P[P_OMTOP] - P[P_OM0]
    on_left = mode_left != AIR and mode_left != AIRSTICK
    on_right = mode_right != AIR and mode_right != AIRSTICK
    # on bottom the surface is the bit path: surface_node's first line, without the call (a
    # call of a non-inlined kernel function with its six arrays: the bit kernel alone went
    # from 1.17 to 1.04 us a step on well-3km, benchmarks/bench_string.py parts)
    if on_left:
        rho_l, drho_l = u, upl
    else:
        rho_l, drho_l = surface_node(False, -1, t, u, upl, phi, phip, sig, HT, HY, HFM, HFP,
                                     S, P)
    if on_right:
        rho_r, drho_r = u, up
    else:
        rho_r, drho_r = surface_node(False, 1, t, u, up, phi, phip, sig, HT, HY, HFM, HFP, S,
                                     P)
    HT[n] = t
    HY[n, C_U] = u
    HY[n, C_UP] = up
    HY[n, C_PHI] = phi
    HY[n, C_PHIP] = phip
    HY[n, C_RHO] = rho_r if on_right else rho_l
    HY[n, C_PHIT] = phit
    HFM[n, C_U] = upl
    HFM[n, C_UP] = al
    HFM[n, C_PHI] = phip
    HFM[n, C_PHIP] = bl
    HFM[n, C_RHO] = drho_l
    HFM[n, C_PHIT] = dphit
    HFP[n, C_U] = up
    HFP[n, C_UP] = ar
    HFP[n, C_PHI] = phip
    HFP[n, C_PHIP] = br
    HFP[n, C_RHO] = drho_r
    HFP[n, C_PHIT] = dphit
    FS[FS_SIG] = sig
    FS[FS_TAUN] = t - sig
    FS[FS_D] = D
    S[S_N] = n + 1


@njit
def advance(t_end, HT, HY, HFM, HFP, OUT, EV, S, FS, P):
    """Integrate from the last history node to ``t_end``; returns a status code ``ST_*``.

    Buffers are modified in place; the caller flushes OUT/EV, grows the history on
    ``ST_*_FULL`` and calls again.
    """
    method = S[S_METHOD]
    frozen = P[P_FROZEN] != 0.0
    h0 = P[P_H]
    bound = P[P_BOUND]
    cap = HT.shape[0]
    # delayed phase xi(sigma(t)) = xa t + xp phi - lag, inlined on every step (delayed_phase)
    xa = 1.0 if frozen else P[P_OM0]
    xp = 0.0 if frozen else 1.0
    lag = P[P_TAUN0] if frozen else TWO_PI / P[P_N]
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
            if not _compact(HT, HY, HFM, HFP, S) or S[S_N] >= cap - 8:
                return ST_HIST_FULL
            n = S[S_N]
        mode = S[S_MODE]
        u = HY[n - 1, C_U]
        up = HY[n - 1, C_UP]
        phi = HY[n - 1, C_PHI]
        phip = HY[n - 1, C_PHIP]
        phit = HY[n - 1, C_PHIT]
        D0 = FS[FS_D]
        tg = (math.floor(t / h0 + 1e-9) + 1.0) * h0
        te = tg
        hmax = P[P_HMAX]
        if mode != STICK and mode != AIRSTICK:
            hmax = min(hmax, 0.5 * FS[FS_TAUN])
        if mode == BSTICK and abs(up + P[P_V0]) > 1e-14 * (1.0 + P[P_V0]):
            hmax = min(hmax, 0.5 * P[P_TAUS])
        if mode == SMOOTH:
            r = P[P_EPS] * (up + P[P_V0]) / math.sqrt(P[P_N] * P[P_PSI])
            stiff = P[P_LAM] * P[P_EPS] * math.sqrt(P[P_N] * P[P_PSI]) / (math.pi * (1.0 + r * r))
            hmax = min(hmax, 1.5 / (1.0 + stiff))
        te = min(te, t + hmax)
        if t_end < te:
            te = t_end
        s = te - t
        if s <= 1e-13 * (1.0 + abs(t)):
            s = 1e-13 * (1.0 + abs(t))
        ue, upe, phie, phipe, phite, ae, be, De, sige = step(mode, s, HT, HY, HFM, HFP, S, P)
        halv = 0
        while sige == math.inf and halv < 40:
            s *= 0.5
            halv += 1
            ue, upe, phie, phipe, phite, ae, be, De, sige = step(mode, s, HT, HY, HFM, HFP,
                                                                S, P)
        S[S_HALVINGS] += halv
        if not math.isfinite(sige):
            return ST_NO_ROOT
        if not (abs(ue - P[P_V0] * 0.0) < bound and abs(upe) < bound and abs(phie) < bound
                and abs(phipe) < bound and abs(De) < bound):
            return ST_UNBOUNDED
        # events
        jbest = -1
        etbest = -1
        sbest = s
        for j in range(6):
            et = mode_event(mode, method, frozen, j)
            if et < 0:
                break
            e1 = event_value(et, mode, method, upe, phipe, phie, phite, De, P)
            if e1 <= 0.0:
                e0 = event_value(et, mode, method, up, phip, phi, phit, D0, P)
                if e0 <= 0.0:
                    sj = _grazing(mode, method, et, s, e1, D0, HT, HY, HFM, HFP, S, P)
                else:
                    sj = _locate(mode, method, et, 0.0, e0, s, e1, HT, HY, HFM, HFP, S, P)
                if jbest < 0 or sj < sbest:
                    jbest = j
                    etbest = et
                    sbest = sj
        # breaking point: the delayed phase reaches the next pending jump (no mode change)
        sbp = -1.0
        xe = xa * (t + s) + xp * phie - lag
        if S[S_NBP] > 0 and FS[FS_BP] <= xe:
            xb = FS[FS_BP]
            e0 = xb - delayed_phase(t, phi, P)
            if e0 <= _bp_tol(xb):
                _reach_breaking_points(FS, S, t, phi, P, mode == AIR or mode == AIRSTICK)
                continue
            sbp, fresh, rbp = _locate_bp(mode, xb, e0, s, xb - xe, phi, phip, phie, phipe,
                                         HT, HY, HFM, HFP, S, P)
        evented = jbest >= 0 and not (sbp > 0.0 and sbp < sbest)
        if sbp > 0.0 and not evented:
            if fresh:
                ue, upe, phie, phipe, phite, ae, be, De, sige = rbp
            else:
                ue, upe, phie, phipe, phite, ae, be, De, sige = step(mode, sbp, HT, HY, HFM,
                                                                    HFP, S, P)
            if not math.isfinite(sige):
                return ST_NO_ROOT
            tnew = t + sbp
            new = mode
            _commit(HT, HY, HFM, HFP, FS, S, P, tnew, ue, upe, upe, phie, phipe, phite,
                    ae, be, ae, be, De, sige, mode, mode)
        elif evented:
            if sbest <= 1e-13 * (1.0 + abs(t)):
                # event at the current node: switch mode in place
                if zeno_tick(S, S_ZENO):
                    return ST_ZENO
                new, snap = transition(etbest, mode, method, up, D0, P)
                up1 = up if math.isnan(snap) else snap
                phip1 = -P[P_OM0] if (new == STICK or new == AIRSTICK) else phip
                HY[n - 1, C_UP] = up1
                HY[n - 1, C_PHIP] = phip1
                a, b = accelerations(new, up1, phi, phit, D0, P)
                HFP[n - 1, C_U] = up1
                HFP[n - 1, C_UP] = a
                HFP[n - 1, C_PHI] = phip1
                HFP[n - 1, C_PHIP] = b
                on = new != AIR and new != AIRSTICK
                if on:
                    HY[n - 1, C_RHO] = u
                    HFP[n - 1, C_RHO] = up1
                else:
                    # off bottom from here: the right slope is the carried surface's (with
                    # the new phi'), found on the delayed segment of this node's sigma
                    k0 = S[S_SHINT]
                    ks = hist_find(HT, 0, n, k0, FS[FS_SIG])
                    if ks >= 0:
                        S[S_SHINT] = ks
                        HFP[n - 1, C_RHO] = surface_node(False, 1, t, u, up1, phi, phip1,
                                                         FS[FS_SIG], HT, HY, HFM, HFP, S,
                                                         P)[1]
                    S[S_SHINT] = k0
                _write_event(EV, S, t, mode, new, etbest, u, up, up1, phi, phip1, phit, D0,
                             FS[FS_TAUN])
                push_breaking_point(FS, S, delay_phase(t, phi, P), 1)
                S[S_MODE] = new
                if S[S_STRIDE] > 0:
                    if S[S_NREC] > 0 and OUT[S[S_NREC] - 1, O_T] == t:
                        S[S_NREC] -= 1
                    record(OUT, S, HT, HY, HFM, HFP, FS, P, n - 1, new)
                continue
            ue, upe, phie, phipe, phite, ae, be, De, sige = step(mode, sbest, HT, HY, HFM,
                                                                HFP, S, P)
            if not math.isfinite(sige):
                return ST_NO_ROOT
            tnew = t + sbest
            new, snap = transition(etbest, mode, method, upe, De, P)
            up1 = upe if math.isnan(snap) else snap
            phip1 = -P[P_OM0] if (new == STICK or new == AIRSTICK) else phipe
            ar, br = accelerations(new, up1, phie, phite, De, P)
            _commit(HT, HY, HFM, HFP, FS, S, P, tnew, ue, upe, up1, phie, phip1, phite,
                    ae, be, ar, br, De, sige, mode, new)
            _write_event(EV, S, tnew, mode, new, etbest, ue, upe, up1, phie, phip1, phite,
                         De, tnew - sige)
            S[S_MODE] = new
        else:
            tnew = t + s
            new = mode
            _commit(HT, HY, HFM, HFP, FS, S, P, tnew, ue, upe, upe, phie, phipe, phite,
                    ae, be, ae, be, De, sige, mode, mode)
        xe = xa * tnew + xp * phie - lag
        if S[S_NBP] > 0 and FS[FS_BP] <= xe + 2.0 * _bp_tol(xe):
            _reach_breaking_points(FS, S, tnew, phie, P, new == AIR or new == AIRSTICK)
        if evented:
            push_breaking_point(FS, S, delay_phase(tnew, phie, P), 1)
        S[S_ZENO] = 0
        S[S_STEPS] += 1
        stride = S[S_STRIDE]
        if stride > 0 and not (sbp > 0.0 and not evented):
            # breaking-point nodes are not recorded: the recorded nodes stay the grid points
            # and the events (a record at the communication points of the FMU has the same)
            S[S_SINCE] += 1
            if S[S_SINCE] >= stride or new != mode:
                record(OUT, S, HT, HY, HFM, HFP, FS, P, S[S_N] - 1, new)
                S[S_SINCE] = 0
