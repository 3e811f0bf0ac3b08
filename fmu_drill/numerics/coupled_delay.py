"""The delay of the coupled model and the rock surface, law-independent (the coupled model's
helpers, :mod:`.coupled_model`): the history's column layout, the delayed time of (10), the
depth of cut's offset, the surface carried over off bottom, the phases of the breaking
points and the first trial of their location.

History (cubic Hermite on the integrator's nodes, :mod:`.hermite`), columns::

    0 u, 1 u', 2 phi, 3 phi', 4 rho (rock surface, perturbed like u), 5 phi_top

with left/right derivatives FM/FP (u' jumps at the stick entry: FM holds the value before).

* the delay: sigma = t - tau_n solves theta(sigma) = theta(t) - 2 pi/n with the bit angle
  theta = omega0 t + phi, equation (10), by a safeguarded Newton iteration on the dense
  history (theta is non-decreasing: the bit never turns backwards). No root (the target lies
  before the stored history) is an error; a root beyond the last node means the step is too
  long for the delay and the step is halved;
* the surface: rho~ = rho(sigma). On bottom the surface is the bit path (rho = u); off bottom
  it is carried over, rho(t) = rho(sigma) - v0 tau_n (the same absolute depth at the same
  angle), so rho is the deepest cut ever made at that angle;
* D = v0 (tau_n - tau_n0) + u - rho~.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from ..physics.laws.base import P_DELTA0, P_FROZEN, P_LAG, P_OM0, P_TAUN0, P_V0
from .hermite import hermite_curvature, hermite_slope, hermite_value, hist_find
from .hermite import hist_slope as _hslope
from .hermite import hist_value as _hval
from .stepper import S_HINT, S_N

S_SHINT = S_HINT  # the delay's segment hint

NC = 6
C_U, C_UP, C_PHI, C_PHIP, C_RHO, C_PHIT = range(NC)
TWO_PI = 2.0 * math.pi


@njit(inline=True)  # four times a step (RK4), with six arrays: see jit.njit
def solve_sigma(HT, HY, HFM, HFP, S, t, phi, P, delayed):  # noqa: C901 - kernel inner loop
    """sigma with theta(sigma) = theta(t) - 2 pi/n on the history, (10).

    Returns sigma; nan when the target angle lies before the stored history (no root);
    +inf when it lies after the last node (the step is too long for the delay). Leaves the
    segment index in S[S_SHINT]. With a frozen delay, or for a law that has no delay
    (``delayed`` False: its forces never read the history), sigma = t - tau_n0.
    """
    n = S[S_N]
    if P[P_FROZEN] != 0.0 or not delayed:
        s = t - P[P_TAUN0]
        if s > HT[n - 1] + 1e-12 * (1.0 + abs(s)):
            return math.inf
        k = hist_find(HT, np.int64(0), n, S[S_SHINT], s)
        if k < 0:
            return math.nan
        S[S_SHINT] = k
        return s
    om0 = P[P_OM0]
    target = om0 * t + phi - P[P_LAG]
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


@njit
def depth_offset(u, tau_n, rho_d, P):
    """D = delta - delta0 = v0 (tau_n - tau_n0) + u - rho~, rho~ the delayed surface."""
    return P[P_V0] * (tau_n - P[P_TAUN0]) + u - rho_d


@njit(inline=True)  # every step, in the breaking-point tests
def bp_tol(xb):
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
    om = om0 + phip
    if om <= 0.0:  # the bit does not turn: the surface under it does not change (the last
        # node's: the carried surface if it stopped off bottom, the bit path if it was
        # pulled up from a stuck rest)
        return HY[n - 1, C_RHO] - v0 * (t - HT[n - 1]), -v0
    rho_d = _hval(HT, HY, HFM, HFP, k, sig, np.int64(C_RHO))
    rho = rho_d - v0 * (t - sig)
    xd = om0 * t + phi - P[P_LAG]
    tol = 2.0 * bp_tol(xd)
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
        q_d = _hslope(HT, HY, HFM, HFP, k, sig, np.int64(C_RHO)) + v0  # d(absolute surface)/d sigma
        om_d = om0 + _hslope(HT, HY, HFM, HFP, k, sig, np.int64(C_PHI))
    if om_d > 1e-3 * om:
        return rho, q_d * om / om_d - v0
    dth = _node_angle(HT, HY, j + 1, om0) - _node_angle(HT, HY, j, om0)
    if dth <= 0.0:
        return rho, -v0
    r_th = (HY[j + 1, C_RHO] + v0 * HT[j + 1] - HY[j, C_RHO] - v0 * HT[j]) / dth
    return rho, r_th * om - v0


@njit
def surface_motion(HT, HY, HFM, HFP, k, sig, up, phip, D, P):
    """The motion of the rock surface under the blade, for a bit that rides it (d = 0):
    (A, K, d, d') with the surface's absolute depth S(t) = R(sigma(t)), R = rho + v0 sigma
    the surface the previous blade left, so that S'' = A + K phi''(t) (sigma' = om/om_d,
    om_d the bit speed at sigma, and sigma'' = phi''/om_d - om^2 om_d'/om_d^3), d the depth
    of cut and d' = u' + v0 - S' its rate. Segment k of the history holds sigma."""
    v0 = P[P_V0]
    om0 = P[P_OM0]
    t0 = HT[k]
    t1 = HT[k + 1]
    r_s = hermite_slope(t0, t1, HY[k, C_RHO], HFP[k, C_RHO], HY[k + 1, C_RHO],
                        HFM[k + 1, C_RHO], sig) + v0
    r_ss = hermite_curvature(t0, t1, HY[k, C_RHO], HFP[k, C_RHO], HY[k + 1, C_RHO],
                             HFM[k + 1, C_RHO], sig)
    om_d = om0 + hermite_value(t0, t1, HY[k, C_PHIP], HFP[k, C_PHIP], HY[k + 1, C_PHIP],
                               HFM[k + 1, C_PHIP], sig)
    om_ds = hermite_slope(t0, t1, HY[k, C_PHIP], HFP[k, C_PHIP], HY[k + 1, C_PHIP],
                          HFM[k + 1, C_PHIP], sig)
    om = om0 + phip
    if om_d <= 1e-9 * om0:  # the previous pass stood still here: a step of the surface
        return 0.0, 0.0, D + P[P_DELTA0], up + v0
    sp = om / om_d
    a = r_ss * sp * sp - r_s * om * om * om_ds / (om_d * om_d * om_d)
    return a, r_s / om_d, D + P[P_DELTA0], up + v0 - r_s * sp


@njit(inline=True)  # every step, in the breaking-point tests
def phase_of(t, phi, P):
    """Phase xi in which the delay is a constant lag: theta = omega0 t + phi, or t (frozen)."""
    if P[P_FROZEN] != 0.0:
        return t
    return P[P_OM0] * t + phi


@njit(inline=True)  # every step, in the breaking-point tests
def delayed_phase_of(t, phi, P):
    """xi(sigma(t)): theta(t) - 2 pi/n by (10), or t - tau_n0 (frozen)."""
    if P[P_FROZEN] != 0.0:
        return t - P[P_TAUN0]
    return P[P_OM0] * t + phi - P[P_LAG]


@njit
def bp_guess(xb, t, s, y0, f0, y1, f1, P):
    """First trial of the breaking point's location: the root in (0, s) of xb - xi(sigma) on
    the cubic Hermite interpolant of phi over the step (error O(s^4), so the full RK4 step at
    this trial usually meets the tolerance at once); -1 if Newton leaves the bracket (and with
    a frozen delay, where the engine's secant is exact)."""
    if P[P_FROZEN] != 0.0:
        return -1.0
    phi0 = y0[2]
    dphi0 = y0[3]
    phi1 = y1[2]
    dphi1 = y1[3]
    om0 = P[P_OM0]
    target = xb + P[P_LAG] - om0 * t  # om0 x + phi(x) = target, x in (0, s)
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
