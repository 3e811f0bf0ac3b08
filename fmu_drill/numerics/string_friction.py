"""Coulomb wall friction along a drill string, at the faces of the CFL-1 wave step.

The wall friction of MODEL.md section 9 acts on every part of the string. In the wave step
(:mod:`.string_stepper`) it acts at the cell **faces**: each interior face of a line carries
the friction of the string between the centres of its two cells (the first and the last face
also the half cells at the ends, and the last face the part lumped in the bit model), as a
point contact between two exact wave lines. At a face with the impedances Z_u above and Z_l
below, the values crossing it after the transport, x (a entering the lower cell) and y (b
entering the upper cell), meet at the face speed

    w_free = (Z_l x + Z_u y) / (Z_u + Z_l)                (no friction: the exact junction)

and a friction force F (torque for torsion) at the face makes it w = w_free - F / (Z_u + Z_l)
and the crossing values x - 2 F/(Z_u + Z_l), y - 2 F/(Z_u + Z_l). The law is set-valued
Coulomb, solved exactly (implicitly) at every step:

* the face was at rest (its slip speed zero in the last step, both families): it stays at
  rest, w = 0 exactly, while the force that holds it, |F0| = |w_free| (Z_u + Z_l), is within
  the static capacity mu_s P (torsion: mu_s P r_o; P the normal force of the face's span);
* otherwise the kinetic capacity acts along the direction of the last step's combined slip:
  cap = mu_d P |u_own| / sqrt(u_own^2 + u_other^2), with u_own this family's slip speed
  (torsion: r_o omega; axial: v) and u_other the other family's at the same place; the face
  stops (w = 0) when cap >= |F0| (the force cannot reverse the motion), else F = cap sign(F0).
  Rotating therefore lowers the axial drag (the axial share of mu_d P is v / |slip|).
* optionally (``stribeck`` > 0 [m/s]) mu_d becomes mu_d + (mu_s - mu_d) exp(-|slip|/v_s) of
  the last step's slip speed.

The work F w dt of every face is added to the line's dissipated friction work, so that work
in = stored + dissipated holds to round-off (docs/string.md).

Storage (logical order, one column per face: column j is the face between logical cells j-1
and j, j = 1 .. n-1; column 0 holds line-level values): the per-cell parameters CP of the line
carry :data:`N_CP` rows (weights Z_l/(Z_u+Z_l), Z_u/(Z_u+Z_l), Z_u + Z_l, static and kinetic
capacity, the own and the other family's speed-to-slip factors, the other family's face
index; column 0 of row :data:`CP_ZW_L`: the Stribeck speed) and the per-cell state CS
:data:`N_CS` rows (face speed of the last step, friction force of the last step, the other
family's face speed; column 0 of row :data:`CS_FORCE`: the dissipated work [J]).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit

CP_ZW_L, CP_ZW_U, CP_ZS, CP_CAPS, CP_CAPD, CP_SELF, CP_OTHER, CP_MAP = range(8)
N_CP = 8
CS_W, CS_FORCE, CS_VO = range(3)
N_CS = 3


@njit(inline=True)
def _face(x, y, j, CP, CS, vs, hscale):
    """One face: the crossing values (x, y) -> their new values; CS updated."""
    zs = CP[CP_ZS, j]
    wf = CP[CP_ZW_L, j] * x + CP[CP_ZW_U, j] * y
    f0 = wf * zs
    u_own = CS[CS_W, j] * CP[CP_SELF, j]
    u_oth = CS[CS_VO, j] * CP[CP_OTHER, j]
    s = math.sqrt(u_own * u_own + u_oth * u_oth)
    if s == 0.0:
        cap = CP[CP_CAPS, j] * hscale
    else:
        capd = CP[CP_CAPD, j]
        if vs > 0.0:
            capd += (CP[CP_CAPS, j] - capd) * math.exp(-s / vs)
        cap = capd * (abs(u_own) / s) * hscale
    if abs(f0) <= cap:
        CS[CS_W, j] = 0.0
        CS[CS_FORCE, j] = f0
        return x - 2.0 * wf, y - 2.0 * wf, 0.0
    f = cap if f0 > 0.0 else -cap
    w = wf - f / zs
    CS[CS_W, j] = w
    CS[CS_FORCE, j] = f
    d = 2.0 * f / zs
    return x - d, y - d, f * w


@njit
def face_pass(F, n, nsec, off, ring, cp0, cs0, h, hscale, I):  # noqa: E741
    """The friction of every interior face of a line, in logical order, after the
    transport of a step of length ``h`` [s] (``hscale``: the share of a full step's impulse,
    1 for a CFL-1 step). ``off``: where the section offsets start in I, ``ring``: where the
    ring offsets start (0 in the logical layout: ``ring`` < 0), ``cp0``/``cs0``: where CP
    and CS start in F."""
    CP = F[cp0:cp0 + N_CP * n].reshape((N_CP, n))
    CS = F[cs0:cs0 + N_CS * n].reshape((N_CS, n))
    vs = CP[CP_ZW_L, 0]
    work = 0.0
    ib_prev = -1  # index in F of b of the cell above the face
    for k in range(nsec):
        o = I[off + k]
        n1 = I[off + k + 1] - o
        r = I[ring + k] if ring >= 0 else 0
        ia = n1 - r if r > 0 else 0  # slot of a of local cell 0
        ib = r  # slot of b of local cell 0
        for jl in range(n1):
            j = o + jl
            if j > 0:
                x, y, dw = _face(F[o + ia], F[ib_prev], j, CP, CS, vs, hscale)
                F[o + ia] = x
                F[ib_prev] = y
                work += dw
            ib_prev = n + o + ib
            ia += 1
            if ia == n1:
                ia = 0
            ib += 1
            if ib == n1:
                ib = 0
    CS[CS_FORCE, 0] += work * h


@njit
def exchange(Ft, nt, Fa, na, cpt, cst, cpa, csa):
    """The other family's face speed at each face of both lines (the torsional line's
    ``Ft`` with ``nt`` cells, CP at ``cpt`` and CS at ``cst``; the axial one's likewise),
    after both stepped: the lag of one step in the combined slip direction."""
    CPt = Ft[cpt:cpt + N_CP * nt].reshape((N_CP, nt))
    CSt = Ft[cst:cst + N_CS * nt].reshape((N_CS, nt))
    CPa = Fa[cpa:cpa + N_CP * na].reshape((N_CP, na))
    CSa = Fa[csa:csa + N_CS * na].reshape((N_CS, na))
    for j in range(1, nt):
        CSt[CS_VO, j] = CSa[CS_W, int(CPt[CP_MAP, j])]
    for j in range(1, na):
        CSa[CS_VO, j] = CSt[CS_W, int(CPa[CP_MAP, j])]


def face_parameters(z_cells: np.ndarray, cap_static: np.ndarray, cap_kinetic: np.ndarray,
                    self_factor: np.ndarray, other_factor: np.ndarray,
                    other_index: np.ndarray, stribeck: float = 0.0) -> np.ndarray:
    """The :data:`N_CP` x n rows of a line's friction parameters (column j: face j between
    cells j-1 and j; column 0 unused but for the Stribeck speed) from the cells' impedances
    and the per-face capacities (static, kinetic) [N or N m], speed-to-slip factors and the
    other family's face index."""
    z = np.asarray(z_cells, dtype=float)
    n = z.size
    P = np.zeros((N_CP, n))
    if n > 1:
        zu, zl = z[:-1], z[1:]
        zs = zu + zl
        P[CP_ZW_L, 1:] = zl / zs
        P[CP_ZW_U, 1:] = zu / zs
        P[CP_ZS, 1:] = zs
    for row, v in ((CP_CAPS, cap_static), (CP_CAPD, cap_kinetic), (CP_SELF, self_factor),
                   (CP_OTHER, other_factor), (CP_MAP, other_index)):
        v = np.asarray(v, dtype=float)
        P[row, 1:] = v[1:] if v.size == n else v
    P[CP_ZW_L, 0] = stribeck
    return P


__all__ = ["face_pass", "exchange", "face_parameters", "N_CP", "N_CS", "CP_ZW_L", "CP_ZW_U",
           "CP_ZS", "CP_CAPS", "CP_CAPD", "CP_SELF", "CP_OTHER", "CP_MAP", "CS_W", "CS_FORCE",
           "CS_VO"]
