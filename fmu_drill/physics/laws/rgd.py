"""The bit-rock law of Richard, Germay and Detournay (``rgd``): cutting with a delayed depth of
cut and a rate-independent, set-valued frictional contact (MODEL.md sections 1-2).

Dimensionless (the scales of :class:`~fmu_drill.physics.coupled.SIParams`), with D the perturbed
depth of cut over L* (the coupled model computes it from the delay, :mod:`fmu_drill.numerics.
coupled_model`), g of (11) the friction deficit (0 = full contact, lambda = none) and w_in the
extra weight on bit::

    u''   = psi n (-D + g + w_in)                                                   (8)
    phi'' = -n D + n beta g - (phi - phi_top)                                       (9)
    g     = (lambda/2) (1 - sign(u' + v0))                                          (11)

This module is the whole law: the modes of the bit (:class:`Mode`), the forces (:func:`friction_g`,
:func:`accelerations`, :func:`bit_forces`), the contact rule on u' + v0 = 0 (Filippov sliding,
:func:`sigma_decision`; the switch model's band; the arctan smoothing (30)), bit bouncing (the
bit leaves the rock when the depth of cut reaches 0, and the stuck bit when the string pulls it
up: its contact force, the applied weight, would turn negative), the stick decision
(:func:`net_torque`), the events and transitions of every mode, the Jacobians along a path
(:func:`jacobians`) and the saltation matrices (:func:`saltation`). Its parameters are
:class:`~fmu_drill.physics.coupled.SIParams` and :class:`~fmu_drill.physics.coupled.DimParams`.
"""

from __future__ import annotations

import math
import sys
from enum import IntEnum

import numpy as np

from ...jit import njit
from ...ranges import FRICTIONS, SI
from ..friction import METHOD_FILIPPOV, METHOD_SMOOTH, METHOD_SWITCH, arctan_g
from .base import (
    P_BOUND,
    P_DELTA0,
    P_EPS,
    P_ETA,
    P_FROZEN,
    P_H,
    P_HMAX,
    P_LAW,
    P_N,
    P_OM0,
    P_OMTOP,
    P_TAUN0,
    P_TAUS,
    P_V0,
    P_WIN,
    complete,
)
from .hookspec import hookimpl

P_PSI, P_LAM, P_BETA = P_LAW, P_LAW + 1, P_LAW + 2
# riding the rock (RIDE): the motion of the surface under the blade, written by the coupled
# model at each field evaluation in that mode and before each transition
# (coupled_delay.surface_motion: S'' = A + K phi'', the depth of cut d and its rate d'), the
# string's twist phi - phi_top there, and u'' at the state an event function is evaluated
# at (the contact force follows from it)
P_RIDE = P_LAW + 3
P_RA, P_RK, P_RD, P_RDD, P_RTW, P_RUPP = range(P_RIDE, P_RIDE + 6)
# the rotation held off bottom (AIRSTICK): how far the bit's own cut lies below the rock
# ahead of the blade (rho_own - rho~, perturbed like u; constant while it is held, written by
# the coupled model): a stuck bit pulled up out of its cut cannot turn until it has risen
# out of it or its string torque exceeds the cutting torque of the rock still ahead
P_HELD = P_LAW + 9
N_P = P_LAW + 10
DELAYED = True  # the depth of cut reads the delayed rock surface


class Mode(IntEnum):
    """Modes of the bit under the RGD law (the kernel's ``mode`` codes).

    Distinct from :class:`fmu_drill.physics.axial.AxialMode`: STICK (4) is the stuck bit, the
    axial STICK_BAND (3) the switch model's band (BSTICK here).
    """

    VPLUS = 0  # on bottom, slipping, u' + v0 > 0 (bit moving down: frictional contact, g = 0)
    VMINUS = 1  # on bottom, slipping, u' + v0 < 0 (moving up: no contact, g = lambda)
    SLIDE = 2  # on bottom, Filippov sliding on u' + v0 = 0 (g = g_eq in [0, lambda])
    AIR = 3  # off bottom (d <= 0): no cutting, no contact (bit bouncing)
    STICK = 4  # bit stuck: Phi' = 0 and U' = 0 (RGD assumption)
    SMOOTH = 5  # on bottom, arctan-smoothed friction (30)
    BSTICK = 6  # switch model: stick band, u' + v0 relaxes to 0 with time constant tau_s
    BUP = 7  # switch model: in the band, slipping with g = 0
    BDOWN = 8  # switch model: in the band, slipping with g = lambda
    AIRSTICK = 9  # off bottom with the rotation stopped (Phi' = 0): the bit moves freely
    # axially (falls, or is pulled up: entered from STICK when the weight turns negative)
    RIDE = 10  # on the rock without cutting (d = 0): the blade rides the surface the one
    # before it left, the contact force c in [0, lambda] what that motion needs (Filippov
    # sliding on d = 0 between V+ (c = lambda) and off bottom (c = 0))


