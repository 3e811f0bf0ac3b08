"""Per-cell terms in the string stepper: the cell layouts measured (issue 15, item 3).

The next issue puts Coulomb wall friction with a stick state in every string cell (MODEL.md
section 9). With CFL 1 the invariants a and b travel one cell a step, in opposite
directions; the options for a per-cell term (a state per cell that stays with the *cell*,
not with the waves) are, on well-3km (934 torsional cells in 2 sections, 574 axial), each
with the preset's damping and

* no per-cell term, and
* a dummy per-cell term of the cost of a Coulomb update: the friction cone of the cell (the
  speed v = (a + b)/2 of the cell and a second slip speed u per cell, |slip| =
  sqrt(v^2 + u^2)), stick when |slip| <= the friction impulse of the step, else slide by it
  along the slip direction (one division), the stick state written per cell. Its capacity is
  zero here, so every option gives the stepper's own state bit for bit (checked);

1. **rings, one pass in logical order** (the package: ``string_stepper``, a per-cell pass
   over at most three contiguous runs of slots per section walks the cells in logical order
   and calls the hook, ``string_stepper.with_source``);
2. rings, the damping pass, then a second pass for the per-cell term (logical order);
3. shift arrays: a and b kept in the logical layout, shifted by one cell every step (two
   copies), then one pass;
4. a double buffer: the shift and the pass in one loop from one buffer into the other.

Each figure is CPU time per step (``process_time``), median of the rounds, all options
interleaved in the same run. Run: python benchmarks/bench_string_cells.py [--steps 50000]
[--rounds 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time

import numba
import numpy as np

from fmu_drill.numerics import string_stepper as W
from fmu_drill.numerics.string_kernel import StringModel
from fmu_drill.numerics.string_stepper import (
    BOT_VELOCITY,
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
from fmu_drill.physics.string import load_string_preset

njit = numba.njit


@njit(inline="always")
def coulomb_cone(x, y, j, CP, CS):
    """The dummy Coulomb update of cell j (see the module docstring)."""
    v = 0.5 * (x + y)
    u = CP[1, j]
    s = math.sqrt(v * v + u * u)
    cap = CP[0, j]
    if s <= cap:
        dv = -v
        CS[0, j] = 1.0
    else:
        dv = -(cap * v / s)
        CS[0, j] = 0.0
    return x + dv, y + dv


@njit(inline="always")
def no_term(x, y, j, CP, CS):
    return x, y


def _options(term):  # noqa: C901 - a factory of three compiled inner loops (the options)
    """The three other layouts, compiled with the per-cell ``term``."""

    @njit(inline="always")
    def faces(A, B, ia_last, ib_first, ia_bot, ib_top, off, SJ, INA, INB, top_kind, top_val,
              bot_kind, t_bot, jb, z0, zb, S):
        """Entering values from the arriving ones (slots given by the layout)."""
        a_top, w_top0 = top_face(top_kind, top_val, B[ib_top], z0)
        INA[0] = a_top
        for k in range(off.shape[0] - 2):
            INA[k + 1], INB[k] = junction(SJ[0, k], SJ[1, k], A[ia_last[k]], B[ib_first[k]])
        a_n = A[ia_bot]
        w_b0 = bottom_speed(bot_kind, jb, S[S_OMB], a_n, t_bot, zb)
        INB[off.shape[0] - 2] = 2.0 * w_b0 - a_n
        return w_top0, w_b0, a_n

    @njit(inline="always")
    def end(S, dt, top_kind, top_val, bot_kind, t_bot, jb, zb, z0, w_top0, w_b0, a_n, a_n1,
            b0):
        w_b1 = bottom_speed_end(bot_kind, jb, dt, w_b0, a_n, a_n1, t_bot, zb)
        if jb > 0.0:
            S[S_OMB] = w_b1
        w_top1 = top_val if top_kind == TOP_VELOCITY else b0 + top_val / z0
        S[S_PHIT] += 0.5 * dt * (w_top0 + w_top1)
        S[S_PHIB] += 0.5 * dt * (w_b0 + w_b1)
        S[S_T] += dt

    @njit
    def rings_two_passes(nsteps, R, A, B, off, hks, SJ, INA, INB, CP, CS, top_kind, top_val,
                         bot_kind, t_bot, jb, dt, z0, zb, S, ia_last, ib_first):
        nsec = off.shape[0] - 1
        n = off[nsec]
        for _ in range(nsteps):
            for k in range(nsec - 1):
                ia_last[k] = off[k + 1] - 1 - R[k]
                ib_first[k] = off[k + 1] + R[k + 1]
            w_top0, w_b0, a_n = faces(A, B, ia_last, ib_first, off[nsec] - 1 - R[nsec - 1],
                                      R[0], off, SJ, INA, INB, top_kind, top_val, bot_kind,
                                      t_bot, jb, z0, zb, S)
            for k in range(nsec):
                n1 = off[k + 1] - off[k]
                r1 = R[k]
                A[off[k + 1] - 1 - r1] = INA[k]
                B[off[k] + r1] = INB[k]
                r1 += 1
                R[k] = 0 if r1 == n1 else r1
            for sweep in range(2):
                for k in range(nsec):
                    o = off[k]
                    n1 = off[k + 1] - o
                    hk = hks[k]
                    r1 = R[k]
                    ia = n1 - r1 if r1 > 0 else 0
                    ib = r1
                    j = 0
                    while j < n1:
                        m = min(n1 - ia, n1 - ib, n1 - j)
                        Av = A[o + ia:o + ia + m]
                        Bv = B[o + ib:o + ib + m]
                        if sweep == 0:
                            for q in range(m):
                                x = Av[q]
                                y = Bv[q]
                                w = (x + y) * hk
                                Av[q] = x + w
                                Bv[q] = y + w
                        else:
                            for q in range(m):
                                Av[q], Bv[q] = term(Av[q], Bv[q], o + j + q, CP, CS)
                        j += m
                        ia = 0 if ia + m == n1 else ia + m
                        ib = 0 if ib + m == n1 else ib + m
            end(S, dt, top_kind, top_val, bot_kind, t_bot, jb, zb, z0, w_top0, w_b0, a_n,
                A[off[nsec] - 1 - R[nsec - 1]], B[R[0]])
        return n

    @njit
    def shift_arrays(nsteps, A, B, off, hks, SJ, INA, INB, CP, CS, top_kind, top_val,
                     bot_kind, t_bot, jb, dt, z0, zb, S, ia_last, ib_first):
        nsec = off.shape[0] - 1
        n = off[nsec]
        for k in range(nsec - 1):
            ia_last[k] = off[k + 1] - 1
            ib_first[k] = off[k + 1]
        A1 = A[1:]
        B1 = B[1:]
        for _ in range(nsteps):
            w_top0, w_b0, a_n = faces(A, B, ia_last, ib_first, n - 1, 0, off, SJ, INA, INB,
                                      top_kind, top_val, bot_kind, t_bot, jb, z0, zb, S)
            for q in range(n - 2, -1, -1):
                A1[q] = A[q]
            for q in range(n - 1):
                B[q] = B1[q]
            for k in range(nsec):
                A[off[k]] = INA[k]
                B[off[k + 1] - 1] = INB[k]
            for k in range(nsec):
                hk = hks[k]
                lo = off[k]
                m = off[k + 1] - lo
                Av = A[lo:lo + m]
                Bv = B[lo:lo + m]
                for q in range(m):
                    x = Av[q]
                    y = Bv[q]
                    w = (x + y) * hk
                    Av[q], Bv[q] = term(x + w, y + w, lo + q, CP, CS)
            end(S, dt, top_kind, top_val, bot_kind, t_bot, jb, zb, z0, w_top0, w_b0, a_n,
                A[n - 1], B[0])
        return n

    @njit(inline="always")
    def cell(x, y, hk, j, CP, CS):
        w = (x + y) * hk
        return term(x + w, y + w, j, CP, CS)

    @njit
    def double_buffer(nsteps, A2, B2, off, hks, SJ, INA, INB, CP, CS, top_kind, top_val,
                      bot_kind, t_bot, jb, dt, z0, zb, S, ia_last, ib_first):
        """A2, B2: (2, n), the state in row 0 on entry and on return (nsteps even)."""
        nsec = off.shape[0] - 1
        n = off[nsec]
        for k in range(nsec - 1):
            ia_last[k] = off[k + 1] - 1
            ib_first[k] = off[k + 1]
        p = 0
        for _ in range(nsteps):
            A = A2[p]
            B = B2[p]
            An = A2[1 - p]
            Bn = B2[1 - p]
            w_top0, w_b0, a_n = faces(A, B, ia_last, ib_first, n - 1, 0, off, SJ, INA, INB,
                                      top_kind, top_val, bot_kind, t_bot, jb, z0, zb, S)
            for k in range(nsec):
                lo = off[k]
                hi = off[k + 1]
                hk = hks[k]
                if hi - lo == 1:
                    An[lo], Bn[lo] = cell(INA[k], INB[k], hk, lo, CP, CS)
                    continue
                An[lo], Bn[lo] = cell(INA[k], B[lo + 1], hk, lo, CP, CS)
                mm = hi - lo - 2
                Av = A[lo:lo + mm]
                Bv = B[lo + 2:lo + 2 + mm]
                Anv = An[lo + 1:lo + 1 + mm]
                Bnv = Bn[lo + 1:lo + 1 + mm]
                for q in range(mm):
                    Anv[q], Bnv[q] = cell(Av[q], Bv[q], hk, lo + 1 + q, CP, CS)
                An[hi - 1], Bn[hi - 1] = cell(A[hi - 2], INB[k], hk, hi - 1, CP, CS)
            p = 1 - p
            end(S, dt, top_kind, top_val, bot_kind, t_bot, jb, zb, z0, w_top0, w_b0, a_n,
                A2[p][n - 1], B2[p][0])
        return n

    return {"rings, damping pass + a second pass": rings_two_passes,
            "shift arrays (two copies) + one pass": shift_arrays,
            "double buffer, shift and pass in one loop": double_buffer}


OPTIONS = {"none": _options(no_term), "coulomb": _options(coulomb_cone)}
HOOKED = W.with_source(coulomb_cone)
PACKAGE = "rings, one pass in logical order (package)"


def _line(kind: str) -> StringModel:
    p = load_string_preset("well-3km")
    if kind == "torsional":
        m = StringModel(p.string, dt=1e-3, cell_terms=(2, 1))
        m.set_steady(2 * math.pi, 5000.0)
        m.set_inputs(omega_top=2 * math.pi + 0.3, torque_bottom=4000.0)
    else:
        m = StringModel(p.string, dt=1e-3, kind="axial", top="force", bottom="velocity",
                        cell_terms=(2, 1))
        m.set_steady(0.004, 45e3)
        m.set_inputs(omega_bottom=0.01)
    m.cell_params[1] = 0.01  # the second slip speed; the capacity (row 0) stays zero
    return m


def run(option: str, term: str, kind: str, n: int) -> tuple[float, np.ndarray]:
    """CPU [us] per step of ``option`` and the final state (cells, scalar state)."""
    m = _line(kind)
    if option == PACKAGE:
        if term == "coulomb":
            m.set_source(True)
            fn = HOOKED.steps
        else:
            fn = W.steps
        fn(m.F, m.I, 2)
        c0 = time.process_time()
        fn(m.F, m.I, n)
        c = time.process_time() - c0
        return c / n * 1e6, np.concatenate([m.a, m.b, m.S])
    f = OPTIONS[term][option]
    a, b, S = m.a.copy(), m.b.copy(), m.S.copy()
    off = np.concatenate([[0], np.cumsum(m.cells_per_section)]).astype(np.int64)
    nsec = off.size - 1
    g = W.geometry(m.I)
    hks = m.F[g[W.G_HK]:g[W.G_HK] + nsec].copy()
    SJ = np.vstack([m.F[g[W.G_S1] + 1:g[W.G_S1] + nsec], m.F[g[W.G_S2] + 1:g[W.G_S2] + nsec]])
    top = m.top_kind
    tv = m.omega_top if top == TOP_VELOCITY else m.torque_top_in
    tb = m.omega_bottom_in if m.bottom_kind == BOT_VELOCITY else m.torque_bottom
    rest = (off, hks, np.ascontiguousarray(SJ), np.zeros(nsec), np.zeros(nsec),
            np.ascontiguousarray(m.cell_params), np.zeros((1, m.n)), top, tv, m.bottom_kind,
            tb, m.jb, m.dt, float(m.Z[0]), float(m.Z[-1]), S,
            np.zeros(nsec, dtype=np.int64), np.zeros(nsec, dtype=np.int64))
    if option.startswith("double"):
        A2, B2 = np.zeros((2, m.n)), np.zeros((2, m.n))
        A2[0], B2[0] = a, b
        call = lambda k: f(k, A2, B2, *rest)  # noqa: E731
    elif option.startswith("rings"):
        R = np.zeros(nsec, dtype=np.int64)
        call = lambda k: f(k, R, a, b, *rest)  # noqa: E731
    else:
        call = lambda k: f(k, a, b, *rest)  # noqa: E731
    call(2)
    c0 = time.process_time()
    call(n)
    c = time.process_time() - c0
    if option.startswith("double"):
        a, b = A2[0], B2[0]
    elif option.startswith("rings"):
        m.A[:], m.B[:], m.R[:] = a, b, R  # rotate back with the package's own routine
        W.to_logical(m.F, m.I)
        a, b = m.A, m.B
    return c / n * 1e6, np.concatenate([a, b, S])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=50_000, help="steps per run (even)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    n = a.steps + a.steps % 2
    options = [PACKAGE, *OPTIONS["none"]]
    times: dict = {}
    same = True
    load = [os.getloadavg()[0]]
    for _ in range(a.rounds):
        for kind in ("torsional", "axial"):
            ref = None
            for term in ("none", "coulomb"):
                for opt in options:
                    us, x = run(opt, term, kind, n)
                    times.setdefault((kind, term, opt), []).append(us)
                    ref = x if ref is None else ref
                    same &= bool(np.array_equal(ref, x))
        load.append(os.getloadavg()[0])
    med = {k: statistics.median(v) for k, v in times.items()}
    if a.json:
        print(json.dumps({"us_per_step": {"/".join(k): v for k, v in med.items()},
                          "runs": {"/".join(k): v for k, v in times.items()},
                          "same_state": same, "load": load}))
        return
    print(f"well-3km, {n} steps a run, median of {a.rounds} rounds, CPU us per step; load "
          f"{', '.join(f'{x:.1f}' for x in load)}; every option's state equal bit for bit: "
          f"{same}")
    print(f"{'option':<45} {'term':<8} {'torsional':>9} {'axial':>7} {'both':>7} {'vs pkg':>7}")
    for term in ("none", "coulomb"):
        base = med[("torsional", term, PACKAGE)] + med[("axial", term, PACKAGE)]
        for opt in options:
            t, x = med[("torsional", term, opt)], med[("axial", term, opt)]
            print(f"{opt:<45} {term:<8} {t:9.3f} {x:7.3f} {t + x:7.3f} {(t + x) / base:7.2f}")


if __name__ == "__main__":
    main()
