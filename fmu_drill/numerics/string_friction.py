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
family's face speed; column 0 of row :data:`CS_FORCE`: the dissipated work [J]). A line
with an end inertia (the lumped BHA off bottom) gives it a contact of its own: its static and
kinetic capacities in column 0 of rows :data:`CP_CAPS`, :data:`CP_CAPD` (:func:`end_friction`).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit

CP_ZW_L, CP_ZW_U, CP_ZS, CP_CAPS, CP_CAPD, CP_SELF, CP_OTHER, CP_MAP, CP_IZS = range(9)
N_CP = 9
CS_W, CS_FORCE, CS_VO = range(3)
N_CS = 3


@njit(inline=True)
def _cap(caps, capd, u_own, u_oth, vs):
    """The face's capacity now: static at rest (both families' slip zero in the last step),
    else kinetic (Stribeck, vs > 0: of the slip speed) along the own family's share of the
    slip."""
    s2 = u_own * u_own + u_oth * u_oth
    rest = s2 == 0.0
    s = math.sqrt(s2)
    c = capd
    if vs > 0.0:
        c = capd + (caps - capd) * math.exp(-s / vs)
    share = 1.0 if u_oth == 0.0 else abs(u_own) / (1.0 if rest else s)
    return caps if rest else c * share


@njit(inline=True)
def _cap_coulomb(caps, capd, u_own, u_oth):
    """:func:`_cap` without the Stribeck decay (no exp: the loop vectorises)."""
    s2 = u_own * u_own + u_oth * u_oth
    rest = s2 == 0.0
    share = 1.0 if u_oth == 0.0 else abs(u_own) / math.sqrt(1.0 if rest else s2)
    return caps if rest else capd * share


@njit(inline=True)
def _face(x, y, cap, wl, wu, zs, izs):
    """One face: (new x, new y, face speed w, friction force f) for the capacity cap."""
    wf = wl * x + wu * y
    f0 = wf * zs
    stuck = abs(f0) <= cap
    f = f0 if stuck else (cap if wf > 0.0 else -cap)
    d = wf if stuck else f * izs
    w = 0.0 if stuck else wf - d
    return x - 2.0 * d, y - 2.0 * d, w, f


@njit(inline=True)  # (inlined: a call would pass its seven views with reference counts)
def _run(Av, Bv, CAPS, CAPD, W, FF, VO, m, wl, wu, zs, izs, fself, fother, vs, hscale):
    """m faces whose crossing values are the contiguous Av[q] (a entering the lower cell)
    and Bv[q] (b entering the upper cell), with the same impedances and radius (one section,
    or one junction face): their capacities CAPS, CAPD and state W, FF, VO (views of the
    rows of CP and CS).

    The Coulomb loop has no branch and no reduction, so that it vectorises (SIMD: four
    faces at a time with AVX2); the work is summed once a line (:func:`_work`)."""
    if vs > 0.0:
        for q in range(m):
            cap = _cap(CAPS[q], CAPD[q], W[q] * fself, VO[q] * fother, vs) * hscale
            Av[q], Bv[q], W[q], FF[q] = _face(Av[q], Bv[q], cap, wl, wu, zs, izs)
    else:
        for q in range(m):
            cap = _cap_coulomb(CAPS[q], CAPD[q], W[q] * fself, VO[q] * fother) * hscale
            Av[q], Bv[q], W[q], FF[q] = _face(Av[q], Bv[q], cap, wl, wu, zs, izs)


@njit(nrt=False, reassoc=True)
def _work(FF, W, m):
    """sum(FF[q] W[q]) over the faces stepped (the rows in logical order, contiguous): the
    work per unit time. Reassociated (a vectorised reduction: four AVX2 accumulators, 16
    partial sums; about 0.14 ns a face in a scratch loop, against about 0.3 for the scalar
    sum a run it replaced, one-off): equal to the plain-Python sum to round-off, not bit for
    bit; nothing in the dynamics reads it."""
    work = 0.0
    for q in range(m):
        work += FF[q] * W[q]
    return work


