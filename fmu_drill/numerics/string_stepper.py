"""The CFL-1 wave step of a drill string: the one definition (both wave families).

One wave family of one string (torsional: angular velocity and torque; axial: axial velocity
and compressive force, the same equations with c_a, Z_a, k_a) is a *line* of cells stored in
two flat arrays, ``F`` (float64) and ``I`` (int64), laid out by :func:`layout`; :func:`geometry`
reads their offsets from ``I`` (ints only: the functions below pass no array records around,
which would cost numba a reference count per array and call). Everything below is
numba-compiled in the host (``fmu_drill.jit``), compiled ahead of time for the DrillString
FMU (:mod:`.string_aot`, numba.pycc: the entry points :func:`advance_to`, :func:`outputs`
and :func:`to_logical`) and runs as plain Python when numba is off (the same code, slower:
a Python loop over the cells). Users: :class:`.string_kernel.StringModel` (the in-process
string and the FMU's core), the fused drilling-system loop (:mod:`.drilling_kernel`) and
the DrillString FMU.

Scheme (docs/string.md): Riemann invariants a = omega + T/Z (down, +c) and b = omega - T/Z
(up, -c) on finite volumes aligned with the sections, upwind at CFL 1 in every section, so a
step moves every wave by exactly one cell. With CFL 1 a step moves no cell: the cells of a
line are two *sliding windows* (one for the whole line: every section steps one cell a
step) over regions of 2 n slots: after s steps (counted from the logical layout, s = 0) a
of logical cell i of a line of n cells sits in slot n - s + i and b in 2 n + s + i (the
offset ``R`` in I = s; ``N_AB`` n slots in all). Each section receives one new
a at its top and one new b at its bottom, written into the slots next to its window (the
faces: top boundary, exact junctions, bottom boundary; the value a section's top cell would
receive from the section above is the one the junction replaces). When s reaches n both
windows are copied back to the logical layout (2 n values every n steps) and s = 0: the
cells of a line, of a section and the faces between them are contiguous slots at every step
(no wrap splits a loop). Then one per-cell pass walks every cell **in logical order**, one
contiguous run per section: the distributed damping (omega times exp(-k dt),
a and b of a cell together, torque kept) and the per-cell source hook :func:`cell_source`
(a no-op today; the wall friction of MODEL.md section 9 goes there, with its per-cell
parameters ``CP`` and state ``CS`` in logical order: docs/string.md, "Per-cell terms").
A step of CFL nu < 1 (a remainder of a communication step that is not a multiple of dt)
moves the windows back to the logical layout first and smears (first order).
"""

from __future__ import annotations

import math
from types import FunctionType, SimpleNamespace

import numpy as np

from ..jit import njit
from .string_friction import CP_CAPD, CP_CAPS, CS_FORCE, end_friction, exchange, face_pass

TOP_VELOCITY, TOP_TORQUE = 0, 1
BOT_TORQUE, BOT_VELOCITY = 0, 1
# scalar state S: bottom inertia speed, top angle, bottom angle, time
S_OMB, S_PHIT, S_PHIB, S_T = range(4)
N_S = 4
# held inputs U: top speed, top torque (top = "torque"), bottom torque, bottom speed
# (bottom = "velocity"): the inputs of StringModel.set_inputs, in its state vector's order
U_OMTOP, U_TTOP, U_TBOT, U_OMBOT = range(4)
N_U = 4
# header of I: cells, sections, top kind, bottom kind, damped, per-cell source on, rows of
# the per-cell parameters CP and of the per-cell state CS, wall friction on (its rows are the
# first of CP and CS: string_friction); then the first cell of each section and the total
# (nsec + 1 entries), then the window offset R (one entry), then with the wall friction its
# face map (n uint32 in (n + 1) // 2 slots: face_map)
I_N, I_NSEC, I_TOP, I_BOT, I_DAMPED, I_SRC, I_NCP, I_NCS, I_FRIC = range(9)
I_OFF = 9
N_AB = 4  # F starts with the a and b windows' regions, 2 n slots each (N_AB n in all)
# F: a (2 n: the window and its room), b (2 n), S, U, dt, J_B, then per section Z, the
# damping factor of a full step (exp(-k dt) - 1)/2, k [1/s], the junction weights
# Z1/(Z1+Z2), Z2/(Z1+Z2) at its top (entry 0 unused), two face work rows; then CP (ncp x n)
# and CS (ncs x n)
F_DT, F_JB = 0, 1
N_FP = 2
N_SECROWS = 7
# whether the per-cell pass calls cell_source: False in the package's stepper (its hook is a
# no-op, so the branch is not compiled); with_source compiles the stepper with it set
HOOKED = False



