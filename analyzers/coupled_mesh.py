"""The delay window of the coupled shooting (:mod:`.coupled_shooting`): its mesh, and the
states read from an integrator's stored history.

The mesh: knots on [0, 1] (fractions of the window r): m + 1 uniform plus the breaks (the
cycle's events inside the window, where u and phi have kinks); between breaks each piece is a
not-a-knot cubic spline through its knots (:func:`.coupled_floquet.history_knots`, the mesh of
the variational monodromy). :meth:`Mesh.nodes` turns a state into the integrator's history
(:class:`~fmu_drill.numerics.coupled_integrator.HistoryNodes`: the cubic Hermite nodes of the
spline on its knots reproduce it exactly).

The functions below read the integrator's dense history and its events (the nodes it
stored, the event record): they are the only place of the coupled continuation that knows
those buffers (``HT``, ``HY``, the kernel's column and state indices), so a change of the
integrator's storage touches this module only.
"""

from __future__ import annotations

import numpy as np

from fmu_drill.numerics import coupled_model as K
from fmu_drill.numerics.coupled_integrator import HistoryNodes
from fmu_drill.physics.laws import law_of

from .arclength import Failure
from .coupled_floquet import _basis_at, _sample, history_knots
from .coupled_section import sliding_mode

BREAK_TOL = 1e-9  # a mesh is consistent when its breaks match the run's events to this * r
C_U, C_PHI, C_UP, C_PHIP = K.C_U, K.C_PHI, K.C_UP, K.C_PHIP  # history columns
EV_T, EV_FROM, EV_TO, EV_D = 0, 1, 2, 10  # columns of the event record


class ShootingError(Failure):
    """A shooting run or a Newton iteration failed (the reason says how)."""