@njit(inline=True)
def _faces_from(F, cp0, cs0, n, ia, ib, j, m, vs, hscale):
    """Faces j .. j+m-1 (the same impedances and radius), a at F[ia ...], b at F[ib ...];
    the rows of CP start at F[cp0], those of CS at F[cs0] (n columns each)."""
    c = cp0 + j
    s = cs0 + j
    _run(F[ia:ia + m], F[ib:ib + m], F[c + CP_CAPS * n:c + CP_CAPS * n + m],
         F[c + CP_CAPD * n:c + CP_CAPD * n + m], F[s + CS_W * n:s + CS_W * n + m],
         F[s + CS_FORCE * n:s + CS_FORCE * n + m], F[s + CS_VO * n:s + CS_VO * n + m],
         m, F[c + CP_ZW_L * n], F[c + CP_ZW_U * n], F[c + CP_ZS * n],
         F[c + CP_IZS * n], F[c + CP_SELF * n], F[c + CP_OTHER * n], vs, hscale)


@njit(inline=True)
def _face_at(F, cp0, cs0, n, ia, ib, j, vs, hscale):
    """Face j alone (a junction face: its own impedances and radius), a at F[ia], b at
    F[ib]: :func:`_run` of one face without the views and the loop's set-up."""
    c = cp0 + j
    s = cs0 + j
    u_own = F[s + CS_W * n] * F[c + CP_SELF * n]
    u_oth = F[s + CS_VO * n] * F[c + CP_OTHER * n]
    caps, capd = F[c + CP_CAPS * n], F[c + CP_CAPD * n]
    cap = (_cap(caps, capd, u_own, u_oth, vs) if vs > 0.0
           else _cap_coulomb(caps, capd, u_own, u_oth)) * hscale
    F[ia], F[ib], F[s + CS_W * n], F[s + CS_FORCE * n] = _face(
        F[ia], F[ib], cap, F[c + CP_ZW_L * n], F[c + CP_ZW_U * n], F[c + CP_ZS * n],
        F[c + CP_IZS * n])


@njit(numpy_errors=True, nrt=False)  # (divisors: a slip speed > 0)
def face_pass(F, n, nsec, off, woff, cp0, cs0, h, hscale, I):  # noqa: E741
    """The friction of every interior face of a line, in logical order, after the
    transport of a step of length ``h`` [s] (``hscale``: the share of a full step's impulse,
    1 for a CFL-1 step). ``off``: where the section offsets start in I, ``woff``: where the
    window offset s is in I (the logical layout: ``woff`` < 0, s = 0; a of cell i in slot
    n - s + i, b in 2 n + s + i: string_stepper), ``cp0``/``cs0``: where CP and CS start in F.
    The faces of a section in contact are one contiguous run, a junction face alone."""
    vs = F[cp0 + CP_ZW_L * n]
    j0 = int(F[cp0 + CP_MAP * n])  # the first face in contact (faces above it carry nothing)
    r = I[woff] if woff >= 0 else 0
    ia = n - r  # a of cell i in slot ia + i, b in ib + i
    ib = 2 * n + r
    for k in range(nsec):
        o = I[off + k]
        e = I[off + k + 1]
        if k > 0 and o >= j0:  # the junction face: a of this section's first cell, b of
            # the last cell above
            _face_at(F, cp0, cs0, n, ia + o, ib + o - 1, o, vs, hscale)
        j = max(o + 1, j0)  # faces j .. e-1: a of cell j, b of cell j - 1
        if j < e:
            _faces_from(F, cp0, cs0, n, ia + j, ib + j - 1, j, e - j, vs, hscale)
    jw = max(1, j0)  # the work of the faces stepped (those above carry no force)
    F[cs0 + CS_FORCE * n] += _work(F[cs0 + CS_FORCE * n + jw:cs0 + (CS_FORCE + 1) * n],
                                   F[cs0 + CS_W * n + jw:cs0 + (CS_W + 1) * n], n - jw) * h


@njit(inline=True)
def end_friction(num, den, w0, caps, capd):
    """The end inertia's wall contact (the lumped BHA off bottom) over a step of the
    trapezoidal rule den w1 = num - F: (w1, F). At rest it stays at rest while |num| is within
    the static capacity; sliding, the kinetic capacity opposes it and it stops rather than
    reverse."""
    if w0 == 0.0 and abs(num) <= caps:
        return 0.0, num
    f = capd if num > 0.0 else -capd
    w1 = (num - f) / den
    if (w1 > 0.0) != (num > 0.0) or abs(num) <= capd:
        return 0.0, num
    return w1, f


