"""The coupled axial-torsional model (8)-(11) as a model of the engine, for any bit-rock law.

The BHA on its torsional spring, the state-dependent delay of the depth of cut and the rock
surface are here; the forces on the bit, its modes, events and transitions are the law's
(:mod:`fmu_drill.physics.laws`; the kernel functions of ``law.kernel``, called ``L.*`` below);
the stepping is the engine's (:mod:`.stepper`). :func:`instance` compiles the model for one law.
All quantities are dimensionless (MODEL.md section 2).

The delay of (10), the depth of cut's offset D = v0 (tau_n - tau_n0) + u - rho~ and the rock
surface carried over off bottom are law-independent: :mod:`.coupled_delay` (with the history's
column layout). Per evaluation of the field: the delay, the surface, D, and the law's
accelerations of the mode.

Modes the law holds (``L.held``) are integrated in closed form. Breaking points are *located*
(the engine's second strategy): every event (and t = 0) leaves a derivative jump at its node,
which the delayed terms carry again when sigma(t) passes that node, i.e. when the delayed bit
angle theta(t) - 2 pi/n reaches the node's angle; the queue holds those angles (with a frozen
delay, times). Off bottom the surface is copied, not integrated: a kink reached there stays a
level-1 point (``bp_carry``). With these nodes the order stays 4 across events
(docs/coupled-model.md section 7).

State y = (u, u', phi, phi', phi_top), derivatives f = (u', u'', phi', phi'', phi_top'),
aux = (D, sigma) at the point evaluated.
"""

from __future__ import annotations

import math
import sys
import types

import numpy as np

from ..jit import instantiate, njit
from ..physics.laws.base import (
    P_BOUND,
    P_H,  # noqa: F401 (the engine reads the grid step as M.P_H)
    P_HMAX,
    P_OM0,
    P_OMTOP,
    P_V0,
    P_WIN,
)
from . import stepper
from .coupled_delay import (  # noqa: F401 (the model's namespace: the templates use them)
    C_PHI,
    C_PHIP,
    C_PHIT,
    C_RHO,
    C_U,
    C_UP,
    NC,
    S_SHINT,
    TWO_PI,
    bp_guess,
    bp_tol,
    delayed_phase_of,
    depth_offset,
    phase_of,
    solve_sigma,
    surface_motion,
    surface_node,
)
from .hermite import hist_find
from .hermite import hist_slope as _hslope
from .hermite import hist_value as _hval
from .sources import source_key
from .stepper import (  # noqa: F401 (re-exported: the engine's header and statuses)
    S_BPDROP,
    S_BPHIT,
    S_BPL,
    S_HALVINGS,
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
    ST_NO_ROOT,
    ST_OUT_FULL,
    ST_UNBOUNDED,
    ST_ZENO,
)

FS_SIG, FS_TAUN, FS_D = range(3)
FS_BP = 4
N_BP = 72
N_BP_LEVELS = 3
MAX_EVENTS = 6
KNOWN_BP = False  # state-dependent delay: breaking points located in the delayed phase
BREAKING_POINTS = True  # (per instance: the law's DELAYED)
GRAZING = True
EVENT_ALWAYS = True  # an event is recorded (and queued) even when the mode stays
PUSH_BP_AT_NODE_SWITCH = True
RECORD_BP_NODES = False  # recorded nodes: the grid points and the events
N_SINT = S_BPL + N_BP
N_FS = FS_BP + N_BP
# a weight jump |w_in - w_in,old| above this is a step input whose delayed images are tracked
# (breaking points); below it the input is a sampled signal (the string's weight on bit held
# over a communication step: 5e-6 median, 4.5e-4 largest per 1 ms step on well-3km) and its
# images are stepped over. w_in = 1e-2 changes the steady depth of cut by 1 % of L*.
# docs/coupled-model.md section 7 measures why: tracking them costs 3.9x the RK4 steps and
# changes the results by 3 % of the integrator's own error (section 7, "sampled inputs").
W_JUMP_TRACK = 1e-2

OUT_COLS = 1 + 3 * NC + 8  # t, Y, FM, FP, mode, tau_n, sigma, D, omega_top, w_in, om~, v~
O_T = 0
O_Y = 1
O_FM = 1 + NC
O_FP = 1 + 2 * NC
O_MODE, O_TAUN, O_SIG, O_D, O_OMTOP, O_WIN, O_OMD, O_VELD = range(1 + 3 * NC, OUT_COLS)
EV_COLS = 12  # t, from, to, type, u, u'(before), u'(after), phi, phi', phi_top, D, tau_n

