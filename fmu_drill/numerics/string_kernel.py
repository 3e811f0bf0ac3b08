"""Torsional and axial waves along a drill string of sections: the resumable stepper.

One stepper for a *wave family* (``kind`` "torsional": angular velocity and torque; "axial":
axial velocity and compressive force, the same equations with c_a, Z_a, k_a; physics/string.py):
below, omega and T stand for the family's velocity and force. :class:`DrillStringModel` holds
the two families of one string (the DrillString FMU's core and the in-process system's).

Discretisation (docs/string.md): the Riemann invariants a = omega + T/Z (down, +c) and
b = omega - T/Z (up, -c) on finite volumes aligned with the sections, upwind, at a CFL number
of 1 in every section: section i has N_i = round(L_i/(c_i dt)) cells of length c_i dt, so one
step of length dt moves every wave by exactly one cell (the upwind update is then an exact
shift: travel time N_i dt, no numerical diffusion or dispersion). At a face between sections
the two arriving waves scatter with the exact junction conditions (continuity of omega and T):

    omega_j = (Z1 a1 + Z2 b2)/(Z1 + Z2),  b1 = 2 omega_j - a1,  a2 = 2 omega_j - b2

(torque-wave reflection (Z2 - Z1)/(Z2 + Z1)). Boundaries: top either an imposed angular
velocity (outgoing a = 2 omega_top - b; output the torque Z (omega_top - b)) or an imposed
torque; bottom an imposed torque T_b on an end inertia J_B (trapezoidal rule, exact-energy for
the linear lumped mass) or, J_B = 0, directly (outgoing b = a - 2 T_b/Z; output
omega = a - T_b/Z), or an imposed velocity v_b (outgoing b = 2 v_b - a; output the force
T = Z (a - v_b): the axial string's bottom, driven by the bit's axial velocity).
Distributed damping -k omega: operator splitting, omega multiplied by
exp(-k dt) in every cell after the shift (exact for the damping part; the torque is untouched).

A communication step that is not a multiple of dt ends with one upwind step at CFL = h/dt < 1
(stable, first order, it smears a wave a little; at CFL 1 nothing smears).

The stepper below is written once with array slices and scalar loops so that it runs as
vectorised numpy (inside an FMU, numba off) and compiles with numba (``fmu_drill.jit``) in the
host. Section lengths are rounded to whole cells (error at most c dt/2 per section):
:attr:`StringModel.represented_lengths`.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, check_finite, check_int, check_positive
from ..jit import njit
from ..physics.string import DrillString, WaveLine, hook_load

TOP_VELOCITY, TOP_TORQUE = 0, 1
TOP_KINDS = {"velocity": TOP_VELOCITY, "torque": TOP_TORQUE, "force": TOP_TORQUE}
BOT_TORQUE, BOT_VELOCITY = 0, 1
BOTTOM_KINDS = {"torque": BOT_TORQUE, "force": BOT_TORQUE, "velocity": BOT_VELOCITY}
# scalar state S: bottom inertia speed, top angle, bottom angle, time
S_OMB, S_PHIT, S_PHIB, S_T = range(4)
N_S = 4

OUTPUT_UNITS = {"torque_top": "N m", "omega_top": "rad/s", "phi_top": "rad",
                "omega_bottom": "rad/s", "phi_bottom": "rad", "torque_bottom": "N m",
                "twist": "rad"}
OUTPUT_NAMES = tuple(OUTPUT_UNITS)


# rows of the work array W and entries of the parameter vector P of :func:`wave_steps`
W_A, W_B, W_AIN, W_BIN, W_Z, W_HK = range(6)
# P_TBOT: the bottom value, a torque/force (BOT_TORQUE) or a velocity (BOT_VELOCITY)
P_NSTEPS, P_NU, P_TOPKIND, P_TOPVAL, P_TBOT, P_JB, P_DT, P_DAMPED, P_BOTKIND = range(9)
N_P = 9


@njit
def top_face(top_kind, top_val, b0, z0):
    """Top face: (a leaving the top into the first cell, the top speed) from the arriving b0;
    imposed velocity (a = 2 omega_top - b) or imposed torque (a = b + 2 T/Z)."""
    if top_kind == TOP_VELOCITY:
        return 2.0 * top_val - b0, top_val
    a_top = b0 + 2.0 * top_val / z0
    return a_top, 0.5 * (a_top + b0)


@njit
def junction(s1, s2, a1, b2):
    """Exact junction between sections (continuity of omega and T): from the arriving a1
    (upper cell) and b2 (lower cell), s1 = Z1/(Z1+Z2), s2 = Z2/(Z1+Z2), the leaving
    (a into the lower section, b into the upper one)."""
    w = s1 * a1 + s2 * b2
    return 2.0 * w - b2, 2.0 * w - a1


@njit
def bottom_speed(bot_kind, jb, omb, a_n, t_bot, zb):
    """Bottom speed at the start of a step: the imposed one (BOT_VELOCITY, t_bot is then the
    velocity), the end inertia's (jb > 0) or, without one, a - T_b/Z of the arriving a_n."""
    if bot_kind == BOT_VELOCITY:
        return t_bot
    if jb > 0.0:
        return omb
    return a_n - t_bot / zb


