"""Today's fused loop, kept for the benchmarks only: the baseline in the same run.

The fused drilling-system loop and the ring-buffer string stepper as they were at commit
90ea01b (before issue 15: 50 positional arguments, the CFL-1 step on rings as a second copy of
the string step), copied verbatim apart from the cache key, so that
``benchmarks/bench_string.py`` can time it beside the one coupling of
:mod:`fmu_drill.numerics.drilling_kernel` in the same process and check that both give the
same record bit for bit. It calls the bit kernel (``coupled_kernel.advance``,
``set_weight``, ``drillbit_model.output_row``) and the top-drive law as the package does now,
so it stays a fair baseline while their signatures stay. Not part of the package.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from fmu_drill.numerics import coupled_kernel as K
from fmu_drill.numerics.drillbit_model import (
    N_OUT,
    SC_C,
    SC_L,
    SC_T0,
    SC_TS,
    SC_V0,
    SC_W0,
    SC_WOB,
    SC_WSC,
    output_row,
)
from fmu_drill.numerics.string_stepper import (
    BOT_TORQUE,
    BOT_VELOCITY,
    I_OFF,
    S_OMB,
    S_PHIB,
    S_PHIT,
    S_T,
    TOP_VELOCITY,
    bottom_speed,
    bottom_speed_end,
    junction,
    top_face,
)
from fmu_drill.physics.coupled import P_OMTOP
from fmu_drill.physics.topdrive import topdrive_step

njit = numba.njit
I_K, I_PHASE, I_ROW, I_FROZEN = range(4)
F_TAUTOP, F_OMTOP, F_TBOT, F_OMBIT, F_VBOT, F_WOB = range(6)
X_ON, X_TOPKIND, X_TOPVAL, X_Z0, X_ZB, X_WB = range(6)
ST_BAD_WOB = -100
(Q_SP, Q_J, Q_JC, Q_KP, Q_KI, Q_TMAX, Q_Z, Q_KZT, Q_FHP) = range(9)


@njit(nogil=True)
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


@njit(nogil=True)
def ring_top_b(R, B, off):
    """b of the top cell of the rings."""
    return B[off[0] + R[0]]


@njit(nogil=True)
def ring_bottom_a(R, A, off, cnt):
    """a of the bottom cell of the rings."""
    k = off.shape[0] - 1
    return A[off[k] + cnt[k] - 1 - R[k]]


@njit(nogil=True)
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



def _make_fused():  # noqa: C901 - the innermost loop of commit 90ea01b, kept verbatim
    """The fused loop of commit 90ea01b (compiled afresh, not cached)."""

    def fused_steps(nsteps, k0, h, every, IS, FX, REC, TT, ctrl, TDX, TQ,
                    A, B, off, cnt, hks, SJ, INA, INB, R, TMP, SS, sub, jb, dt, damped, z0, zb,
                    AX, A2, B2, off2, cnt2, hks2, SJ2, R2, TMP2, SS2, damped2,
                    HT, HY, HFM, HFP, OUT, EV, S, FS, P, BQ, ROW):
        """Communication steps IS[I_K] + 1 .. ``nsteps`` of a run that started after step ``k0``
        (time (k0 + k) h): top drive, string (``sub`` CFL-1 steps of ``dt`` per step), bit,
        Gauss-Seidel as :meth:`DrillingSystem.step_once`; a row of REC (:data:`RECORD`) and TT
        every ``every`` steps. Returns ``ST_DONE`` at the end, or the bit kernel's status when it
        stops (phase 1 kept: the caller finishes that bit advance and sets phase 2).

        TDX: the top-drive state (TopDrive.get_state order), TQ its parameters; A, B: the string's
        invariants (logical layout on entry and on return), SS its scalar state; AX, A2 ... SS2:
        the axial string (AX[X_ON] = 0: off, the bit keeps its weight); HT ... P: the bit
        integrator's buffers; BQ: the bit's SI scales (the SC of
        :func:`.drillbit_model.output_row`), ROW a work row for its outputs. Everything is
        updated in place.
        """
        (omega, phi, int_e, hp, tau0_prev, tau_m, accel, td_t) = (
            TDX[0], TDX[1], TDX[2], TDX[3], TDX[4], TDX[5], TDX[6], TDX[7])
        sp, J, jc, kp, ki = TQ[Q_SP], TQ[Q_J], TQ[Q_JC], TQ[Q_KP], TQ[Q_KI]
        tmax, Z, kzt, fhp = TQ[Q_TMAX], TQ[Q_Z], TQ[Q_KZT], TQ[Q_FHP]
        ts = BQ[SC_TS]
        tau_top = FX[F_TAUTOP]
        om_top = FX[F_OMTOP]
        t_bot = FX[F_TBOT]
        om_bit = FX[F_OMBIT]
        v_bot = FX[F_VBOT]
        wob = FX[F_WOB]
        axial = AX[X_ON] != 0.0
        ax_kind = int(AX[X_TOPKIND])
        ax_val = AX[X_TOPVAL]
        za0 = AX[X_Z0]
        zab = AX[X_ZB]
        wsc = BQ[SC_WSC]
        w0 = BQ[SC_W0]
        k = IS[I_K]
        phase = IS[I_PHASE]
        r = IS[I_ROW]
        frozen = IS[I_FROZEN] != 0
        R[:] = 0  # ring offsets per section (the rings start in the logical layout)
        R2[:] = 0
        status = K.ST_DONE
        while k < nsteps:
            t1 = (k0 + k + 1) * h
            if phase == 0:
                omega, phi, int_e, hp, tau0_prev, tau_m, accel = topdrive_step(
                    ctrl, h, tau_top, omega, phi, int_e, hp, tau0_prev, tau_m, accel, sp, J, jc,
                    kp, ki, tmax, Z, kzt, fhp)
                td_t += h
                om_top = omega
                ring_steps(sub, R, A, B, off, cnt, hks, SJ, INA, INB, TOP_VELOCITY, om_top,
                           BOT_TORQUE, t_bot, jb, dt, damped, z0, zb, SS)
                SS[S_T] = t1
                if jb > 0.0:
                    om_bit = SS[S_OMB]
                else:
                    om_bit = ring_bottom_a(R, A, off, cnt) - t_bot / zb
                P[P_OMTOP] = om_bit * ts
                if axial:
                    ring_steps(sub, R2, A2, B2, off2, cnt2, hks2, SJ2, INA, INB, ax_kind,
                               ax_val, BOT_VELOCITY, v_bot, 0.0, dt, damped2, za0, zab, SS2)
                    SS2[S_T] = t1
                    # the weight on bit: the force of the lowest axial cell on the bit
                    wob = zab * (ring_bottom_a(R2, A2, off2, cnt2) - v_bot)
                    if wob < 0.0:  # refused by the bit model (DrillBitModel.set_inputs)
                        status = ST_BAD_WOB
                        break
                    K.set_weight((wob - w0) / wsc, HT, HY, HFP, S, FS, P)
                    BQ[SC_WOB] = wob
                phase = 1
            if phase == 1:
                if not frozen:
                    status = K.advance(t1 / ts, HT, HY, HFM, HFP, OUT, EV, S, FS, P)
                    if status != K.ST_DONE:
                        break
                phase = 2
            # phase 2: the bit torque into the string, the string's new top torque
            n = S[K.S_N] - 1
            t_bot = BQ[SC_T0] + BQ[SC_C] * (HY[n, K.C_PHIT] - HY[n, K.C_PHI])
            v_bot = BQ[SC_V0] + BQ[SC_L] / ts * HY[n, K.C_UP]
            tau_top = z0 * (om_top - ring_top_b(R, B, off))
            k += 1
            phase = 0
            if k % every == 0:
                output_row(HT, HY, FS, S, EV, P, BQ, ROW, 0)
                if jb > 0.0:
                    wsb = SS[S_OMB]
                else:
                    wsb = ring_bottom_a(R, A, off, cnt) - t_bot / zb
                REC[r, 0] = omega
                REC[r, 1] = tau_m
                REC[r, 2] = tau_top
                REC[r, 3] = wsb
                # omega_bit, torque_string, torque_bit, wob, rop, depth, mode
                REC[r, 4] = ROW[0]
                REC[r, 5] = ROW[1]
                REC[r, 6] = ROW[2]
                REC[r, 7] = ROW[3]
                REC[r, 8] = ROW[5]
                REC[r, 9] = ROW[6]
                REC[r, 10] = ROW[12]
                if axial:
                    REC[r, 11] = zab * (ring_bottom_a(R2, A2, off2, cnt2) - v_bot)
                    if ax_kind == TOP_VELOCITY:
                        REC[r, 12] = AX[X_WB] - za0 * (ax_val - ring_top_b(R2, B2, off2))
                    else:
                        REC[r, 12] = AX[X_WB] - ax_val
                else:
                    REC[r, 11] = w0
                    REC[r, 12] = math.nan
                TT[r] = t1
                r += 1
        ring_to_logical(R, A, B, off, cnt, TMP)
        if axial:
            ring_to_logical(R2, A2, B2, off2, cnt2, TMP2)
        TDX[0], TDX[1], TDX[2], TDX[3], TDX[4], TDX[5], TDX[6], TDX[7] = (
            omega, phi, int_e, hp, tau0_prev, tau_m, accel, td_t)
        FX[F_TAUTOP] = tau_top
        FX[F_OMTOP] = om_top
        FX[F_TBOT] = t_bot
        FX[F_OMBIT] = om_bit
        FX[F_VBOT] = v_bot
        FX[F_WOB] = wob
        IS[I_K] = k
        IS[I_PHASE] = phase
        IS[I_ROW] = r
        return status

    return numba.njit(nogil=True)(fused_steps)


def _old_arrays(m):
    """(a, b, off, cnt, hks, SJ, S) of a StringModel in the layout of the old loop (copies)."""
    cnt = m.cells_per_section.copy()
    off = m.I[I_OFF:I_OFF + cnt.size].copy()
    z = m.Z
    edges = off[1:]
    z1, z2 = z[edges - 1], z[edges]
    SJ = np.ascontiguousarray(np.vstack([z1 / (z1 + z2), z2 / (z1 + z2)]))
    hks = (0.5 * (np.exp(-m.k * 1.0 * m.dt) - 1.0))[off] if m.n else np.zeros(0)
    return m.a.copy(), m.b.copy(), off, cnt, np.ascontiguousarray(hks), SJ, m.S.copy()


_KERNEL: list = []


def run_baseline(system, t_end: float, every: int = 1):
    """Run ``system`` (a fresh DrillingSystem, string with cells, axial string on, numba)
    to ``t_end`` [s] with today's fused loop on copies of its string state (its top drive and
    bit advance); returns (record, t, wall [s], cpu [s]), the times from the allocation of the
    record to the end of the loop, as ``DrillingSystem.run`` counts its own."""
    if not _KERNEL:
        _KERNEL.append(_make_fused())
    kernel = _KERNEL[0]
    w0, c0 = time.perf_counter(), time.process_time()
    td, st, ax, bit, h = system.td, system.string, system.strings.axial, system.bit, system.h
    it = bit.integrator
    p = system.td_params
    n = int(round((t_end - system.t) / h))
    rows = n // every + 1
    rec = np.zeros((rows, 13))
    tt = np.zeros(rows)
    first = np.zeros((13, 1))
    system._record(first, tt, 0)
    rec[0] = first[:, 0]
    tdx = np.array(td.get_state(), dtype=float)
    tq = np.array([p.omega_sp, p.J, td.jc, td.kp, td.ki, p.tau_max, p.Z, p.k_zt, p.f_hp])
    IS = np.array([0, 0, 1, 1 if it.status == K.ST_UNBOUNDED else 0], dtype=np.int64)
    FX = np.array([system._tau_top, st.omega_top, st.torque_bottom, 0.0, ax.omega_bottom_in,
                   bit._wob])
    A, B, off, cnt, hks, SJ, SS = _old_arrays(st)
    A2, B2, off2, cnt2, hks2, SJ2, SS2 = _old_arrays(ax)
    AX = np.array([1.0, ax.top_kind, ax.omega_top if ax.top_kind == TOP_VELOCITY else
                   ax.torque_top_in, ax.Z[0], ax.Z[-1], st.string.buoyed_weight()])
    nsec = max(off.size, off2.size)
    work = np.zeros(2 * nsec)
    ring, ring2 = np.zeros(off.size, dtype=np.int64), np.zeros(off2.size, dtype=np.int64)
    tmp, tmp2 = np.zeros(int(cnt.max())), np.zeros(int(cnt2.max()))
    sub = int(round(h / st.dt))
    k0 = system.k
    while True:
        HT, HY, HFM, HFP, OUT, EV, S, FS, P = it.buffers
        status = kernel(n, k0, h, every, IS, FX, rec, tt, td.ctrl, tdx, tq,
                        A, B, off, cnt, hks, SJ, work[:nsec], work[nsec:], ring, tmp, SS, sub,
                        st.jb, st.dt, st.damped, float(st.Z[0]), float(st.Z[-1]),
                        AX, A2, B2, off2, cnt2, hks2, SJ2, ring2, tmp2, SS2, ax.damped,
                        HT, HY, HFM, HFP, OUT, EV, S, FS, P, bit.sc, np.zeros(N_OUT))
        if status == K.ST_DONE:
            break
        if status == ST_BAD_WOB:
            bit.set_inputs(float(FX[F_OMBIT]), float(FX[F_WOB]))
        bit.advance((k0 + IS[I_K] + 1) * h)
        if it.status == K.ST_UNBOUNDED:
            IS[I_FROZEN] = 1
        IS[I_PHASE] = 2
    return rec, tt, time.perf_counter() - w0, time.process_time() - c0