L = None  # the law's kernel module of an instance (see instance); the templates use it
RIDE = -1  # the law's mode riding the rock (its motion from surface_motion), -1: none
P_RIDE = 0  # its first P slot
P_HELD = -1  # the law's slot for a held rotation's cut below the rock ahead, -1: none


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
    j = hist_find(HT, np.int64(0), S[S_N], S[S_SHINT], sig)
    if j >= 0:
        OUT[r, O_OMD] = P[P_OM0] + _hslope(HT, HY, HFM, HFP, j, sig, np.int64(C_PHI))
        OUT[r, O_VELD] = P[P_V0] + _hslope(HT, HY, HFM, HFP, j, sig, np.int64(C_RHO))
    else:
        OUT[r, O_OMD] = math.nan
        OUT[r, O_VELD] = math.nan
    S[S_NREC] = r + 1


@njit
def write_event_row(EV, S, t, old, new, et, u, up0, up1, phi, phip, phit, D, taun):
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
def compact(HT, HY, HFM, HFP, S, FS, P):
    """Drop history nodes older than the delayed point (keeping two before it)."""
    n = S[S_N]
    k = S[S_SHINT] - 2
    if k <= 0:
        return False
    S[S_N] = stepper.compact_rows(HT, HY, HFM, HFP, k, n)
    S[S_SHINT] -= k
    return True


# -- the engine's interface: state algebra and breaking points ------------------------------
@njit
def axpy(y, a, k):
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3],
            y[4] + a * k[4])


@njit
def combine(y, s, k1, k2, k3, k4):
    """RK4's combination; phi_top (driven by the held top speed) moves linearly."""
    s6 = s / 6.0
    return (y[0] + s6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            y[1] + s6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            y[2] + s6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            y[3] + s6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            y[4] + s * k1[4])


@njit
def zero_f(f):
    return 0.0, 0.0, 0.0, 0.0, 0.0


@njit
def valid(aux):
    return math.isfinite(aux[1])


@njit
def too_long(aux):
    return aux[1] == math.inf


@njit
def check(r, P):
    y = r[0]
    bound = P[P_BOUND]
    if not math.isfinite(r[2][1]):
        return ST_NO_ROOT
    if not (abs(y[0]) < bound and abs(y[1]) < bound and abs(y[2]) < bound
            and abs(y[3]) < bound and abs(r[2][0]) < bound):
        return ST_UNBOUNDED
    return ST_DONE


@njit
def delayed_phase(t, y, P):
    return delayed_phase_of(t, y[2], P)


@njit
def phase_event(t, y, P):
    return phase_of(t, y[2], P)


@njit
def bp_next(v, t, y, P):
    return phase_of(t, y[2], P)


@njit
def bp_arrived(v, t, y, P):
    xd = delayed_phase_of(t, y[2], P)
    return v <= xd + 2.0 * bp_tol(xd)


@njit
def bp_dedupe(x):
    return bp_tol(x)


# -- templates: the law's part (instantiated per law, ``L`` the law's kernel) ----------------
TEMPLATES: dict = {}


def template(fn=None, *, inline: bool = False):
    """Mark ``fn`` as a template of this model (compiled per law by :func:`instance`)."""
    if fn is None:
        return lambda f: template(f, inline=inline)
    TEMPLATES[fn.__name__] = (fn, inline)
    return fn


@template(inline=True)  # four times a step (RK4), with six arrays: see jit.njit
def evaluate(mode, t, u, up, phip, phi, phit, HT, HY, HFM, HFP, S, P):
    """(u'', phi'', D, sigma) at (t, state) in ``mode``: delay, surface, depth, field."""
    sig = solve_sigma(HT, HY, HFM, HFP, S, t, phi, P, L.DELAYED)
    if not math.isfinite(sig):
        return math.nan, math.nan, math.nan, sig
    rho_d = _hval(HT, HY, HFM, HFP, S[S_SHINT], sig, np.int64(C_RHO))
    if L.held(mode) == 2:
        # the rotation held off bottom: the blade stays at one angle, over the surface the
        # last node left there (coupled_delay.surface_node), so the depth of cut is taken
        # from that surface, not from the one a blade earlier (they differ after the string
        # pulled a stuck bit up out of its cut: it lands where it left); how far that cut
        # lies below the rock ahead goes to the law's slot (its slip rule)
        m = S[S_N] - 1
        rho_own = HY[m, C_RHO] + P[P_V0] * (HT[m] - sig)
        if P_HELD >= 0:
            P[P_HELD] = rho_own - rho_d
        rho_d = rho_own
    D = depth_offset(u, t - sig, rho_d, P)
    if mode == RIDE:  # the law's mode riding the rock surface: its motion into P
        _ride_motion(HT, HY, HFM, HFP, S[S_SHINT], sig, up, phip, phi - phit, D, P)
    upp, phipp = L.accelerations(mode, up, phip, phi, phit, D, P)
    return upp, phipp, D, sig