@njit
def bottom_speed_end(bot_kind, jb, h, w_b0, a_n, a_n1, t_bot, zb):
    """Bottom speed at the end of a step of length h: the imposed one, the end inertia by the
    trapezoidal rule (a_n, a_n1: arriving a at the start and end), or a_n1 - T_b/Z."""
    if bot_kind == BOT_VELOCITY:
        return t_bot
    if jb > 0.0:
        c0 = jb / h
        return ((c0 - 0.5 * zb) * w_b0 + 0.5 * zb * (a_n + a_n1) - t_bot) / (c0 + 0.5 * zb)
    return a_n1 - t_bot / zb


@njit
def wave_steps(W, junc, SJ, P, S):
    """Advance P[P_NSTEPS] steps of CFL P[P_NU] (1: exact shift) with the inputs held.

    W rows: a, b (invariants per cell, top to bottom), two work rows, Z (impedance per cell),
    hk = (exp(-k nu dt) - 1)/2 (damping per cell); junc: first cell of each section after the
    first, SJ[0]/SJ[1] = Z1/(Z1+Z2), Z2/(Z1+Z2) there; P: nsteps, nu, top kind (imposed
    velocity or torque), its value [rad/s or N m], bottom value (torque [N m] or velocity
    [rad/s] by the bottom kind), end inertia J_B [kg m^2], dt [s], damped flag, bottom kind
    (BOT_TORQUE or BOT_VELOCITY); S: scalar state (S_OMB, S_PHIT, S_PHIB, S_T), in place.
    """
    a = W[W_A]
    b = W[W_B]
    ain = W[W_AIN]
    bin_ = W[W_BIN]
    Z = W[W_Z]
    hk = W[W_HK]
    nsteps = int(P[P_NSTEPS])
    nu = P[P_NU]
    top_kind = int(P[P_TOPKIND])
    top_val = P[P_TOPVAL]
    t_bot = P[P_TBOT]
    jb = P[P_JB]
    h = nu * P[P_DT]
    damped = P[P_DAMPED] != 0.0
    bot_kind = int(P[P_BOTKIND])
    n = a.shape[0]
    z0 = Z[0]
    zb = Z[n - 1]
    for _ in range(nsteps):
        # face values at the start of the step
        a_top, w_top0 = top_face(top_kind, top_val, b[0], z0)
        a_n = a[n - 1]
        w_b0 = bottom_speed(bot_kind, jb, S[S_OMB], a_n, t_bot, zb)
        ain[0] = a_top
        ain[1:] = a[:-1]
        bin_[:-1] = b[1:]
        bin_[n - 1] = 2.0 * w_b0 - a_n
        for k in range(junc.shape[0]):
            j = junc[k]
            ain[j], bin_[j - 1] = junction(SJ[0, k], SJ[1, k], a[j - 1], b[j])
        if nu == 1.0:
            a[:] = ain
            b[:] = bin_
        else:
            a += nu * (ain - a)
            b += nu * (bin_ - b)
        if damped:  # omega = (a + b)/2 times exp(-k h), torque kept
            ain[:] = a
            ain += b
            ain *= hk
            a += ain
            b += ain
        # face values at the end of the step
        w_b1 = bottom_speed_end(bot_kind, jb, h, w_b0, a_n, a[n - 1], t_bot, zb)
        if jb > 0.0:
            S[S_OMB] = w_b1
        if top_kind == TOP_VELOCITY:
            w_top1 = top_val
        else:
            w_top1 = b[0] + top_val / z0
        S[S_PHIT] += 0.5 * h * (w_top0 + w_top1)
        S[S_PHIB] += 0.5 * h * (w_b0 + w_b1)
        S[S_T] += h


# -- the same CFL-1 step on ring buffers (the fused in-process loop) ----------------------------
# Section i holds its cells in A[o_i:o_i + N_i] and B[o_i:o_i + N_i] as rings: after s steps
# (counted from a logical layout, s = 0) the invariant a of logical cell j sits in slot
# (j - s) mod N_i and b in slot (j + s) mod N_i (R[i] = s mod N_i is kept per section). A
# CFL-1 step then moves no cell: each section receives one new a at its top and one new b at
# its bottom, written into the slots of the values that leave it. Damping still touches every
# cell (it couples a and b of a cell): one pass over contiguous runs of slots.