MODE_NAMES = ("V+", "V-", "sliding", "off-bottom", "stick", "smooth", "stick-band",
              "band-slip+", "band-slip-", "stuck off bottom", "riding")
# plain-int copies of Mode for the numba kernels (numba folds int globals to constants)
VPLUS = int(Mode.VPLUS)
VMINUS = int(Mode.VMINUS)
SLIDE = int(Mode.SLIDE)
AIR = int(Mode.AIR)
STICK = int(Mode.STICK)
SMOOTH = int(Mode.SMOOTH)
BSTICK = int(Mode.BSTICK)
BUP = int(Mode.BUP)
BDOWN = int(Mode.BDOWN)
AIRSTICK = int(Mode.AIRSTICK)
RIDE = int(Mode.RIDE)
STUCK_MODES = (STICK, AIRSTICK)
OFF_BOTTOM_MODES = (AIR, AIRSTICK)
ON_BOTTOM_SLIP = (VPLUS, VMINUS, SLIDE, SMOOTH, BSTICK, BUP, BDOWN, RIDE)
SLIP_MODES = (VPLUS, VMINUS)  # the modes the coupled Floquet analysis integrates through

# event types
(E_SIG_DOWN, E_SIG_UP, E_AIR, E_LAND, E_STICK, E_SLIP, E_F0, E_FLAM, E_BTOP, E_BBOT, E_NEGF,
 E_FLAM2, E_LIFT, E_RLIFT, E_RCUT) = range(15)
EVENT_NAMES = ("reach u'+v0=0 from above", "reach u'+v0=0 from below", "lift off (d=0)",
               "land (d=0)", "stick (Phi'=0)", "slip (net torque>0)", "leave sliding (F=0)",
               "leave sliding (F=lambda)", "leave band upward", "leave band downward",
               "band: F=0", "band: F=lambda", "lift off stuck (weight on bit < 0)",
               "leave the surface (contact force 0)", "cut into the rock (contact force lambda)")


# -- forces ---------------------------------------------------------------------------------
@njit
def friction_g(mode, up, D, P):
    """Friction deficit g of (11) in mode ``mode`` (0 = full contact, lambda = none).

    On the sliding mode g is the Filippov value that keeps u'' = 0; off bottom it is lambda.
    """
    lam = P[P_LAM]
    if mode == VPLUS or mode == BUP:
        return 0.0
    if mode == RIDE:
        return lam - P[P_RUPP]
    if mode == VMINUS or mode == BDOWN or mode == AIR or mode == AIRSTICK:
        return lam
    if mode == SMOOTH:
        w = (up + P[P_V0]) / math.sqrt(P[P_N] * P[P_PSI])  # eps acts on w2 = u'/sqrt(n psi)
        return arctan_g(lam, P[P_EPS], w)
    # SLIDE, BSTICK, STICK: equivalent (Filippov) value, clipped to the admissible set
    geq = D - P[P_WIN]
    if geq < 0.0:
        return 0.0
    if geq > lam:
        return lam
    return geq