@template
def _ride_motion(HT, HY, HFM, HFP, k, sig, up, phip, tw, D, P):
    """The surface's motion under a riding blade and the string's twist tw into P's riding
    slots (a law's RIDE mode and its transitions read them: coupled_delay.surface_motion)."""
    (P[P_RIDE], P[P_RIDE + 1], P[P_RIDE + 2], P[P_RIDE + 3]) = surface_motion(
        HT, HY, HFM, HFP, k, sig, up, phip, D, P)
    P[P_RIDE + 4] = tw


@template
def _ride_at(HT, HY, HFM, HFP, S, sig, up, phip, tw, D, P):
    """:func:`_ride_motion` at an event point (delayed time sig: its segment found from the
    hint), before the law's transition there, which may enter the riding mode."""
    n = S[S_N]
    k = hist_find(HT, np.int64(0), n, S[S_SHINT], sig)
    if k >= 0 and k < n - 1:
        _ride_motion(HT, HY, HFM, HFP, k, sig, up, phip, tw, D, P)


@template(inline=True)
def node(HT, HY, HFM, HFP, S, FS, P):
    n = S[S_N] - 1
    up = HY[n, C_UP]
    phip = HY[n, C_PHIP]
    dphit = P[P_OMTOP] - P[P_OM0]
    return (HT[n], (HY[n, C_U], up, HY[n, C_PHI], phip, HY[n, C_PHIT]),
            (up, HFP[n, C_UP], phip, HFP[n, C_PHIP], dphit), (FS[FS_D], FS[FS_SIG]))


@template(inline=True)
def rhs(mode, t, y, a_prev, same_time, HT, HY, HFM, HFP, S, FS, P):
    a, b, D, sig = evaluate(mode, t, y[0], y[1], y[3], y[2], y[4], HT, HY, HFM, HFP, S, P)
    return (y[1], a, y[3], b, P[P_OMTOP] - P[P_OM0]), (D, sig)


@template(inline=True)
def finish(mode, s, et, t, y0, f0, ye, a4, HT, HY, HFM, HFP, S, FS, P):
    a, b, D, sig = evaluate(mode, t + s, ye[0], ye[1], ye[3], ye[2], ye[4], HT, HY, HFM, HFP,
                            S, P)
    return ye, (ye[1], a, ye[3], b, P[P_OMTOP] - P[P_OM0]), (D, sig)


@template
def closed(mode):
    return L.held(mode) != 0


@template(inline=True)
def closed_step(mode, s, et, t, y0, f0, a0, HT, HY, HFM, HFP, S, FS, P):
    """The rotation held (the law's ``held`` modes): on bottom the bit is held axially
    (u'' from the node, zero), off bottom it falls freely."""
    u, up, phi, phip, phit = y0
    dphit = P[P_OMTOP] - P[P_OM0]
    acc = f0[1]
    ue = u + s * up + 0.5 * s * s * acc
    upe = up + s * acc
    phie = phi - P[P_OM0] * s
    phite = phit + dphit * s
    a, b, D, sig = evaluate(mode, t + s, ue, upe, phip, phie, phite, HT, HY, HFM, HFP, S, P)
    return (ue, upe, phie, phip, phite), (upe, a, phip, b, dphit), (D, sig)


@template
def max_step(mode, method, t, y, f, aux, HT, HY, HFM, HFP, S, FS, P):
    """At most h_max; at most half the delay while the bit turns; the law's limit."""
    hmax = P[P_HMAX]
    if L.held(mode) == 0:
        hmax = min(hmax, 0.5 * FS[FS_TAUN])
    return min(hmax, L.max_step(mode, y[1], P))


@template  # every step: see jit.njit
def event_value(et, mode, method, y, f, aux, P):
    if mode == RIDE:  # riding: the contact force follows from u'' at this state
        P[P_RIDE + 5] = f[1]
    return L.event_value(et, mode, method, y[1], y[3], y[2], y[4], aux[0], P)


@template
def switch_changes(et, mode, method, y, f, aux, P):
    """Whether the switch at the node for event et changes the mode or the state."""
    new, snap = L.transition(et, mode, method, y[1], aux[0], P)
    return new != mode or not (math.isnan(snap) or snap == y[1])