@njit
def ring_steps(nsteps, R, A, B, off, cnt, hks, SJ, INA, INB, top_kind, top_val, bot_kind,
               t_bot, jb, dt, damped, z0, zb, S):
    """``nsteps`` exact CFL-1 steps of the rings A, B (top: ``top_kind`` TOP_VELOCITY or
    TOP_TORQUE with the value ``top_val``; bottom: ``bot_kind`` BOT_TORQUE or BOT_VELOCITY
    with the value ``t_bot``); R[k] = (steps so far) mod cnt[k], in place.

    off, cnt: first slot and cell count per section; hks: damping factor per section
    (exp(-k dt) - 1)/2; SJ: junction weights; INA, INB: work arrays (one entry per section);
    S: the scalar state (S_OMB, S_PHIT, S_PHIB, S_T), in place. The same arithmetic as
    :func:`wave_steps` at nu = 1: equal results bit for bit.
    """
    nsec = off.shape[0]
    last = nsec - 1
    nl = cnt[last]
    ol = off[last]
    for _ in range(nsteps):
        # arriving values at the faces (from the slots they leave), before the step
        a_top, w_top0 = top_face(top_kind, top_val, B[off[0] + R[0]], z0)
        INA[0] = a_top
        for k in range(last):
            INA[k + 1], INB[k] = junction(SJ[0, k], SJ[1, k], A[off[k] + cnt[k] - 1 - R[k]],
                                          B[off[k + 1] + R[k + 1]])
        a_n = A[ol + nl - 1 - R[last]]
        w_b0 = bottom_speed(bot_kind, jb, S[S_OMB], a_n, t_bot, zb)
        INB[last] = 2.0 * w_b0 - a_n
        for k in range(nsec):
            n1 = cnt[k]
            r1 = R[k]
            A[off[k] + n1 - 1 - r1] = INA[k]  # the slot of the new top cell after the step
            B[off[k] + r1] = INB[k]  # the slot of the new bottom cell
            r1 += 1
            if r1 == n1:
                r1 = 0
            R[k] = r1
        if damped:
            for k in range(nsec):
                n1 = cnt[k]
                o = off[k]
                hk = hks[k]
                r1 = R[k]
                ia = n1 - r1 if r1 > 0 else 0  # slot of a of logical cell 0
                ib = r1  # slot of b of logical cell 0
                j = 0
                while j < n1:
                    m = min(n1 - ia, n1 - ib, n1 - j)
                    Av = A[o + ia:o + ia + m]  # contiguous views: the loop vectorises
                    Bv = B[o + ib:o + ib + m]
                    for q in range(m):
                        x = Av[q]
                        y = Bv[q]
                        w = (x + y) * hk
                        Av[q] = x + w
                        Bv[q] = y + w
                    j += m
                    ia += m
                    ib += m
                    if ia == n1:
                        ia = 0
                    if ib == n1:
                        ib = 0
        a_n1 = A[ol + nl - 1 - R[last]]
        w_b1 = bottom_speed_end(bot_kind, jb, dt, w_b0, a_n, a_n1, t_bot, zb)
        if jb > 0.0:
            S[S_OMB] = w_b1
        if top_kind == TOP_VELOCITY:
            w_top1 = top_val
        else:
            w_top1 = B[off[0] + R[0]] + top_val / z0
        S[S_PHIT] += 0.5 * dt * (w_top0 + w_top1)
        S[S_PHIB] += 0.5 * dt * (w_b0 + w_b1)
        S[S_T] += dt


@njit
def ring_top_b(R, B, off):
    """b of the top cell of the rings."""
    return B[off[0] + R[0]]


@njit
def ring_bottom_a(R, A, off, cnt):
    """a of the bottom cell of the rings."""
    k = off.shape[0] - 1
    return A[off[k] + cnt[k] - 1 - R[k]]


@njit
def ring_to_logical(R, A, B, off, cnt, TMP):
    """Rotate the rings back to the logical layout (cell j in slot j); R becomes 0."""
    for k in range(off.shape[0]):
        n1 = cnt[k]
        o = off[k]
        r1 = R[k]
        for j in range(n1):
            TMP[j] = A[o + (j - r1 + n1) % n1]
        for j in range(n1):
            A[o + j] = TMP[j]
        for j in range(n1):
            TMP[j] = B[o + (j + r1) % n1]
        for j in range(n1):
            B[o + j] = TMP[j]
        R[k] = 0


def cells_for(lines: tuple[WaveLine, ...], dt: float) -> np.ndarray:
    """Cells per section at CFL 1 for the step dt: round(L/(c dt)), at least 1."""
    return np.array([max(1, int(round(ln.travel_time / dt))) for ln in lines], dtype=np.int64)