@njit
def accelerations(mode, up, phip, phi, phit, D, P):
    """(u'', phi'') of (8)-(9) in mode ``mode``; D is the perturbed depth of cut (the RGD law
    does not depend on phi': it is rate-independent).

    Off bottom (AIR) the depth of cut is clamped at zero, D = -delta0, and g = lambda: no
    cutting and no contact force. STICK holds both velocities (returns zeros).
    """
    if mode == STICK:
        return 0.0, 0.0
    n = P[P_N]
    if mode == RIDE:
        c = ride_contact(phi - phit, P)
        return P[P_PSI] * n * (P[P_DELTA0] + P[P_LAM] + P[P_WIN] - c), \
            ride_phi0(phi - phit, P) - n * P[P_BETA] * c
    if mode == AIR or mode == AIRSTICK or D < -P[P_DELTA0]:
        D = -P[P_DELTA0]  # no cut off bottom (nor a hair above the rock, sliding)
    g = friction_g(mode, up, D, P)
    if mode == SLIDE:
        upp = 0.0
    elif mode == BSTICK:
        upp = -(up + P[P_V0]) / P[P_TAUS]
    else:
        upp = P[P_PSI] * n * (-D + g + P[P_WIN])
    if mode == AIRSTICK:
        return upp, 0.0
    phipp = -n * D + n * P[P_BETA] * g - (phi - phit)
    return upp, phipp


@njit
def ride_phi0(tw, P):
    """phi'' of (9) riding the rock (d = 0) without its contact torque, for the string's twist
    tw = phi - phi_top: phi'' = this - n beta c for the contact force c."""
    n = P[P_N]
    return n * P[P_DELTA0] + n * P[P_BETA] * P[P_LAM] - tw


@njit
def ride_contact(tw, P):
    """The contact force c (over the scale of W) that keeps the riding blade on the surface:
    u'' = psi n (W - c) = S'' - 2 a d' - a^2 d with the surface's S'' = A + K phi'' (P's
    riding slots) and phi'' = ride_phi0 - n beta c, a = 4 sqrt(n psi) pulling the drift of d
    (the interpolated surface's error) back to 0."""
    n = P[P_N]
    pn = P[P_PSI] * n
    a = 4.0 * math.sqrt(pn)
    target = P[P_RA] - 2.0 * a * P[P_RDD] - a * a * P[P_RD]
    w = P[P_DELTA0] + P[P_LAM] + P[P_WIN]
    return (pn * w - target - P[P_RK] * ride_phi0(tw, P)) / (pn - P[P_RK] * n * P[P_BETA])


@njit
def bit_forces(mode, up, phip, D, phi, phit, P):
    """(W, T) on the bit over the scales (n a zeta eps L*, C): MODEL.md section 1 scaled.

    On bottom W = delta + lambda - g and T = n (delta + beta (lambda - g)), delta = D + delta0
    the depth of cut over L* and g of (11) (:func:`friction_g`, the Filippov value on the
    sliding and stuck modes); off bottom (AIR, AIRSTICK) both are zero; while stuck (STICK)
    the bit is held: W is the applied weight delta0 + lambda + w_in and T the string torque
    n (delta0 + beta lambda) + phi_top - phi.
    """
    if mode == STICK:
        return (P[P_DELTA0] + P[P_LAM] + P[P_WIN],
                P[P_N] * (P[P_DELTA0] + P[P_BETA] * P[P_LAM]) + phit - phi)
    if mode == AIR or mode == AIRSTICK:
        return 0.0, 0.0
    if mode == RIDE:  # no cut; the contact force of the last field evaluation (the node's)
        c = ride_contact(phi - phit, P)
        return c, P[P_N] * P[P_BETA] * c
    if D < -P[P_DELTA0]:
        D = -P[P_DELTA0]
    g = friction_g(mode, up, D, P)
    delta = D + P[P_DELTA0]
    return delta + P[P_LAM] - g, P[P_N] * (delta + P[P_BETA] * (P[P_LAM] - g))


@njit
def net_torque(mode, D, phi, phit, P):
    """Net torque on the resting bit, over C: string torque minus bit torque (stick rule).

    The bit at rest (Phi' = U' = 0) carries the cutting torque of its current depth of cut and
    the frictional torque of the contact force that holds it axially (the Filippov value of
    g); stuck off bottom (AIRSTICK) it carries none. This equals phi'' of (9) at Phi' = U' = 0,
    so the bit slips exactly when its slip dynamics would accelerate it forward.
    """
    if mode == AIRSTICK:
        a = accelerations(np.int64(AIR), -P[P_V0], -P[P_OM0], phi, phit, D, P)[1]
        d_ahead = D + P[P_DELTA0] + P[P_HELD]  # the rock ahead of the blade, above its tip
        return a - P[P_N] * d_ahead if d_ahead > 0.0 else a
    # (np.int64: a literal mode would compile accelerations once more for it)
    return accelerations(np.int64(SLIDE), -P[P_V0], -P[P_OM0], phi, phit, D, P)[1]