@template
def bp_carry(mode):
    return L.off_bottom(mode)


@template
def transition(et, mode, method, t, y, f, aux, HT, HY, HFM, HFP, S, FS, P):
    """(new mode, state and right derivatives) after event et at (t, y): the law's new
    mode and snapped u'; a held rotation starts at phi' = -omega0."""
    if RIDE >= 0:  # the surface's motion here, for a transition into riding
        _ride_at(HT, HY, HFM, HFP, S, aux[1], y[1], y[3], y[2] - y[4], aux[0], P)
    new, snap = L.transition(et, mode, method, y[1], aux[0], P)
    up1 = y[1] if math.isnan(snap) else snap
    phip1 = -P[P_OM0] if L.held(new) != 0 else y[3]
    ar, br = L.accelerations(new, up1, phip1, y[2], y[4], aux[0], P)
    return (new, (y[0], up1, y[2], phip1, y[4]),
            (up1, ar, phip1, br, P[P_OMTOP] - P[P_OM0]))


@template(inline=True)  # every step: see jit.njit
def commit(HT, HY, HFM, HFP, S, FS, P, t, yl, fl, yr, fr, aux, mode_left, mode_right):
    """Append a node (left derivatives fl of mode_left; right fr of mode_right)."""
    n = S[S_N]
    u = yl[0]
    upl = yl[1]
    up = yr[1]
    phi = yl[2]
    phip = yr[3]
    phit = yl[4]
    D, sig = aux
    dphit = P[P_OMTOP] - P[P_OM0]
    on_left = not L.off_bottom(mode_left)
    on_right = not L.off_bottom(mode_right)
    # on bottom the surface is the bit path: surface_node's first line, without the call (a
    # call of a non-inlined kernel function with its six arrays: the bit kernel alone went
    # from 1.17 to 1.04 us a step on well-3km, benchmarks/bench_string.py parts)
    if on_left:
        rho_l, drho_l = u, upl
    else:
        rho_l, drho_l = surface_node(np.bool_(False), np.int64(-1), t, u, upl, phi, phip, sig,
                                     HT, HY, HFM, HFP, S, P)
    if on_right:
        rho_r, drho_r = u, up
    else:
        rho_r, drho_r = surface_node(np.bool_(False), np.int64(1), t, u, up, phi, phip, sig, HT,
                                     HY, HFM, HFP, S, P)
    HT[n] = t
    HY[n, C_U] = u
    HY[n, C_UP] = up
    HY[n, C_PHI] = phi
    HY[n, C_PHIP] = phip
    HY[n, C_RHO] = rho_r if on_right else rho_l
    HY[n, C_PHIT] = phit
    HFM[n, C_U] = upl
    HFM[n, C_UP] = fl[1]
    HFM[n, C_PHI] = phip
    HFM[n, C_PHIP] = fl[3]
    HFM[n, C_RHO] = drho_l
    HFM[n, C_PHIT] = dphit
    HFP[n, C_U] = up
    HFP[n, C_UP] = fr[1]
    HFP[n, C_PHI] = phip
    HFP[n, C_PHIP] = fr[3]
    HFP[n, C_RHO] = drho_r
    HFP[n, C_PHIT] = dphit
    FS[FS_SIG] = sig
    FS[FS_TAUN] = t - sig
    FS[FS_D] = D
    S[S_N] = n + 1


@template
def write_event(EV, S, t, old, new, et, yl, yr, aux, P):
    write_event_row(EV, S, t, old, new, et, yl[0], yl[1], yr[1], yl[2], yr[3], yl[4], aux[0],
                    t - aux[1])