def layout(n: int, nsec: int, ncp: int = 0, ncs: int = 0, face_map: bool = False
           ) -> tuple[int, int]:
    """(len(F), len(I)) of a line of ``n`` cells in ``nsec`` sections with ``ncp`` rows of
    per-cell parameters and ``ncs`` of per-cell state; ``face_map``: I ends with the wall
    friction's map of each face to the other family's (n uint32, two in an int64 slot)."""
    return (N_AB * n + N_S + N_U + N_FP + N_SECROWS * nsec + (ncp + ncs) * n,
            I_OFF + nsec + 2 + ((n + 1) // 2 if face_map else 0))


@njit(inline=True)
def face_map(I):  # noqa: E741
    """The wall friction's map at the end of I (:func:`layout`): entry j the other family's
    face that face j reads, as uint32 (a view of I's last (n + 1) // 2 slots). A separate
    integer row: the exchange loads no float to convert, and its stores into F cannot be
    its loads (the exchange alone 0.56 -> 0.35-0.50 us a step on the J well,
    benchmarks/bench_wall.py)."""
    o = I_OFF + I[I_NSEC] + 2
    return I[o:o + (I[I_N] + 1) // 2].view(np.uint32)


# the geometry of a line, from its header (ints only: no array, so no reference counting
# when it is passed around): G_N cells, G_NSEC sections, where S, U, the two parameters, the
# section rows (Z, HK, KD, S1, S2, INA, INB), CP and CS start in F, where R starts in I, the
# end kinds and the damped and source flags
(G_N, G_NSEC, G_S, G_U, G_P, G_Z, G_HK, G_KD, G_S1, G_S2, G_INA, G_INB, G_CP, G_CS, G_R,
 G_TOP, G_BOT, G_DAMPED, G_SRC, G_FRIC) = range(20)


@njit(inline=True)
def geometry(I):  # noqa: E741 - I is the int record
    """The :data:`G_N` ... tuple of a line (offsets into F and I)."""
    n = I[I_N]
    nsec = I[I_NSEC]
    o = N_AB * n + N_S + N_U + N_FP
    q = o + N_SECROWS * nsec
    return (n, nsec, N_AB * n, N_AB * n + N_S, N_AB * n + N_S + N_U, o, o + nsec, o + 2 * nsec,
            o + 3 * nsec, o + 4 * nsec, o + 5 * nsec, o + 6 * nsec, q, q + I[I_NCP] * n,
            I_OFF + nsec + 1, I[I_TOP], I[I_BOT], I[I_DAMPED], I[I_SRC], I[I_FRIC])


# -- the face laws --------------------------------------------------------------------------
@njit(inline=True)
def top_face(top_kind, top_val, b0, z0):
    """Top face: (a leaving the top into the first cell, the top speed) from the arriving b0;
    imposed velocity (a = 2 omega_top - b) or imposed torque (a = b + 2 T/Z)."""
    if top_kind == TOP_VELOCITY:
        return 2.0 * top_val - b0, top_val
    a_top = b0 + 2.0 * top_val / z0
    return a_top, 0.5 * (a_top + b0)


@njit(inline=True)
def junction(s1, s2, a1, b2):
    """Exact junction between sections (continuity of omega and T): from the arriving a1
    (upper cell) and b2 (lower cell), s1 = Z1/(Z1+Z2), s2 = Z2/(Z1+Z2), the leaving
    (a into the lower section, b into the upper one)."""
    w = s1 * a1 + s2 * b2
    return 2.0 * w - b2, 2.0 * w - a1


@njit(inline=True)
def bottom_speed(bot_kind, jb, omb, a_n, t_bot, zb):
    """Bottom speed at the start of a step: the imposed one (BOT_VELOCITY, t_bot is then the
    velocity), the end inertia's (jb > 0) or, without one, a - T_b/Z of the arriving a_n."""
    if bot_kind == BOT_VELOCITY:
        return t_bot
    if jb > 0.0:
        return omb
    return a_n - t_bot / zb


@njit(inline=True)
def bottom_speed_end(bot_kind, jb, h, w_b0, a_n, a_n1, t_bot, zb):
    """Bottom speed at the end of a step of length h: the imposed one, the end inertia by the
    trapezoidal rule (a_n, a_n1: arriving a at the start and end), or a_n1 - T_b/Z."""
    if bot_kind == BOT_VELOCITY:
        return t_bot
    if jb > 0.0:
        c0 = jb / h
        return ((c0 - 0.5 * zb) * w_b0 + 0.5 * zb * (a_n + a_n1) - t_bot) / (c0 + 0.5 * zb)
    return a_n1 - t_bot / zb


@njit(inline=True)
def cell_source(x, y, j, CP, CS):
    """The per-cell source term hook: (a, b) of logical cell j after this step's transport and
    damping -> their new values; CP[:, j] the cell's parameters, CS[:, j] its state (logical
    order, kept across steps). A no-op: no per-cell term yet (called only when the line's
    source flag is on). The next issue's wall friction (MODEL.md section 9) changes omega =
    (a + b)/2 of the cell by dv (a += dv, b += dv, the torque kept) and sets its stick state."""
    return x, y


# -- accessors: F and I indexed here, scalars out -------------------------------------------
@njit(inline=True)
def top_value(F, g):
    """The imposed top value: speed (top velocity) or torque."""
    return F[g[G_U] + U_OMTOP] if g[G_TOP] == TOP_VELOCITY else F[g[G_U] + U_TTOP]


@njit(inline=True)
def bottom_value(F, g):
    """The imposed bottom value: torque (bottom torque) or speed (bottom velocity)."""
    return F[g[G_U] + U_OMBOT] if g[G_BOT] == BOT_VELOCITY else F[g[G_U] + U_TBOT]


@njit(inline=True)
def top_b(F, I):  # noqa: E741
    """b of logical cell 0 (arriving at the top face)."""
    return F[2 * I[I_N] + I[I_OFF + I[I_NSEC] + 1]]


@njit(inline=True)
def bottom_a(F, I):  # noqa: E741
    """a of the last logical cell (arriving at the bottom face)."""
    return F[2 * I[I_N] - 1 - I[I_OFF + I[I_NSEC] + 1]]


# -- the per-cell pass ----------------------------------------------------------------------
@njit
def _source_pass(F, I, g, hk0):  # noqa: E741
    """Damping (if on) and :func:`cell_source`, every cell once in logical order."""
    n = g[G_N]
    CP = F[g[G_CP]:g[G_CS]].reshape((I[I_NCP], n))
    CS = F[g[G_CS]:g[G_CS] + I[I_NCS] * n].reshape((I[I_NCS], n))
    damped = g[G_DAMPED] != 0
    for k in range(g[G_NSEC]):
        o = I[I_OFF + k]
        n1 = I[I_OFF + k + 1] - o
        r1 = I[g[G_R]]
        hk = F[hk0 + k]
        Av = F[n - r1 + o:n - r1 + o + n1]  # the section's a and b
        Bv = F[2 * n + r1 + o:2 * n + r1 + o + n1]
        for q in range(n1):
            x = Av[q]
            y = Bv[q]
            if damped:
                w = (x + y) * hk
                x = x + w
                y = y + w
            Av[q], Bv[q] = cell_source(x, y, o + q, CP, CS)


@njit(inline=True)
def cell_pass(F, I, g, hk0):  # noqa: E741
    """Damping (factors F[hk0 + k] per section) and the per-cell source, every cell once in
    logical order, one contiguous run of slots per section (the loops vectorise)."""
    if HOOKED and g[G_SRC] != 0:  # (HOOKED: a constant, the branch compiled only when set)
        _source_pass(F, I, g, hk0)
        return
    if g[G_DAMPED] == 0:
        return
    n = g[G_N]
    for k in range(g[G_NSEC]):
        o = I[I_OFF + k]
        n1 = I[I_OFF + k + 1] - o
        r1 = I[g[G_R]]
        hk = F[hk0 + k]
        Av = F[n - r1 + o:n - r1 + o + n1]  # contiguous views: the loop vectorises
        Bv = F[2 * n + r1 + o:2 * n + r1 + o + n1]
        for q in range(n1):
            x = Av[q]
            y = Bv[q]
            w = (x + y) * hk
            Av[q] = x + w
            Bv[q] = y + w


# -- steps ----------------------------------------------------------------------------------
@njit(inline=True)
def _faces(F, I, g, top_val, t_bot):  # noqa: E741
    """The values entering every section (row INA at its top, INB at its bottom) from the
    arriving ones; returns (top speed, bottom speed, arriving a at the bottom) at the start."""
    n = g[G_N]
    nsec = g[G_NSEC]
    R = g[G_R]
    a_top, w_top0 = top_face(g[G_TOP], top_val, top_b(F, I), F[g[G_Z]])
    F[g[G_INA]] = a_top
    for k in range(nsec - 1):
        j = I[I_OFF + k + 1]
        F[g[G_INA] + k + 1], F[g[G_INB] + k] = junction(
            F[g[G_S1] + k + 1], F[g[G_S2] + k + 1], F[n - I[R] + j - 1], F[2 * n + I[R] + j])
    a_n = bottom_a(F, I)
    w_b0 = bottom_speed(g[G_BOT], F[g[G_P] + F_JB], F[g[G_S] + S_OMB], a_n, t_bot,
                        F[g[G_Z] + nsec - 1])
    F[g[G_INB] + nsec - 1] = 2.0 * w_b0 - a_n
    return w_top0, w_b0, a_n


@njit(nrt=False)  # (not inlined: compiled once, called only with an end inertia and friction on)
def _end_contact(F, g, h, jb, w_b0, a_n, a_n1, t_bot, zb):
    """The end inertia's speed at the end of the step with its wall contact (capacities in
    column 0 of the friction rows), its work added to the line's."""
    n = g[G_N]
    caps = F[g[G_CP] + CP_CAPS * n]
    capd = F[g[G_CP] + CP_CAPD * n]
    c0 = jb / h
    den = c0 + 0.5 * zb
    num = (c0 - 0.5 * zb) * w_b0 + 0.5 * zb * (a_n + a_n1) - t_bot
    w1, f = end_friction(num, den, w_b0, caps, capd)
    F[g[G_CS] + CS_FORCE * n] += f * 0.5 * (w_b0 + w1) * h
    return w1


@njit(inline=True)
def _end(F, I, g, h, top_val, t_bot, w_top0, w_b0, a_n):  # noqa: E741
    """The scalar state at the end of a step of length h: end inertia, top and bottom angles
    (trapezoidal), time."""
    S = g[G_S]
    jb = F[g[G_P] + F_JB]
    zb = F[g[G_Z] + g[G_NSEC] - 1]
    a_n1 = bottom_a(F, I)
    w_b1 = bottom_speed_end(g[G_BOT], jb, h, w_b0, a_n, a_n1, t_bot, zb)
    if jb > 0.0:
        if g[G_FRIC] != 0 and g[G_BOT] == BOT_TORQUE:  # the end inertia's own wall contact
            w_b1 = _end_contact(F, g, h, jb, w_b0, a_n, a_n1, t_bot, zb)
        F[S + S_OMB] = w_b1
    w_top1 = top_val if g[G_TOP] == TOP_VELOCITY else top_b(F, I) + top_val / F[g[G_Z]]
    F[S + S_PHIT] += 0.5 * h * (w_top0 + w_top1)
    F[S + S_PHIB] += 0.5 * h * (w_b0 + w_b1)
    F[S + S_T] += h


@njit(nrt=False)
def ring_steps(F, I, nsteps):  # noqa: E741
    """``nsteps`` exact CFL-1 steps of a line with cells, the held inputs U."""
    g = geometry(I)
    n = g[G_N]
    R = g[G_R]
    top_val = top_value(F, g)
    t_bot = bottom_value(F, g)
    dt = F[g[G_P] + F_DT]
    for _ in range(nsteps):
        w_top0, w_b0, a_n = _faces(F, I, g, top_val, t_bot)
        r1 = I[R]
        for k in range(g[G_NSEC]):
            F[n - r1 - 1 + I[I_OFF + k]] = F[g[G_INA] + k]  # a: the new top cell's slot
            F[2 * n + r1 + I[I_OFF + k + 1]] = F[g[G_INB] + k]  # b: the new bottom cell's
        I[R] = r1 + 1
        if r1 + 1 == n:  # the windows at the ends of their regions: back to the logical slots
            to_logical(F, I)
        if g[G_FRIC] != 0:
            face_pass(F, n, g[G_NSEC], I_OFF, R, g[G_CP], g[G_CS], dt, 1.0, I)
        cell_pass(F, I, g, g[G_HK])
        _end(F, I, g, dt, top_val, t_bot, w_top0, w_b0, a_n)


@njit(nrt=False)
def to_logical(F, I):  # noqa: E741
    """Move the windows back to the logical layout (a of cell i in slot n + i, b in 2 n + i);
    R becomes 0."""
    n = I[I_N]
    R = I_OFF + I[I_NSEC] + 1
    r = I[R]
    if r == 0:
        return
    for i in range(n - 1, -1, -1):  # a moves up the region (from the end: they overlap)
        F[n + i] = F[n - r + i]
    for i in range(n):  # b moves down
        F[2 * n + i] = F[2 * n + r + i]
    I[R] = 0


@njit(nrt=False)
def partial_step(F, I, nu):  # noqa: E741
    """One upwind step of CFL ``nu`` < 1 (length nu dt, first order, it smears), in the
    logical layout; damping exp(-k nu dt)."""
    to_logical(F, I)
    g = geometry(I)
    n = g[G_N]
    top_val = top_value(F, g)
    t_bot = bottom_value(F, g)
    w_top0, w_b0, a_n = _faces(F, I, g, top_val, t_bot)
    for k in range(g[G_NSEC]):  # a moves down (upstream: the cell above), b up
        lo = I[I_OFF + k]
        hi = I[I_OFF + k + 1]
        for i in range(n + hi - 1, n + lo, -1):
            F[i] += nu * (F[i - 1] - F[i])
        F[n + lo] += nu * (F[g[G_INA] + k] - F[n + lo])
        for i in range(2 * n + lo, 2 * n + hi - 1):
            F[i] += nu * (F[i + 1] - F[i])
        F[2 * n + hi - 1] += nu * (F[g[G_INB] + k] - F[2 * n + hi - 1])
    dt = F[g[G_P] + F_DT]
    if g[G_FRIC] != 0:  # the wall friction's impulse of a step of nu dt (first order)
        face_pass(F, n, g[G_NSEC], I_OFF, -1, g[G_CP], g[G_CS], nu * dt, nu, I)
    for k in range(g[G_NSEC]):  # the faces are used: row INA holds this step's damping
        F[g[G_INA] + k] = 0.5 * (math.exp(-F[g[G_KD] + k] * nu * dt) - 1.0)
    cell_pass(F, I, g, g[G_INA])
    _end(F, I, g, nu * dt, top_val, t_bot, w_top0, w_b0, a_n)


@njit(nrt=False)
def advance_to(F, I, t_end):  # noqa: E741
    """Integrate to ``t_end`` [s] (>= t, checked by the caller) with the inputs held: steps of
    dt, then one of CFL < 1 for a remainder; a span within 1e-6 dt of a whole number of steps
    is that number of exact steps (the round-off of long times adds no spurious partial
    step). A line without cells passes through (both angles advance with the speed)."""
    S = N_AB * I[I_N]
    U = S + N_S
    span = t_end - F[S + S_T]
    if span <= 0.0:
        return
    if I[I_N] == 0:
        w = F[U + U_OMBOT] if I[I_BOT] == BOT_VELOCITY else F[U + U_OMTOP]
        F[S + S_PHIT] += span * w
        F[S + S_PHIB] += span * w
        F[S + S_T] = t_end
        return
    dt = F[U + N_U + F_DT]
    m = int(round(span / dt))
    rem = 0.0
    if abs(span - m * dt) > 1e-6 * dt:
        m = int(math.floor(span / dt))
        rem = span - m * dt
    if m:
        ring_steps(F, I, m)
    if rem > 1e-9 * dt:
        partial_step(F, I, rem / dt)
    F[S + S_T] = t_end


# -- outputs (from the state and the held inputs) -------------------------------------------
@njit(inline=True)
def _u(I):  # noqa: E741
    """Where the held inputs U start in F."""
    return N_AB * I[I_N] + N_S


@njit(inline=True)
def _z(F, I, k):  # noqa: E741
    """Z of section k."""
    return F[N_AB * I[I_N] + N_S + N_U + N_FP + k]


@njit(inline=True)
def top_torque(F, I):  # noqa: E741
    """Top torque [N m] (axial: force [N]) now."""
    U = _u(I)
    if I[I_N] == 0:
        return F[U + U_TBOT] if I[I_TOP] == TOP_VELOCITY else F[U + U_TTOP]
    if I[I_TOP] == TOP_VELOCITY:
        return _z(F, I, 0) * (F[U + U_OMTOP] - top_b(F, I))
    return F[U + U_TTOP]


@njit(inline=True)
def bottom_omega(F, I):  # noqa: E741
    """Bottom angular velocity [rad/s] (axial: velocity [m/s]) now."""
    U = _u(I)
    if I[I_BOT] == BOT_VELOCITY:
        return F[U + U_OMBOT]
    if I[I_N] == 0:
        return F[U + U_OMTOP]
    if F[U + N_U + F_JB] > 0.0:
        return F[N_AB * I[I_N] + S_OMB]
    return bottom_a(F, I) - F[U + U_TBOT] / _z(F, I, I[I_NSEC] - 1)


@njit(inline=True)
def bottom_torque(F, I):  # noqa: E741
    """Bottom torque [N m] (axial: the force on the bit [N]) now: the input, or with an
    imposed bottom velocity Z (a - v_b) of the arriving a (the top torque for no cells)."""
    U = _u(I)
    if I[I_BOT] != BOT_VELOCITY:
        return F[U + U_TBOT]
    if I[I_N] == 0:
        return F[U + U_TTOP]
    return _z(F, I, I[I_NSEC] - 1) * (bottom_a(F, I) - F[U + U_OMBOT])


@njit(nrt=False)
def outputs(F, I, V):  # noqa: E741
    """V[0:7] = torque_top, omega_top, phi_top, omega_bottom, phi_bottom, torque_bottom,
    twist (:data:`.string_kernel.OUTPUT_NAMES`), from the state and the held inputs."""
    U = _u(I)
    S = N_AB * I[I_N]
    if I[I_N] == 0:
        wt = bottom_omega(F, I) if I[I_BOT] == BOT_VELOCITY else F[U + U_OMTOP]
    elif I[I_TOP] == TOP_VELOCITY:
        wt = F[U + U_OMTOP]
    else:
        wt = top_b(F, I) + F[U + U_TTOP] / _z(F, I, 0)
    V[0] = top_torque(F, I)
    V[1] = wt
    V[2] = F[S + S_PHIT]
    V[3] = bottom_omega(F, I)
    V[4] = F[S + S_PHIB]
    V[5] = bottom_torque(F, I)
    V[6] = F[S + S_PHIT] - F[S + S_PHIB]


@njit(nrt=False)
def exchange_lines(Ft, It, Fa, Ia):  # noqa: E741
    """The wall friction's combined slip: each family's face speeds to the other's faces
    (:func:`.string_friction.exchange`; both lines with friction on)."""
    gt = geometry(It)
    ga = geometry(Ia)
    exchange(Ft, gt[G_N], Fa, ga[G_N], gt[G_CP], gt[G_CS], ga[G_CP], ga[G_CS], face_map(It),
             face_map(Ia))


@njit(nrt=False)
def advance_pair(Ft, It, Fa, Ia, t_end, mode):  # noqa: E741
    """Both families of a string to ``t_end`` in one call (the DrillString FMU's step):
    ``mode`` 0 the torsional line only (off bottom: the string hangs at rest axially), 1 both,
    2 both and then their face speeds exchanged (:func:`exchange_lines`)."""
    advance_to(Ft, It, t_end)
    if mode > 0:
        advance_to(Fa, Ia, t_end)
    if mode > 1:
        exchange_lines(Ft, It, Fa, Ia)


@njit(nrt=False)
def steps(F, I, nsteps):  # noqa: E741
    """``nsteps`` exact CFL-1 steps (:func:`ring_steps`) with the held inputs."""
    ring_steps(F, I, nsteps)


# the functions that reach cell_source, in call order (each compiled after what it calls)
_CHAIN = ("_source_pass", "cell_pass", "ring_steps", "partial_step", "advance_to", "steps")
_INLINE = {"cell_pass"}


def with_source(source) -> SimpleNamespace:
    """The stepper compiled with ``source`` (an ``fmu_drill.jit.njit`` function of the
    signature of :func:`cell_source`) as the per-cell term: a namespace of :data:`_CHAIN`'s
    functions, compiled afresh (not cached). For tests, benchmarks and the next per-cell
    terms; the package's own stepper calls :func:`cell_source`."""
    ns = dict(globals())
    ns["cell_source"] = source
    ns["HOOKED"] = True
    for name in _CHAIN:
        fn = globals()[name]
        py = getattr(fn, "py_func", fn)
        new = FunctionType(py.__code__, ns, name, py.__defaults__, py.__closure__)
        ns[name] = new if not hasattr(fn, "py_func") else _jit(new, name in _INLINE)
    return SimpleNamespace(**{n: ns[n] for n in _CHAIN})


def _jit(fn, inline: bool):
    import numba

    return numba.njit(nogil=True, inline="always" if inline else "never")(fn)


def new_line(sections_cells: np.ndarray, Z: np.ndarray, damping: np.ndarray, dt: float,
             jb: float, top: int, bottom: int, ncp: int = 0, ncs: int = 0,
             face_map: bool = False):
    """(F, I) of a line: ``sections_cells`` cells per section, ``Z`` and ``damping`` [1/s]
    per section, step ``dt`` [s], end inertia ``jb``, the kinds of its ends; cells zero
    (logical layout), inputs zero (``face_map``: :func:`layout`). The junction weights and
    the full step's damping factor are computed here, with numpy, as before this module
    existed (bit for bit)."""
    cnt = np.asarray(sections_cells, dtype=np.int64)
    nsec = int(cnt.size)
    n = int(cnt.sum())
    nf, ni = layout(n, nsec, ncp, ncs, face_map)
    F = np.zeros(nf)
    I = np.zeros(ni, dtype=np.int64)  # noqa: E741
    I[[I_N, I_NSEC, I_TOP, I_BOT, I_NCP, I_NCS]] = (n, nsec, top, bottom, ncp, ncs)
    I[I_OFF:I_OFF + nsec + 1] = np.concatenate([[0], np.cumsum(cnt)])
    zc = np.repeat(np.asarray(Z, dtype=float), cnt)  # per cell
    kc = np.repeat(np.asarray(damping, dtype=float), cnt)
    I[I_DAMPED] = 1 if bool(np.any(kc > 0)) else 0
    o = N_AB * n + N_S + N_U
    F[o + F_DT] = dt
    F[o + F_JB] = jb
    o += N_FP
    if nsec:
        first = I[I_OFF:I_OFF + nsec]
        F[o:o + nsec] = zc[first]
        F[o + nsec:o + 2 * nsec] = (0.5 * (np.exp(-kc * 1.0 * dt) - 1.0))[first]
        F[o + 2 * nsec:o + 3 * nsec] = kc[first]
        z1, z2 = zc[first[1:] - 1], zc[first[1:]]
        F[o + 3 * nsec + 1:o + 4 * nsec] = z1 / (z1 + z2)
        F[o + 4 * nsec + 1:o + 5 * nsec] = z2 / (z1 + z2)
    return F, I


__all__ = ["layout", "face_map", "geometry", "new_line", "top_face", "junction", "bottom_speed",
           "bottom_speed_end", "cell_source", "cell_pass", "ring_steps", "partial_step",
           "to_logical", "advance_to", "outputs", "top_torque", "bottom_omega",
           "bottom_torque", "top_b", "bottom_a", "steps", "exchange_lines", "advance_pair",
           "I_FRIC", "N_AB",
           "with_source", "TOP_VELOCITY",
           "TOP_TORQUE", "BOT_TORQUE", "BOT_VELOCITY"]