class StringModel:
    """The drill string as a resumable stepper (the core the DrillString FMU wraps).

    string: :class:`~fmu_drill.physics.string.DrillString`; dt [s]: internal step = the
    travel time of one cell (give ``dt`` or ``cells``, the total cell count: dt = L/c / cells
    summed over the sections); kind: "torsional" or "axial" (same equations with E, A);
    top: "velocity" (imposed angular velocity, output the top torque) or "torque".

    Inputs (held over each :meth:`advance`): omega_top [rad/s] (or torque_top [N m] with
    top = "torque") and torque_bottom [N m] (the bit model's string torque). Outputs
    (:data:`OUTPUT_NAMES`, from the state and the current inputs): torque_top [N m],
    omega_top [rad/s], phi_top [rad], omega_bottom [rad/s], phi_bottom [rad],
    torque_bottom [N m], twist = phi_top - phi_bottom [rad]. With J_B = 0 the bottom speed
    depends directly on torque_bottom, and the top torque on omega_top (feedthrough).

    bottom: "torque" (imposed torque torque_bottom, output omega_bottom) or "velocity"
    (imposed velocity omega_bottom_in, output the force torque_bottom Z (a - v_b): the axial
    string on the bit). "force" is a synonym of "torque" for either end.

    A string of zero length (no cells) passes through: omega_bottom = omega_top,
    torque_top = torque_bottom (with an imposed bottom velocity: omega_top = that velocity and
    torque_bottom = the imposed top torque; both ends imposed velocities is refused).
    """

    OUTPUT_NAMES = OUTPUT_NAMES
    OUTPUT_UNITS = OUTPUT_UNITS

    def __init__(self, string: DrillString, dt: float | None = None, cells: int | None = None,
                 kind: str = "torsional", top: str = "velocity", bottom: str = "torque"):
        if not isinstance(string, DrillString):
            raise ParameterError("string", type(string).__name__, "a DrillString")
        if top not in TOP_KINDS:
            raise ParameterError("top", top, "'velocity' or 'torque' ('force')")
        if bottom not in BOTTOM_KINDS:
            raise ParameterError("bottom", bottom, "'torque' ('force') or 'velocity'")
        self.string = string
        self.kind = kind
        self.top_kind = TOP_KINDS[top]
        self.bottom_kind = BOTTOM_KINDS[bottom]
        self.lines = string.lines(kind)
        if (not self.lines and self.top_kind == TOP_VELOCITY
                and self.bottom_kind == BOT_VELOCITY):
            raise ParameterError("bottom", bottom, "'torque' for a string of zero length with "
                                 "an imposed top velocity (both ends cannot be imposed)")
        tt = sum(ln.travel_time for ln in self.lines)
        if cells is not None:
            cells = check_int("cells", cells, 1, 10**6)
            if not self.lines:
                raise ParameterError("cells", cells, "None for a string of zero length")
            dt = tt / cells
        if dt is None:
            raise ParameterError("dt", None, "a step > 0 s (or give cells)")
        self.dt = check_positive("dt", dt, "s")
        # the end inertia (axial: an end mass [kg]) has no role under an imposed bottom velocity
        self.jb = float(string.end_inertia) if self.bottom_kind == BOT_TORQUE else 0.0
        if self.lines:
            self.cells_per_section = cells_for(self.lines, self.dt)
        else:
            self.cells_per_section = np.zeros(0, dtype=np.int64)
        n = int(self.cells_per_section.sum())
        self.n = n
        Z = np.concatenate([np.full(m, ln.Z) for m, ln in
                            zip(self.cells_per_section, self.lines, strict=True)]) if n else \
            np.zeros(0)
        self.k = np.concatenate([np.full(m, ln.damping) for m, ln in
                                 zip(self.cells_per_section, self.lines, strict=True)]) if n \
            else np.zeros(0)
        edges = np.cumsum(self.cells_per_section)[:-1].astype(np.int64)
        self.junc = edges
        z1, z2 = Z[edges - 1], Z[edges]  # empty for one section
        self.SJ = np.ascontiguousarray(np.vstack([z1 / (z1 + z2), z2 / (z1 + z2)]))
        self.damped = bool(np.any(self.k > 0))
        # one work array (rows W_A ... W_HK) and one parameter vector: few kernel arguments
        self.W = np.zeros((6, n))
        self.a, self.b, self.Z = self.W[W_A], self.W[W_B], self.W[W_Z]
        self.Z[:] = Z
        self._hk_full = self._hk(1.0)
        self.W[W_HK] = self._hk_full
        self.P = np.zeros(N_P)
        self.P[P_TOPKIND] = self.top_kind
        self.P[P_BOTKIND] = self.bottom_kind
        self.P[P_JB] = self.jb
        self.P[P_DT] = self.dt
        self.P[P_DAMPED] = 1.0 if self.damped else 0.0
        self.S = np.zeros(N_S)
        # ring layout (:func:`ring_steps`): first cell and cell count per section, damping
        self.section_offsets = np.concatenate([[0], edges]).astype(np.int64) if n else \
            np.zeros(0, dtype=np.int64)
        self.section_hk = np.ascontiguousarray(self._hk_full[self.section_offsets]) if n else \
            np.zeros(0)
        self.omega_top = 0.0
        self.torque_top_in = 0.0
        self.torque_bottom = 0.0
        self.omega_bottom_in = 0.0

    # -- geometry ----------------------------------------------------------------------
    def _hk(self, nu: float) -> np.ndarray:
        return 0.5 * (np.exp(-self.k * nu * self.dt) - 1.0)

    @property
    def cells(self) -> int:
        return self.n

    @property
    def represented_lengths(self) -> np.ndarray:
        """Section lengths as discretised, N_i c_i dt [m] (the true ones rounded to cells)."""
        return np.array([m * ln.c * self.dt for m, ln in
                         zip(self.cells_per_section, self.lines, strict=True)])

    @property
    def travel_time(self) -> float:
        """Top-to-bottom travel time of the discretised string, N dt [s]."""
        return self.n * self.dt

    @property
    def t(self) -> float:
        return float(self.S[S_T])

    # -- inputs, stepping --------------------------------------------------------------
    def set_inputs(self, omega_top: float | None = None, torque_bottom: float | None = None,
                   torque_top: float | None = None, omega_bottom: float | None = None) -> None:
        """Boundary inputs: omega_top [rad/s] (top = "velocity"), torque_top [N m]
        (top = "torque"), torque_bottom [N m] (bottom = "torque"), omega_bottom [rad/s]
        (bottom = "velocity"); None keeps the current value."""
        if omega_top is not None:
            self.omega_top = check_finite("omega_top", omega_top)
        if torque_top is not None:
            self.torque_top_in = check_finite("torque_top", torque_top)
        if torque_bottom is not None:
            self.torque_bottom = check_finite("torque_bottom", torque_bottom)
        if omega_bottom is not None:
            self.omega_bottom_in = check_finite("omega_bottom", omega_bottom)

    @property
    def bottom_value(self) -> float:
        """The imposed bottom value: torque_bottom or, bottom = "velocity", omega_bottom_in."""
        return self.omega_bottom_in if self.bottom_kind == BOT_VELOCITY else self.torque_bottom

    def advance(self, t_end: float) -> None:
        """Integrate to ``t_end`` [s] with the inputs held (steps of dt, then one of CFL < 1
        for a remainder; a span within 1e-6 dt of a whole number of steps is that number of
        exact steps, so the round-off of long times never adds a spurious partial step)."""
        t = float(self.S[S_T])
        if not (math.isfinite(t_end) and t_end >= t - 1e-12 * (1.0 + abs(t))):
            raise ParameterError("t_end", t_end, f"finite and >= the current time {t:.12g} s")
        span = t_end - t
        if span <= 0.0:
            return
        if self.n == 0:  # passthrough
            w = self.omega_bottom_in if self.bottom_kind == BOT_VELOCITY else self.omega_top
            self.S[S_PHIT] += span * w
            self.S[S_PHIB] += span * w
            self.S[S_T] = t_end
            return
        dt = self.dt
        m = int(round(span / dt))
        if abs(span - m * dt) <= 1e-6 * dt:
            # a whole number of steps up to the round-off of t_end - t (which grows with t:
            # at t = 1e4 s it is 2e-12 s, i.e. 2e-9 dt): exact CFL-1 shifts only
            rem = 0.0
        else:
            m = int(math.floor(span / dt))
            rem = span - m * dt
        top_val = self.omega_top if self.top_kind == TOP_VELOCITY else self.torque_top_in
        P = self.P
        P[P_TOPVAL] = top_val
        P[P_TBOT] = self.bottom_value
        if m:
            P[P_NSTEPS] = m
            P[P_NU] = 1.0
            wave_steps(self.W, self.junc, self.SJ, P, self.S)
        if rem > 1e-9 * dt:
            nu = rem / dt
            P[P_NSTEPS] = 1
            P[P_NU] = nu
            self.W[W_HK] = self._hk(nu)
            wave_steps(self.W, self.junc, self.SJ, P, self.S)
            self.W[W_HK] = self._hk_full
        self.S[S_T] = t_end

    def torque_top(self) -> float:
        """Top torque [N m] now (the first output, without building the tuple)."""
        if self.n == 0:
            return self.torque_bottom if self.top_kind == TOP_VELOCITY else self.torque_top_in
        if self.top_kind == TOP_VELOCITY:
            return float(self.Z[0]) * (self.omega_top - float(self.b[0]))
        return self.torque_top_in

    def omega_bottom(self) -> float:
        """Bottom angular velocity [rad/s] now."""
        if self.bottom_kind == BOT_VELOCITY:
            return self.omega_bottom_in
        if self.n == 0:
            return self.omega_top
        if self.jb > 0.0:
            return float(self.S[S_OMB])
        return float(self.a[-1]) - self.torque_bottom / float(self.Z[-1])

    def torque_bottom_out(self) -> float:
        """Bottom torque [N m] (axial: the force on the bit [N]) now: the input, or with an
        imposed bottom velocity Z (a - v_b) of the arriving a (the top torque for a string of
        zero length)."""
        if self.bottom_kind != BOT_VELOCITY:
            return self.torque_bottom
        if self.n == 0:
            return self.torque_top_in
        return float(self.Z[-1]) * (float(self.a[-1]) - self.omega_bottom_in)

    # -- outputs -----------------------------------------------------------------------
    def _top_values(self) -> tuple[float, float]:
        """(torque, speed) at the top of a string with cells: the top's boundary condition
        (speed held or torque held) closes the incoming invariant b[0]."""
        b0 = float(self.b[0])
        z0 = float(self.Z[0])
        if self.top_kind == TOP_VELOCITY:
            wt = self.omega_top
            return z0 * (wt - b0), wt
        tt = self.torque_top_in
        return tt, b0 + tt / z0

    def output_values(self) -> tuple[float, ...]:
        """Outputs in the order of :data:`OUTPUT_NAMES` (state and current inputs)."""
        S = self.S
        if self.bottom_kind == BOT_VELOCITY:
            pt, pb = float(S[S_PHIT]), float(S[S_PHIB])
            tb = self.torque_bottom_out()
            if self.n == 0:
                return (tb, self.omega_bottom_in, pt, self.omega_bottom_in, pb, tb, pt - pb)
            tt, wt = self._top_values()
            return (tt, wt, pt, self.omega_bottom_in, pb, tb, pt - pb)
        tb = self.torque_bottom
        if self.n == 0:
            wt = self.omega_top
            tt = tb if self.top_kind == TOP_VELOCITY else self.torque_top_in
            wb = wt
        else:
            tt, wt = self._top_values()
            wb = float(S[S_OMB]) if self.jb > 0.0 else float(self.a[-1]) - tb / float(
                self.Z[-1])
        pt, pb = float(S[S_PHIT]), float(S[S_PHIB])
        return (tt, wt, pt, wb, pb, tb, pt - pb)

    def outputs(self) -> dict[str, float]:
        return dict(zip(OUTPUT_NAMES, self.output_values(), strict=True))

    def profile(self) -> dict[str, np.ndarray]:
        """Cell centres x [m] (discretised lengths), omega [rad/s] and torque [N m]."""
        dx = np.concatenate([np.full(m, ln.c * self.dt) for m, ln in
                             zip(self.cells_per_section, self.lines, strict=True)]) \
            if self.n else np.zeros(0)
        x = np.cumsum(dx) - 0.5 * dx
        return {"x": x, "omega": 0.5 * (self.a + self.b), "torque": 0.5 * self.Z * (
            self.a - self.b)}

    def energy(self) -> float:
        """Stored energy [J]: sum Z dt (a^2 + b^2)/4 over the cells + J_B omega_B^2/2."""
        e = 0.25 * self.dt * float(np.sum(self.Z * (self.a**2 + self.b**2)))
        return e + 0.5 * self.jb * float(self.S[S_OMB]) ** 2

    # -- initial state -----------------------------------------------------------------
    def set_steady(self, omega: float, torque_bottom: float) -> None:
        """Steady rotation at ``omega`` [rad/s] against ``torque_bottom`` [N m]: the torque
        grows upwards by the damping drag k rho J omega per metre (continuum profile); the
        inputs are set to match (omega_top, torque_bottom; torque_top for top = "torque")."""
        omega = check_finite("omega", omega)
        torque_bottom = check_finite("torque_bottom", torque_bottom)
        self.set_inputs(omega_top=omega, torque_bottom=torque_bottom, omega_bottom=omega)
        self.S[S_OMB] = omega
        if self.n == 0:
            self.torque_top_in = torque_bottom
            return
        # drag per cell k rho J c dt omega = k Z dt omega; torque at a cell centre
        drag = self.k * self.Z * self.dt * omega
        below = np.cumsum(drag[::-1])[::-1] - 0.5 * drag
        T = torque_bottom + below
        self.a[:] = omega + T / self.Z
        self.b[:] = omega - T / self.Z
        self.torque_top_in = float(torque_bottom + drag.sum())

    # -- state (complete: every cell) ---------------------------------------------------
    @property
    def state_size(self) -> int:
        return 2 * self.n + N_S + 4

    def get_state(self) -> np.ndarray:
        """A copy of the whole state: a, b, (omega_B, phi_top, phi_bottom, t), inputs."""
        return np.concatenate([self.a, self.b, self.S,
                               [self.omega_top, self.torque_top_in, self.torque_bottom,
                                self.omega_bottom_in]])

    def set_state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.state_size,):
            raise ParameterError("state", x.shape, f"a vector of {self.state_size} values "
                                 f"(this string has {self.n} cells)")
        n = self.n
        self.a[:] = x[:n]
        self.b[:] = x[n:2 * n]
        self.S[:] = x[2 * n:2 * n + N_S]
        (self.omega_top, self.torque_top_in, self.torque_bottom,
         self.omega_bottom_in) = (float(v) for v in x[-4:])

    def to_bytes(self) -> bytes:
        return self.get_state().tobytes()

    def from_bytes(self, data: bytes) -> None:
        self.set_state(np.frombuffer(data, dtype=float))

    # -- linear analysis ---------------------------------------------------------------
    def linear_map(self):
        """Sparse matrix A of one step with zero inputs: x_{n+1} = A x_n, x = (a, b[, omega_B])
        (zero top velocity or torque, zero bottom torque). The state is left unchanged."""
        from scipy import sparse

        saved = self.get_state()
        n = self.n
        dim = 2 * n + (1 if self.jb > 0 else 0)
        rows, cols, vals = [], [], []
        self.set_inputs(omega_top=0.0, torque_top=0.0, torque_bottom=0.0, omega_bottom=0.0)
        try:
            for j in range(dim):
                self.a[:] = 0.0
                self.b[:] = 0.0
                self.S[:] = 0.0
                if j < n:
                    self.a[j] = 1.0
                elif j < 2 * n:
                    self.b[j - n] = 1.0
                else:
                    self.S[S_OMB] = 1.0
                P = self.P.copy()
                P[P_NSTEPS], P[P_NU], P[P_TOPVAL], P[P_TBOT] = 1, 1.0, 0.0, 0.0
                wave_steps(self.W, self.junc, self.SJ, P, self.S)
                col = np.concatenate([self.a, self.b, self.S[S_OMB:S_OMB + 1]])[:dim]
                nz = np.nonzero(col)[0]
                rows.extend(nz.tolist())
                cols.extend([j] * nz.size)
                vals.extend(col[nz].tolist())
        finally:
            self.set_state(saved)
        return sparse.csr_matrix((vals, (rows, cols)), shape=(dim, dim))