@njit
def sigma_decision(D, P):
    """Axial mode on u' + v0 = 0 (on bottom, Filippov): VPLUS, VMINUS or SLIDE.

    With F = D - w_in: VPLUS pushes u'' = psi n (-F), VMINUS u'' = psi n (lambda - F). F < 0:
    both fields leave upward (continue in V+); F > lambda: downward (V-); else sliding.
    (Frozen delay: F = -w1, the zones T+, T-, U of MODEL.md section 3.)
    """
    F = D - P[P_WIN]
    if F < 0.0:
        return VPLUS
    if F > P[P_LAM]:
        return VMINUS
    return SLIDE


# -- the kernel interface: modes, events, transitions --------------------------------------
@njit(inline=True)
def held(mode):
    """1: the bit is held (STICK: rotation and axial motion); 2: the rotation only (AIRSTICK:
    off bottom the stuck bit falls freely); 0: free."""
    if mode == STICK:
        return 1
    if mode == AIRSTICK:
        return 2
    return 0


@njit(inline=True)
def off_bottom(mode):
    return mode == AIR or mode == AIRSTICK


@njit(inline=True)  # every step: see jit.njit
def mode_event(mode, method, j, P):
    """Event type j of ``mode`` (-1 past the last). Frozen delay: no lift-off, no stick."""
    if mode == VPLUS:
        et = (E_SIG_DOWN, E_AIR, E_STICK)[j] if j < 3 else -1
    elif mode == VMINUS:
        et = (E_SIG_UP, E_AIR, E_STICK)[j] if j < 3 else -1
    elif mode == SLIDE:
        et = (E_F0, E_FLAM, E_STICK, E_AIR)[j] if j < 4 else -1
    elif mode == BSTICK:
        et = (E_F0, E_FLAM, E_STICK)[j] if j < 3 else -1
    elif mode == RIDE:
        et = (E_RLIFT, E_RCUT, E_SIG_DOWN, E_STICK)[j] if j < 4 else -1
    elif mode == AIR:
        et = (E_LAND, E_STICK)[j] if j < 2 else -1
    elif mode == STICK:
        et = (E_SLIP, E_LIFT)[j] if j < 2 else -1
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
    if P[P_FROZEN] != 0.0 and (et == E_AIR or et == E_STICK):
        return -1
    return et


@njit
def band_eta(method, P):
    """Half-width of the switch-model band in u' units (eta is given in w2 units)."""
    if method != METHOD_SWITCH:
        return 0.0
    return P[P_ETA] * math.sqrt(P[P_N] * P[P_PSI])


@njit(inline=True)
def rock_event_value(et, D, P):
    """The event functions of leaving and reaching the rock (lift-off, landing, the stuck
    bit pulled up, the riding blade leaving the surface or cutting into it)."""
    if et == E_AIR:
        # a hair (1e-12) below the rock, beyond the event tolerance: a bit that has just
        # landed, moving into the rock, cannot lift off again at the same instant (a
        # tolerance-wide root at the node: a Zeno loop); sliding holds d at 0 where the
        # surface ahead is flat
        return D + P[P_DELTA0] + 1e-12 * (1.0 + P[P_DELTA0])
    if et == E_LAND:
        return -(D + P[P_DELTA0])
    if et == E_LIFT:  # the stuck bit's contact force, the applied weight, leaves the rock
        return P[P_DELTA0] + P[P_LAM] + P[P_WIN] + 1e-12 * (1.0 + P[P_DELTA0] + P[P_LAM])
    # riding: the contact force c from u'' at this state (P's slot, written by the model)
    c = P[P_DELTA0] + P[P_LAM] + P[P_WIN] - P[P_RUPP] / (P[P_PSI] * P[P_N])
    tol = 1e-12 * (1.0 + P[P_LAM])
    return c + tol if et == E_RLIFT else P[P_LAM] - c + tol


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
    if et == E_AIR or et == E_LAND or et == E_LIFT or et == E_RLIFT or et == E_RCUT:
        return rock_event_value(et, D, P)
    # stick and slip fire a hair (1e-12 relative) past zero so that a slip at zero net torque
    # cannot re-stick at the same instant (no Zeno loop at a grazing stick/slip)
    if et == E_STICK:
        return phip + P[P_OM0] + 1e-12 * (1.0 + P[P_OM0])
    if et == E_SLIP:
        tol = 1e-12 * (1.0 + P[P_N] * (P[P_DELTA0] + P[P_LAM]))
        if method == METHOD_SMOOTH and mode == STICK:
            # slip when the smoothed slip dynamics at U' = 0 accelerates the bit forward
            return tol - accelerations(np.int64(SMOOTH), -P[P_V0], -P[P_OM0], phi, phit, D,
                                       P)[1]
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