@njit(nrt=False)
def exchange(Ft, nt, Fa, na, cpt, cst, cpa, csa, Mt, Ma):
    """The other family's face speed at each face of both lines (the torsional line's
    ``Ft`` with ``nt`` cells, CP at ``cpt`` and CS at ``cst``, ``Mt`` its map: the axial
    face each of its faces reads; the axial one's likewise), after both stepped: the lag of
    one step in the combined slip direction."""
    jt = max(1, int(Ft[cpt + CP_MAP * nt]))  # (the faces in contact)
    ja = max(1, int(Fa[cpa + CP_MAP * na]))
    Vt = Ft[cst + CS_VO * nt + jt:cst + (CS_VO + 1) * nt]  # (views, no reshape; indices
    Va = Fa[csa + CS_VO * na + ja:csa + (CS_VO + 1) * na]  # from 0: no wraparound test)
    Wt = Ft[cst + CS_W * nt:cst + (CS_W + 1) * nt]
    Wa = Fa[csa + CS_W * na:csa + (CS_W + 1) * na]
    Mt = Mt[jt:]
    Ma = Ma[ja:]
    for q in range(Vt.size):
        Vt[q] = Wa[Mt[q]]
    for q in range(Va.size):
        Va[q] = Wt[Ma[q]]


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
        P[CP_IZS, 1:] = 1.0 / zs
    for row, v in ((CP_CAPS, cap_static), (CP_CAPD, cap_kinetic), (CP_SELF, self_factor),
                   (CP_OTHER, other_factor), (CP_MAP, other_index)):
        v = np.asarray(v, dtype=float)
        P[row, 1:] = v[1:] if v.size == n else v
    P[CP_ZW_L, 0] = stribeck
    P[CP_MAP, 0] = first_contact(P)
    return P


def first_contact(P: np.ndarray, lo: float | None = None) -> float:
    """The first face the face pass steps: the first with a static capacity > 0, the lowest
    face (n - 1) at the latest (its speed tells whether the wall holds the string's bottom),
    ``lo`` at the latest (a face the other family's faces in contact read). Faces above it
    carry no capacity: stepped, they would leave the crossing values as they are (a force of
    zero) and only record their speed, which nothing reads."""
    n = P.shape[1]
    if n < 2:
        return 1.0
    hit = np.flatnonzero(P[CP_CAPS, 1:] > 0.0)
    j0 = min(int(hit[0]) + 1 if hit.size else n - 1, n - 1)
    return float(j0 if lo is None else min(j0, int(lo)))


def close_contacts(Pt: np.ndarray, Pa: np.ndarray) -> None:
    """Both families' first faces (:func:`first_contact`, row CP_MAP column 0) lowered until
    each family steps every face that the other's stepped faces read (their CP_MAP)."""
    for _ in range(Pt.shape[1] + Pa.shape[1]):
        jt, ja = int(Pt[CP_MAP, 0]), int(Pa[CP_MAP, 0])
        lo_a = Pt[CP_MAP, jt:].min() if jt < Pt.shape[1] else ja
        lo_t = Pa[CP_MAP, ja:].min() if ja < Pa.shape[1] else jt
        Pt[CP_MAP, 0] = first_contact(Pt, lo_t)
        Pa[CP_MAP, 0] = first_contact(Pa, lo_a)
        if int(Pt[CP_MAP, 0]) == jt and int(Pa[CP_MAP, 0]) == ja:
            return


__all__ = ["face_pass", "exchange", "end_friction", "face_parameters", "first_contact",
           "close_contacts", "N_CP", "N_CS",
           "CP_ZW_L", "CP_ZW_U",
           "CP_ZS", "CP_CAPS", "CP_CAPD", "CP_SELF", "CP_OTHER", "CP_MAP", "CP_IZS", "CS_W",
           "CS_FORCE", "CS_VO"]