class Mesh:
    """Knots on [0, 1] (fractions of the window r): m + 1 uniform plus the breaks, with the
    linear maps from knot values to the cubic Hermite data of the spline at the knots."""

    def __init__(self, m: int, breaks=()):
        self.m = int(m)
        hs = 1.0 / self.m
        self.breaks = tuple(sorted(float(b) for b in breaks if 0.25 * hs < b < 1.0 - 0.25 * hs))
        knots, th, Y, D = history_knots(1.0, self.m, self.breaks)
        self.knots, self.th, self.Y, self.D = knots, th, Y, D
        nk = self.nk = knots.size
        first = np.searchsorted(th, knots, side="left")
        last = np.searchsorted(th, knots, side="right") - 1
        self.SL, self.SR = D[first], D[last]  # left / right slopes per unit fraction
        # second derivatives of the cubic pieces at their ends (Hermite form)
        A2L = np.zeros((nk, nk))
        A2R = np.zeros((nk, nk))
        for i in range(nk):
            j = last[i]
            if j + 1 < th.size:
                h = th[j + 1] - th[j]
                A2R[i] = (6.0 * (Y[j + 1] - Y[j]) / h - 4.0 * D[j] - 2.0 * D[j + 1]) / h
            j = first[i] - 1
            if j >= 0:
                h = th[j + 1] - th[j]
                A2L[i] = (-6.0 * (Y[j + 1] - Y[j]) / h + 2.0 * D[j] + 4.0 * D[j + 1]) / h
        A2L[0], A2R[-1] = A2R[0], A2L[-1]
        self.A2L, self.A2R = A2L, A2R
        w = np.zeros(nk)  # trapezoid weights (phase condition)
        dk = np.diff(knots)
        w[:-1] += 0.5 * dk
        w[1:] += 0.5 * dk
        self.weights = w

    @property
    def size(self) -> int:
        """Length of the full state z."""
        return 2 * self.nk + 2

    def nodes(self, z: np.ndarray, r: float, omega0: float = np.inf) -> HistoryNodes:
        """The integrator's history for state z on the window of length r; the spline's
        slopes of phi at the knots before the last are held at phi' >= -omega0 (the bit
        does not turn backwards; a spline through the sharp stop of a stick undershoots:
        the velocity-weakening bit's near a small omega_s)."""
        nk = self.nk
        u, phi = z[:nk], z[nk:2 * nk]
        s = r * (self.knots - 1.0)
        s[-1] = 0.0
        ur, ul = self.SR @ u / r, self.SL @ u / r
        pr, pl = self.SR @ phi / r, self.SL @ phi / r
        pr[:-1] = np.maximum(pr[:-1], -omega0)
        pl[:-1] = np.maximum(pl[:-1], -omega0)
        y = np.column_stack([u, ur, phi, pr])
        y[-1, 1], y[-1, 3] = z[2 * nk], z[2 * nk + 1]
        r2 = r * r
        fm = np.column_stack([ul, self.A2L @ u / r2, pl, self.A2L @ phi / r2])
        fp = np.column_stack([ur, self.A2R @ u / r2, pr, self.A2R @ phi / r2])
        return HistoryNodes(s, y, fm, fp, tuple(r * (b - 1.0) for b in self.breaks))

    def evaluate(self, z: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, phi) of state z at fractions xi of the window (to move a state to a new mesh)."""
        val, _ = _basis_at(self.th, self.Y, self.D, np.clip(xi, 0.0, 1.0))
        return val @ z[:self.nk], val @ z[self.nk:2 * self.nk]

    def resample(self, z: np.ndarray, other: Mesh) -> np.ndarray:
        """State z (on this mesh) on mesh ``other`` (same window)."""
        u, phi = self.evaluate(z, other.knots)
        return np.concatenate([u, phi, z[-2:]])

    def same_as(self, other: Mesh, tol: float = BREAK_TOL) -> bool:
        return (self.m == other.m and len(self.breaks) == len(other.breaks)
                and all(abs(a - b) <= tol for a, b in zip(self.breaks, other.breaks,
                                                          strict=True)))


# -- reading an integrator's stored history ------------------------------------------------------
def history(integ) -> tuple[np.ndarray, np.ndarray]:
    """(times, states) of the nodes the integrator holds now (views)."""
    n = int(integ.S[K.S_N])
    return integ.HT[:n], integ.HY[:n]


def reserve(integ, nodes: int) -> None:
    """Room for ``nodes`` more history nodes without a compaction: the integrator keeps its
    history back to the delayed point only when its buffer fills (it drops what the delay no
    longer reads), while a shooting samples its image on a window of RFAC tau_n0 at the end
    of the run, longer than that when the bit turns faster than omega0 (the
    velocity-weakening bit's slip). Grows the buffers as the integrator itself does; the
    numbers of a run do not depend on the capacity."""
    n = int(integ.S[K.S_N])
    while integ.HT.shape[0] - 8 < n + nodes:
        integ._grow_history()


def events(integ) -> np.ndarray:
    """Every event of the run so far (rows of the kernel's event record)."""
    ev = integ._ev_chunks + [integ.EV[: integ.S[K.S_NEV]]]
    return np.concatenate(ev, axis=0)


def sample(integ, s: np.ndarray, column: int) -> np.ndarray:
    """Cubic Hermite value of one history column at times s."""
    return _sample(integ, s, column)


def min_speed(integ, omega0: float, t_from: float, t_to: float) -> float:
    """min of omega0 + phi' over [t_from, t_to] from the nodes (refined by the parabola through
    the smallest node and its neighbours unless the bit is at rest there: 0)."""
    T, Y = history(integ)
    sel = np.flatnonzero((T >= t_from - 1e-12) & (T <= t_to + 1e-12))
    v = Y[sel, C_PHIP]
    k = int(np.argmin(v))
    best = float(v[k])
    if 0 < k < sel.size - 1 and omega0 + best > 0.0:  # (at rest: 0, no parabola through
        # the kink of a stick)
        t3 = T[sel[k - 1:k + 2]]
        v3 = v[k - 1:k + 2]
        c = np.polyfit(t3 - t3[1], v3, 2)
        if c[0] > 0:
            best = min(best, float(c[2] - c[1] ** 2 / (4 * c[0])))
    return omega0 + best


def event_list(ev: np.ndarray, t_from: float, t_to: float, law=None) -> list:
    """(t, mode from, mode to) of the events in (t_from, t_to] (mode names of ``law``,
    default the default law's)."""
    names = (law or law_of_name()).mode_names
    sel = (ev[:, EV_T] > t_from + 1e-12) & (ev[:, EV_T] <= t_to + 1e-12)
    return [(float(e[EV_T]), names[int(e[EV_FROM])], names[int(e[EV_TO])]) for e in ev[sel]]


def law_of_name(name: str | None = None):
    from fmu_drill.physics.laws import get

    return get(name)


def entry_depth(ev: np.ndarray, T: float, law=None) -> float:
    """Largest F = D at an entry into sliding over (0, T] (the sliding region is
    0 <= F <= lambda: at F = lambda the entry becomes a bounce into V-); nan for a law
    without axial sliding."""
    slide = sliding_mode(law or law_of_name())
    if slide is None:
        return float("nan")
    sel = (ev[:, EV_TO] == slide) & (ev[:, EV_T] > 1e-12) & (ev[:, EV_T] <= T + 1e-12)
    return float(np.max(ev[sel, EV_D])) if np.any(sel) else float("nan")


def anchor_stretches(src) -> list[tuple[float, float]]:
    """(start, end) of the stretches between consecutive events in which the bit turns (the
    law does not hold it) and the axial velocity stays at u' = -v0 exactly: the shooting's
    anchor (RGD: Filippov sliding; a law without axial motion: every slip stretch)."""
    law = law_of(src.params)
    ev = events(src)
    HT, HY = history(src)
    held = law.kernel.held
    slide = sliding_mode(law)
    out = []
    for i in range(ev.shape[0] - 1):
        mode = int(ev[i, EV_TO])
        if held(mode) != 0 or (slide is not None and mode != slide):
            continue
        a, b = float(ev[i, EV_T]), float(ev[i + 1, EV_T])
        k = int(np.argmin(np.abs(HT - 0.5 * (a + b))))
        if a < HT[k] < b and HY[k, C_UP] == -src.params.v0:
            out.append((a, b))
    return out


def anchor_from(src, r: float, m: int, lo: float, hi: float):
    """State in the middle of the last complete anchor stretch (:func:`anchor_stretches`) of
    ``src`` (an integrator) whose middle lies in [lo, hi] with the whole window stored: (z,
    mesh, dphi). The start sits at a node (its state is exact), u'(t0) = -v0."""
    HT, HY = history(src)
    best = None
    for a, b in anchor_stretches(src):
        mid = 0.5 * (a + b)
        k = int(np.argmin(np.abs(HT - mid)))
        tk = float(HT[k])
        if lo <= tk <= hi and tk - r >= HT[0] and a < tk < b \
                and HY[k, C_UP] == -src.params.v0:
            best = k
    if best is None:
        raise ShootingError(f"no complete stretch with u' = -v0 (RGD: sliding) with its "
                            f"middle in [{lo:.4g}, {hi:.4g}]")
    return sample_at(src, float(HT[best]), r, m)


def sample_at(src, t0: float, r: float, m: int):
    """State (z, mesh, dphi) of the stored solution of ``src`` (an integrator) on the window
    [t0 - r, t0], breaks at its events there; t0 must be a node in sliding."""
    HT, HY = history(src)
    k = int(np.searchsorted(HT, t0))
    if k >= HT.size or HT[k] != t0 or HY[k, C_UP] != -src.params.v0:
        raise ShootingError(f"t0 = {t0:.9g} is not a node with u' = -v0 (RGD: sliding)")
    ev = events(src)
    et = ev[(ev[:, EV_T] > t0 - r) & (ev[:, EV_T] < t0), EV_T]
    mesh = Mesh(m, (et - (t0 - r)) / r)
    s = t0 - r + r * mesh.knots
    s[-1] = t0
    u = sample(src, s, C_U)
    phi = sample(src, s, C_PHI)
    row = HY[k]
    u[-1], phi[-1] = row[C_U], row[C_PHI]
    z = np.concatenate([u - row[C_U], phi, [-src.params.v0, row[C_PHIP]]])
    dphi = sample(src, s, C_PHIP)
    return z, mesh, dphi