HOOKS = ("load", "velocity")
AXIAL_OUTPUT_UNITS = {"force_bottom": "N", "hook_load": "N", "velocity_top": "m/s",
                      "velocity_bottom": "m/s", "z_top": "m", "z_bottom": "m",
                      "shortening": "m", "force_top": "N"}
AXIAL_OUTPUT_NAMES = tuple(AXIAL_OUTPUT_UNITS)


class DrillStringModel:
    """The two wave families of one drill string: :attr:`torsion` and :attr:`axial`
    (:class:`StringModel` each, the same stepper; the core of the DrillString FMU and of the
    in-process drilling system).

    Torsion: top imposed angular velocity (the top drive), bottom imposed torque (the bit
    model's string torque). Axial (x down, v > 0 down, F compressive, gravity removed, see
    physics/string.py): bottom imposed velocity (the bit's axial velocity, the bit model's
    U'), output the force on the bit (the weight on bit transmitted through the lowest cell);
    top ``hook``:

    * "load" (default): hook load held, i.e. the dynamic force at the top is zero: the top
      force stays at its initial steady value (:meth:`set_steady`); a string of zero length
      then passes that force to the bit unchanged, which is today's constant-W0 bit model;
    * "velocity": hook velocity held (input ``velocity_hook`` [m/s], the rate at which the
      driller lowers the string); the mean weight on bit then follows the difference between
      that rate and the bit's rate of penetration.

    dt [s] (or cells: the torsional cell count) is the step of both families (CFL 1 each:
    the axial family has its own cells, L/(c_a dt) per section).
    """

    AXIAL_OUTPUT_NAMES = AXIAL_OUTPUT_NAMES

    def __init__(self, string: DrillString, dt: float | None = None, cells: int | None = None,
                 hook: str = "load"):
        if hook not in HOOKS:
            raise ParameterError("hook", hook, "'load' (hook load held) or 'velocity'")
        self.hook = hook
        self.torsion = StringModel(string, dt=dt, cells=cells)
        self.dt = self.torsion.dt
        self.axial = StringModel(string, dt=self.dt, kind="axial",
                                 top="force" if hook == "load" else "velocity",
                                 bottom="velocity")
        self.string = string

    @property
    def cells(self) -> tuple[int, int]:
        """(torsional, axial) cell counts."""
        return self.torsion.n, self.axial.n

    def set_inputs(self, omega_top: float | None = None, torque_bottom: float | None = None,
                   velocity_bottom: float | None = None,
                   velocity_hook: float | None = None) -> None:
        """omega_top [rad/s], torque_bottom [N m], velocity_bottom [m/s] (the bit's axial
        velocity), velocity_hook [m/s] (hook = "velocity"); None keeps a value."""
        self.torsion.set_inputs(omega_top=omega_top, torque_bottom=torque_bottom)
        self.axial.set_inputs(omega_bottom=velocity_bottom, omega_top=velocity_hook)

    def advance(self, t_end: float) -> None:
        self.torsion.advance(t_end)
        self.axial.advance(t_end)

    def set_steady(self, omega: float, torque_bottom: float, velocity: float = 0.0,
                   force_bottom: float = 0.0) -> None:
        """Steady drilling: rotation at omega [rad/s] with the bottom torque [N m], axial
        motion at ``velocity`` [m/s] (the rate of penetration) with ``force_bottom`` [N] on
        the bit (the weight on bit); the held hook load (or velocity) is set to match."""
        self.torsion.set_steady(omega, torque_bottom)
        self.axial.set_steady(velocity, force_bottom)

    def force_bottom(self) -> float:
        """Force on the bit [N] now (from the state and the current bottom velocity)."""
        return self.axial.torque_bottom_out()

    def axial_values(self) -> tuple[float, ...]:
        """The axial outputs in the order of :data:`AXIAL_OUTPUT_NAMES`."""
        ft, vt, zt, vb, zb, fb, _ = self.axial.output_values()
        return (fb, hook_load(self.string, ft), vt, vb, zt, zb, zt - zb, ft)

    def outputs(self) -> dict[str, float]:
        return {**self.torsion.outputs(),
                **dict(zip(AXIAL_OUTPUT_NAMES, self.axial_values(), strict=True))}

    def energy(self) -> float:
        """Stored wave energy of both families [J]."""
        return self.torsion.energy() + self.axial.energy()

    @property
    def state_size(self) -> int:
        return self.torsion.state_size + self.axial.state_size

    def get_state(self) -> np.ndarray:
        """Every cell of both families, their scalar states and held inputs."""
        return np.concatenate([self.torsion.get_state(), self.axial.get_state()])

    def set_state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.state_size,):
            raise ParameterError("state", x.shape, f"a vector of {self.state_size} values "
                                 f"({self.torsion.n} torsional and {self.axial.n} axial cells)")
        k = self.torsion.state_size
        self.torsion.set_state(x[:k])
        self.axial.set_state(x[k:])

    def to_bytes(self) -> bytes:
        return self.get_state().tobytes()

    def from_bytes(self, data: bytes) -> None:
        self.set_state(np.frombuffer(data, dtype=float))


