"""The RGD law's linear part for the analyzers: the Jacobians of the field along a path and
the saltation matrices at its events (the law's record names them; :mod:`.rgd` is the law)."""

from __future__ import annotations

import math

import numpy as np

from ..friction import arctan_slope
from .rgd import (
    AIR,
    AIRSTICK,
    BSTICK,
    MODE_NAMES,
    P_BETA,
    P_EPS,
    P_FROZEN,
    P_LAM,
    P_N,
    P_OM0,
    P_PSI,
    P_TAUS,
    P_V0,
    P_WIN,
    RIDE,
    SLIDE,
    SLIP_MODES,
    SMOOTH,
    STICK,
)


def jacobians(mode: int, up: float, phip: float, D: float, omega_d: float, vel_d: float,
              P: np.ndarray):
    """(A, B, Bu) of the field at one point, state z = (u, u', phi, phi', phi_top).

    A = d f/d z(t), B = d f/d z(t - tau_n), Bu = d f/d (omega_top, w_in). The delay is
    eliminated through (10): d tau_n/d phi = -1/omega~, d tau_n/d phi~ = 1/omega~, with
    omega~ = omega0 + phi'(t - tau_n) the bit speed one blade earlier, and D depends on tau_n
    through d D/d tau_n = v0 + rho'(t - tau_n) = ``vel_d`` (the surface slope; the delayed
    u slot of B is the surface rho~, which equals u~ unless the previous pass was off bottom).
    Frozen delay: tau_n is fixed and these terms vanish. Off bottom D is clamped (no D terms).
    """
    A = np.zeros((5, 5))
    B = np.zeros((5, 5))
    Bu = np.zeros((5, 2))
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    Bu[4, 0] = 1.0
    n, psi, beta = P[P_N], P[P_PSI], P[P_BETA]
    dD = np.zeros(5)
    dDd = np.zeros(5)
    if mode != AIR and mode != AIRSTICK:
        dD[0] = 1.0
        dDd[0] = -1.0
        if P[P_FROZEN] == 0.0 and omega_d > 1e-12 * P[P_OM0]:
            dD[2] = -vel_d / omega_d
            dDd[2] = vel_d / omega_d
    dg = np.zeros(5)
    dgd = np.zeros(5)
    dg_w = 0.0
    if mode == SMOOTH:
        s = math.sqrt(n * psi)
        dg[1] = arctan_slope(P[P_LAM], P[P_EPS], (up + P[P_V0]) / s) / s
    elif mode in (SLIDE, BSTICK, STICK) and 0.0 < D - P[P_WIN] < P[P_LAM]:
        dg, dgd, dg_w = dD.copy(), dDd.copy(), -1.0
    if mode == STICK:
        return A * 0.0, B, Bu * 0.0
    if mode == AIRSTICK:
        A[2, 3] = 0.0
        Bu[1, 1] = psi * n
        return A, B, Bu
    if mode == SLIDE or mode == RIDE:
        pass  # u'' = 0 (riding: the exported Jacobian is sliding's, not the constrained one's)
    elif mode == BSTICK:
        A[1, 1] = -1.0 / P[P_TAUS]
    else:
        A[1] = psi * n * (-dD + dg)
        B[1] = psi * n * (-dDd + dgd)
        Bu[1, 1] = psi * n
    A[3] = -n * dD + n * beta * dg
    A[3, 2] -= 1.0
    A[3, 4] += 1.0
    B[3] = -n * dDd + n * beta * dgd
    Bu[3, 1] = n * beta * dg_w
    return A, B, Bu


def saltation(mode_from: int, mode_to: int, p) -> np.ndarray:
    """Jump dz+ = S dz- of the variational equation at an event from ``mode_from`` to
    ``mode_to`` (z = (u, u', phi, phi')), for the events the coupled Floquet analysis supports:

    * entering sliding from V+ or V- (u' + v0 = 0 with 0 <= F <= lambda): the generic formula
      S = I + (f+ - f-) e_{u'}^T / u''-  gives du'+ = 0 and dphi'+ = dphi'- - (beta/psi) du'-,
      independently of F;
    * leaving sliding (F = 0 to V+, F = lambda to V-): the field is continuous there, S = I.

    Other events (stick, lift-off, V+ <-> V- crossings, band modes) raise ParameterError
    naming the event.
    """
    from ...errors import ParameterError

    S = np.eye(4)
    if mode_from in SLIP_MODES and mode_to == SLIDE:
        S[1, 1] = 0.0
        S[3, 1] = -p.beta / p.psi
        return S
    if mode_from == SLIDE and mode_to in SLIP_MODES:
        return S
    raise ParameterError("event", f"{MODE_NAMES[mode_from]} -> {MODE_NAMES[mode_to]}",
                         "an entry into or exit from sliding (the saltation of other events "
                         "is not implemented)")



__all__ = ["jacobians", "saltation"]