@njit(inline=True)
def event_tol(P):
    return 1e-13 * (1.0 + P[P_LAM] + P[P_V0] + P[P_OM0] + P[P_DELTA0])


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
def rock_transition(et, mode, method, up, D, P):
    """(new mode, snapped u') leaving or reaching the rock (:func:`transition`)."""
    v0 = P[P_V0]
    if et == E_AIR or et == E_RLIFT:
        return AIR, math.nan
    if et == E_RCUT:
        return VPLUS, math.nan
    # landing
    if mode == AIRSTICK:
        return STICK, -v0  # landing while stuck: the bit is stopped (held)
    if method == METHOD_FILIPPOV and up + v0 > 0.0 and \
            0.0 < ride_contact(P[P_RTW], P) < P[P_LAM]:
        # on the surface moving down, a contact force within the contact's set holding it
        # there (the model wrote the surface's motion here): riding it (Filippov sliding on
        # d = 0); else it cuts in (V+) or leaves again
        return RIDE, math.nan
    return contact_mode(method, up + v0, D, P), math.nan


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
    if et == E_AIR or et == E_LAND or et == E_RLIFT or et == E_RCUT:
        return rock_transition(et, mode, method, up, D, P)
    if et == E_STICK:
        if mode == AIR:
            return AIRSTICK, math.nan
        return STICK, -v0
    if et == E_LIFT:
        return AIRSTICK, math.nan  # pulled up from rest: u' = -v0 (still), rotation held
    if et == E_SLIP:
        if mode == AIRSTICK:
            if D + P[P_DELTA0] + P[P_HELD] > 0.0:  # still in its cut: it turns cutting
                return contact_mode(method, up + P[P_V0], D + P[P_HELD], P), math.nan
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


@njit(inline=True)
def max_step(mode, up, P):
    """Step limit of a mode: the band's relaxation (tau_s/2 while u' + v0 relaxes) and, for
    the smoothed law, the stability interval of explicit RK4 (1.5 / (1 + stiffness))."""
    lim = math.inf
    if mode == BSTICK and abs(up + P[P_V0]) > 1e-14 * (1.0 + P[P_V0]):
        lim = 0.5 * P[P_TAUS]
    if mode == RIDE:
        lim = 0.125 / math.sqrt(P[P_N] * P[P_PSI])  # (a h <= 0.5 for the drift's pull)
    if mode == SMOOTH:
        r = P[P_EPS] * (up + P[P_V0]) / math.sqrt(P[P_N] * P[P_PSI])
        stiff = P[P_LAM] * P[P_EPS] * math.sqrt(P[P_N] * P[P_PSI]) / (math.pi * (1.0 + r * r))
        lim = 1.5 / (1.0 + stiff)
    return lim


# -- arrays, flags ----------------------------------------------------------------------------
@njit
def bit_forces_array(mode, up, phip, D, phi, phit, w_in, P):
    """:func:`bit_forces` at every sample (w_in per sample; P is not modified)."""
    Q = P.copy()
    W = np.empty(mode.size)
    T = np.empty(mode.size)
    for i in range(mode.size):
        Q[P_WIN] = w_in[i]
        W[i], T[i] = bit_forces(mode[i], up[i], phip[i], D[i], phi[i], phit[i], Q)
    return W, T


def stuck_flags(mode) -> tuple[np.ndarray, np.ndarray]:
    """(stuck, off_bottom) as 0/1 floats from an array of :class:`Mode` codes."""
    mode = np.asarray(mode)
    return (np.isin(mode, STUCK_MODES).astype(float),
            np.isin(mode, OFF_BOTTOM_MODES).astype(float))