@template
def switch_at_node(et, mode, method, t, sbest, y, f, aux, HT, HY, HFM, HFP, EV, S, FS, P):
    """Event at the current node: the law's new mode, the node's right values, the event."""
    n = S[S_N]
    u, up, phi, phip, phit = y
    D0 = aux[0]
    if RIDE >= 0:
        _ride_at(HT, HY, HFM, HFP, S, FS[FS_SIG], up, phip, phi - phit, D0, P)
    new, snap = L.transition(et, mode, method, up, D0, P)
    up1 = up if math.isnan(snap) else snap
    phip1 = -P[P_OM0] if L.held(new) != 0 else phip
    HY[n - 1, C_UP] = up1
    HY[n - 1, C_PHIP] = phip1
    a, b = L.accelerations(new, up1, phip1, phi, phit, D0, P)
    HFP[n - 1, C_U] = up1
    HFP[n - 1, C_UP] = a
    HFP[n - 1, C_PHI] = phip1
    HFP[n - 1, C_PHIP] = b
    if not L.off_bottom(new):
        HY[n - 1, C_RHO] = u
        HFP[n - 1, C_RHO] = up1
    else:
        # off bottom from here: the right slope is the carried surface's (with the new phi'),
        # found on the delayed segment of this node's sigma
        k0 = S[S_SHINT]
        ks = hist_find(HT, np.int64(0), n, k0, FS[FS_SIG])
        if ks >= 0:
            S[S_SHINT] = ks
            HFP[n - 1, C_RHO] = surface_node(np.bool_(False), np.int64(1), t, u, up1, phi, phip1,
                                             FS[FS_SIG], HT, HY, HFM, HFP, S, P)[1]
        S[S_SHINT] = k0
    write_event_row(EV, S, t, mode, new, et, u, up, up1, phi, phip1, phit, D0, FS[FS_TAUN])
    return new


@template
def set_weight(w_in, HT, HY, HFP, S, FS, P):
    """Hold the extra weight on bit w_in = (W - W0)/W_scale from now on (in place).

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
    a, b = L.accelerations(S[S_MODE], HY[n, C_UP], HY[n, C_PHIP], HY[n, C_PHI], HY[n, C_PHIT],
                           FS[FS_D], P)
    HFP[n, C_UP] = a
    HFP[n, C_PHIP] = b
    if step_input and BREAKING_POINTS:
        push_breaking_point(FS, S, phase_of(HT[n], HY[n, C_PHI], P),  # noqa: F821
                            np.int64(1))


# -- instances ------------------------------------------------------------------------------
_INSTANCES: dict = {}
_SOURCES = ("numerics/coupled_model.py", "numerics/coupled_delay.py", "numerics/stepper.py",
            "numerics/hermite.py",
            "numerics/rootfind.py", "physics/laws/base.py", "jit.py")


def law_sources(law) -> tuple:
    """Files of the law's kernel (relative to fmu_drill, or absolute for a third-party one)."""
    if law.sources:
        return tuple(law.sources)
    f = getattr(law.kernel, "__file__", None)
    return (f,) if f else ()


def instance(law) -> types.ModuleType:
    """The coupled model compiled for ``law`` (a :class:`~fmu_drill.physics.laws.BitLaw`;
    built once per process): a module with every function above, the law's kernel as ``L``,
    the engine's ``advance`` and ``push_breaking_point``, and the law's ``mode_event``,
    ``event_tol`` and ``initial_mode``."""
    G = _INSTANCES.get(law.name)
    if G is not None and G.L is law.kernel:
        return G
    safe = "".join(c if c.isalnum() else "_" for c in law.name)
    G = types.ModuleType(f"{__name__}__{safe}")
    G.__dict__.update({k: v for k, v in globals().items() if not k.startswith("__")})
    G.__dict__["__name__"] = G.__name__
    sys.modules[G.__name__] = G  # (numba's disk cache imports a function's module by name)
    G.L = law.kernel
    G.law = law
    # a law's mode riding the rock surface and its P slots (coupled_delay.surface_motion's
    # motion, then u''), or none (-1)
    G.RIDE = int(getattr(law.kernel, "RIDE", -1))
    G.P_RIDE = int(getattr(law.kernel, "P_RIDE", 0))
    G.P_HELD = int(getattr(law.kernel, "P_HELD", -1))  # (the held rotation's slot, or none)
    tag = f"{safe}_{source_key(*_SOURCES, *law_sources(law))}"
    for name, (fn, inline) in TEMPLATES.items():
        setattr(G, name, instantiate(fn, G.__dict__, tag, inline))
    G.BREAKING_POINTS = law.kernel.DELAYED  # (a law without delay has none)
    G.mode_event = law.kernel.mode_event
    G.event_tol = law.kernel.event_tol
    G.initial_mode = law.kernel.initial_mode
    stepper.build(G, tag)
    _INSTANCES[law.name] = G
    return G


def rgd():
    """The instance of the default law (RGD)."""
    from ..physics.laws import get

    return instance(get("rgd"))


__all__ = ["instance", "rgd", "NC", "C_U", "C_UP", "C_PHI", "C_PHIP", "C_RHO", "C_PHIT",
           "FS_SIG", "FS_TAUN", "FS_D", "FS_BP", "N_BP", "N_BP_LEVELS", "N_SINT", "N_FS",
           "OUT_COLS", "EV_COLS", "W_JUMP_TRACK", "phase_of", "delayed_phase_of"]