def modes(model: StringModel, count: int = 5) -> np.ndarray:
    """First ``count`` natural frequencies [Hz] of the discretised string: eigenvalues z of
    its one-step map, f = Im(log z)/(2 pi dt) > 0 (damped frequencies when k_t > 0; the
    rigid-body mode of a free string, 0 Hz, left out)."""
    count = check_int("count", count, 1, 1000)
    if model.n == 0:
        raise ParameterError("cells", 0, "at least one cell (a string of positive length)")
    A = model.linear_map()
    dim = A.shape[0]
    if dim <= 600:
        z = np.linalg.eigvals(A.toarray())
    else:
        from scipy.sparse.linalg import eigs

        k = min(dim - 2, 2 * count + 8)
        # a fixed start vector: ARPACK's default is random, which made the frequencies (and
        # what is tuned to them, e.g. SoftSpeed's f_t) differ in the last digits run to run
        z = eigs(A.tocsc(), k=k, sigma=1.0 + 1e-9, which="LM", return_eigenvectors=False,
                 v0=np.full(dim, 1.0 / math.sqrt(dim)))
    s = np.log(z.astype(complex)) / model.dt
    f = s.imag / (2 * math.pi)
    nyq = 0.5 / model.dt
    f = np.sort(f[f > 1e-9 * nyq])
    # conjugate pairs give each frequency once with f > 0; drop near-duplicates
    return f[:count]


__all__ = ["StringModel", "DrillStringModel", "wave_steps", "ring_steps", "ring_to_logical",
           "ring_top_b",
           "ring_bottom_a", "top_face", "junction", "bottom_speed", "bottom_speed_end", "modes",
           "cells_for", "OUTPUT_NAMES", "OUTPUT_UNITS", "TOP_KINDS", "BOTTOM_KINDS",
           "AXIAL_OUTPUT_NAMES", "AXIAL_OUTPUT_UNITS"]