# -- the parameter vector -------------------------------------------------------------------
def param_vector(p, h: float, bound: float, eps: float = 1e3, eta: float = 1e-4,
                 tau_s: float = 1e-3, frozen: bool = False) -> np.ndarray:
    """The kernel's parameter vector for :class:`~fmu_drill.physics.coupled.DimParams` ``p``
    (inputs set to the steady values)."""
    P = np.zeros(N_P)
    P[P_PSI], P[P_LAM], P[P_BETA], P[P_OM0], P[P_V0] = p.psi, p.lambda_, p.beta, p.omega0, p.v0
    P[P_N], P[P_TAUN0], P[P_DELTA0] = p.n, p.tau_n0, p.delta0
    P[P_H], P[P_BOUND], P[P_EPS], P[P_ETA], P[P_TAUS] = h, bound, eps, eta, tau_s
    P[P_FROZEN] = 1.0 if frozen else 0.0
    P[P_OMTOP], P[P_WIN], P[P_HMAX] = p.omega0, 0.0, h
    return complete(P)


def default_step(p) -> float:
    """About 60 steps per axial period 2 pi/sqrt(n psi), and at most tau_n0/8 and 0.02."""
    return min(0.1 / math.sqrt(p.n * p.psi), p.tau_n0 / 8.0, 0.02)


def default_history(p, axial: float = 0.1, torsional: float = 0.05):
    """Steady drilling perturbed by sines: u' = axial v0 cos(w_a s), phi' = torsional omega0
    cos(s), w_a = sqrt(n psi) (both time scales), on s <= 0. Returns s -> (u, u', phi, phi')."""
    wa = math.sqrt(p.n * p.psi)
    au = axial * p.v0 / wa
    af = torsional * p.omega0

    def hist(s):
        s = np.asarray(s, dtype=float)
        return au * np.sin(wa * s), au * wa * np.cos(wa * s), af * np.sin(s), af * np.cos(s)

    return hist


def fast_rate(p) -> float:
    """The axial frequency sqrt(n psi) (MODEL.md section 2: the axial dynamics is about
    sqrt(psi) faster than the torsional)."""
    return math.sqrt(p.n * p.psi)


def default_bound(p) -> float:
    return 1e6 * max(1.0, p.v0, p.omega0, p.lambda_, p.delta0)


# -- the law's record and its registration ----------------------------------------------------
def _law():
    from ..coupled import DimParams, SIParams
    from .base import BitLaw
    from .rgd_linear import jacobians, saltation

    return BitLaw(
        name="rgd", summary="Richard-Germay-Detournay: cutting with a delayed depth of cut and "
        "a set-valued frictional contact (stick, sliding, bit bouncing)",
        kernel=sys.modules[__name__],
        parameters={k: SI[k] for k in ("a", "n", "eps", "zeta", "sigma", "l", "mu", "gamma")},
        methods=FRICTIONS, si_class=SIParams, dim_class=DimParams, param_vector=param_vector,
        default_step=default_step, default_history=default_history,
        default_bound=default_bound, fast_rate=fast_rate, jacobians=jacobians,
        saltation=saltation, mode_names=MODE_NAMES, event_names=EVENT_NAMES,
        stuck_modes=STUCK_MODES, off_bottom_modes=OFF_BOTTOM_MODES, slip_modes=SLIP_MODES,
        sources=("physics/laws/rgd.py", "physics/laws/rgd_linear.py", "physics/laws/base.py",
                 "physics/friction.py"))


@hookimpl
def fmu_drill_bit_laws():
    return [_law()]


# P layout re-exported for the modules that index the RGD parameter vector
__all__ = ["Mode", "MODE_NAMES", "P_PSI", "P_LAM", "P_BETA", "N_P", "P_OM0", "P_V0", "P_N",
           "P_TAUN0", "P_DELTA0", "P_H", "P_BOUND", "P_EPS", "P_ETA", "P_TAUS", "P_FROZEN",
           "P_OMTOP", "P_WIN", "P_HMAX", "accelerations", "bit_forces", "friction_g",
           "net_torque", "sigma_decision", "param_vector"]
