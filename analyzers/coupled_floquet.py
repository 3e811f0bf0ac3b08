"""Floquet multipliers of a periodic orbit of the coupled model (8)-(11) from its Jacobians.

Along a periodic solution z(t) = (u, u', phi, phi') (dimensionless, MODEL.md section 2; the
top angle phi_top is an input held at its steady value: constant top-drive speed) the
perturbation obeys the variational DDE with state-dependent delay

    dz'(t) = A(t) dz(t) + B(t) dz(t - tau_n(t))                                        (V)

with A = d f/d z, B = d f/d z(t - tau_n) the exported Jacobians (the delay is eliminated
through (10), :func:`fmu_drill.physics.coupled.jacobians`), and a jump dz+ = S dz- at every
event (saltation). B acts only on the delayed positions (the surface rho~ = u~ on bottom and
phi~), so the state of (V) at t0 is (du, dphi) on [t0 - r, t0] with r = max(tau_n(t) - (t - t0))
over the period, plus (du', dphi') at t0.

Discretization (as the axial analyzer, :mod:`.variational`): du and dphi on m+1 uniform
nodes of [t0 - r, t0] (not-a-knot cubic splines split at the orbit's events, where du and
dphi have kinks), du'(t0), dphi'(t0): 2 m + 4 unknowns. All basis perturbations are
integrated at once along the orbit's nodes by classical RK4; the perturbation history is the
cubic Hermite interpolant of (du, du') and (dphi, dphi') on those nodes (left and right slopes
at events). Coefficients: the Jacobians at the nodes, linear in time over each step (a node at
an event carries none: the neighbour of the same mode is held), tau_n linear between nodes.
The image of the basis sampled on [t0 + T - r, t0 + T] gives the (2m+4) x (2m+4) monodromy
matrix; its eigenvalues approximate the Floquet multipliers (error O(h^2) from the linear
coefficients, O(hs^4) from the history mesh).

Saltation matrices of the events the supported orbits visit (Filippov, on bottom):

* entering sliding from V+ or V- (u' + v0 = 0 with 0 <= F <= lambda): the generic formula
  S = I + (f+ - f-) e_{u'}^T / u''-  gives du'+ = 0 and dphi'+ = dphi'- - (beta/psi) du'-,
  independently of F;
* leaving sliding (F = 0 to V+, F = lambda to V-): the field is continuous there, S = I.

Other events (stick, lift-off, V+ <-> V- crossings, band modes) are refused (``ParameterError``
naming the event). Trivial multipliers: 1 (the time shift of the autonomous orbit) and 1 (the
depth translation u -> u + c of the whole history: D depends only on u - u~).

The input is a :class:`CoupledOrbit`; :func:`orbit_from_trajectory` makes one from a core
:class:`~fmu_drill.numerics.coupled_trajectory.CoupledTrajectory`, and
:func:`fmu_drill.cosim.trajectory.orbit_from_cosim` from a co-simulation record of the DrillBit
FMU (its exported J_A, J_B, t_n, mode and event times).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.interpolate import CubicSpline

from fmu_drill.errors import ParameterError, check_int
from fmu_drill.numerics.coupled_orbit import CoupledOrbit
from fmu_drill.numerics.hermite import HermiteHistory, hist_sample
from fmu_drill.physics.laws import law_of

from .coupled_section import section_period, section_times, sliding_mode
from .hookspec import AnalyzerInfo, hookimpl
from .result import AnalysisResult

NAME = "coupled-floquet"
TRIVIAL_TOL = 1e-3  # the time-shift multiplier is O(h^2)-accurate (4e-5 at h = 0.005)


def orbit_from_trajectory(tr) -> CoupledOrbit:
    """:class:`CoupledOrbit` of a core trajectory recorded with every node (record_stride 1)."""
    if tr.record_stride != 1:
        raise ParameterError("trajectory", f"record_stride {tr.record_stride}",
                             "a trajectory with every node recorded (record_stride = 1)")
    A, B, _ = tr.jacobians()
    ev = tr.events
    et = ev["t"] if len(ev) else np.zeros(0)
    is_ev = np.isin(tr.t, et)
    return CoupledOrbit(params=tr.params, t=tr.t.copy(), z=tr.y[:, :4].copy(),
                        A=A[:, :4, :4].copy(), B=B[:, :4, :4].copy(), tau_n=tr.tau_n.copy(),
                        mode=tr.mode.copy(), event_node=is_ev, events_t=et.copy(),
                        events_from=ev["mode_from"].astype(int) if len(ev) else np.zeros(0, int),
                        events_to=ev["mode_to"].astype(int) if len(ev) else np.zeros(0, int),
                        source="core")


# -- saltation: the law's (physics.laws: rgd.saltation for the RGD law) ----------------------
def saltation(mode_from: int, mode_to: int, p) -> np.ndarray:
    """Jump dz+ = S dz- of (V) at an event from ``mode_from`` to ``mode_to`` (z = (u, u',
    phi, phi')): the bit-rock law's saltation matrix."""
    return law_of(p).saltation(mode_from, mode_to, p)


# -- coefficients of (V) on the steps ------------------------------------------------------------
def _lagrange(tj: np.ndarray, s: float) -> np.ndarray:
    """Weights of the Lagrange interpolant through the times tj, at s."""
    w = np.ones(tj.size)
    for i in range(tj.size):
        for j in range(tj.size):
            if i != j:
                w[i] *= (s - tj[j]) / (tj[i] - tj[j])
    return w


class _Coefficients:
    """A(s), B(s), tau_n(s) on a step: cubic Lagrange through the nearest (up to 4) regular
    nodes of the step's own smooth segment (a node at an event carries none).

    Segments are bounded by the events and by the breaking points t_b - tau_n(t_b) = t_e of
    the past events t_e, where the delayed velocities in the Jacobians (omega~, v~) have a
    kink (the accelerations jump at t_e). Exact at the nodes, O(h^4) in between; near a cut
    the segment may hold fewer nodes (the order drops: quadratic, linear, one node held)."""

    def __init__(self, orb: CoupledOrbit, k_lo: int = 0, k_hi: int | None = None):
        self.orb = orb
        A = orb.A.reshape(orb.t.size, -1)
        self.ok = ~orb.event_node & np.all(np.isfinite(A), axis=1) & np.isfinite(orb.tau_n)
        lo = max(0, k_lo - 8)
        hi = orb.t.size if k_hi is None else min(orb.t.size, k_hi + 9)
        t, sig = orb.t[lo:hi], orb.t[lo:hi] - orb.tau_n[lo:hi]
        et = orb.events_t
        cuts = list(et[(et >= t[0]) & (et <= t[-1])])
        for te in et[(et >= sig.min()) & (et <= sig.max())]:  # breaking points: sigma = te
            j = np.flatnonzero((sig[:-1] < te) & (sig[1:] >= te))
            for i in j:
                w = (te - sig[i]) / (sig[i + 1] - sig[i])
                cuts.append(t[i] + w * (t[i + 1] - t[i]))
        t = orb.t
        self.cuts = np.unique(cuts)
        # a node's segment: cuts at or before it (an event node starts the next segment)
        self.seg = np.searchsorted(self.cuts, t + 1e-12 * (1.0 + np.abs(t)), side="right")
        self.seg[~orb.event_node] = np.searchsorted(self.cuts, t[~orb.event_node], side="right")

    def __call__(self, k: int, s: float, inside: float):
        """Coefficients at s for step k; ``inside`` is a time strictly inside the step on the
        side of s (it picks the segment of s when a cut lies at s)."""
        o = self.orb
        seg = np.searchsorted(self.cuts, inside, side="right")
        lo, hi = max(0, k - 3), min(o.t.size, k + 5)
        j = np.arange(lo, hi)
        j = j[self.ok[lo:hi] & (self.seg[lo:hi] == seg)]
        if j.size == 0:
            same = np.flatnonzero(self.ok & (o.mode == o.mode[k]))
            if same.size == 0:
                names = law_of(o.params).mode_names
                raise ParameterError("orbit", f"mode {names[o.mode[k]]} at t = "
                                     f"{o.t[k]:.9g}", "a mode with a node carrying a Jacobian")
            j = same[np.argsort(np.abs(o.t[same] - s))[:1]]
        j = j[np.argsort(np.abs(o.t[j] - s))[:4]]
        w = _lagrange(o.t[j], s)
        return (np.tensordot(w, o.A[j], 1), np.tensordot(w, o.B[j], 1),
                float(w @ o.tau_n[j]))


def history_knots(r: float, m: int, breaks) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
    """Continuous cardinal interpolants on [0, r] with kinks allowed at ``breaks``.

    Knots: the uniform mesh r i/m (those within hs/4 of a break dropped) plus the breaks;
    between breaks each piece is a not-a-knot cubic spline through its knots (the breaks are
    shared knots, so the functions are continuous there: du and dphi are continuous with
    kinks at the events). Returns (knots, th, Y, D): the nodes th (each break twice), the values
    Y and slopes D (len(th), len(knots)) of the cardinal functions there (left, then right
    slope at a break)."""
    hs = r / m
    grid = hs * np.arange(m + 1)
    br = np.array(sorted(b for b in breaks if 0.25 * hs < b < r - 0.25 * hs))
    keep = np.ones(grid.size, bool)
    for b in br:
        keep &= np.abs(grid - b) >= 0.25 * hs
    knots = np.union1d(grid[keep], br)
    cuts = np.concatenate([[0.0], br, [r]])
    th, Y, D = [], [], []
    nk = knots.size
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        idx = np.flatnonzero((knots >= a - 1e-12 * r) & (knots <= b + 1e-12 * r))
        x = knots[idx]
        bc = "not-a-knot" if idx.size >= 4 else "natural"
        sp = CubicSpline(x, np.eye(idx.size), bc_type=bc)
        vals = np.zeros((x.size, nk))
        slopes = np.zeros((x.size, nk))
        vals[:, idx] = sp(x)
        slopes[:, idx] = sp(x, 1)
        th.append(x)
        Y.append(vals)
        D.append(slopes)
    return knots, np.concatenate(th), np.vstack(Y), np.vstack(D)


def _field(A, B, z, zd):
    """(V) for all columns: A (4,4) @ z (4, nc) + B[:, (0, 2)] @ (du~, dphi~) (2, nc)."""
    return A @ z + B[:, (0, 2)] @ zd


def _stage_coefficients(coef, k: int, a: float, b: float) -> list:
    """(A, B, sigma) of step k over [a, b] at its start, middle and end (each on its own
    side of the step's ends)."""
    st = []
    for s_, ins in ((a, a + 1e-9 * (b - a)), (0.5 * (a + b), 0.5 * (a + b)),
                    (b, b - 1e-9 * (b - a))):
        A_, B_, tn = coef(k, s_, ins)
        st.append((A_, B_, s_ - tn))
    return st


def _saltations(orb: CoupledOrbit, TF) -> dict:
    """The saltation matrices at the nodes TF[j] of the window (TF[0], TF[-1]] where the orbit
    has events (each event exactly at a node: a record of every node), by node index."""
    p = orb.params
    t0, t_end = TF[0], TF[-1]
    tol = 1e-11 * (1.0 + abs(t_end))
    sal = {}
    for te, mf, mt in zip(orb.events_t, orb.events_from, orb.events_to, strict=True):
        if t0 + tol < te <= t_end + tol:
            j = int(np.argmin(np.abs(TF - te)))
            if abs(TF[j] - te) > tol:
                raise ParameterError("orbit", f"event at t = {te:.12g}",
                                     "events at node times (record every node)")
            sal[j] = saltation(int(mf), int(mt), p) @ sal.get(j, np.eye(4))
    return sal


def monodromy(orb: CoupledOrbit, t0: float, period: float, m: int, r: float | None = None,
              breaks=None, start_of_record: bool = False) -> dict:
    """Monodromy matrix of (V) over [t0, t0 + period] on the history mesh (module docstring).

    ``start_of_record``: t0 may lie less than r after the orbit's first node (a run started
    at t0 from a given history: (V) needs the orbit's Jacobians only on [t0, t0 + period]).

    t0 must be a node of ``orb`` outside sliding, not at an event. r: history length (default
    the largest t0 - (t - tau_n(t)) over the period, rounded up to 1e-3). Returns {"M", "r",
    "hs", "breaks", "unknowns"}; unknowns are du(t0 - r + i hs), dphi(t0 - r + i hs) (i = 0..m),
    du'(t0), dphi'(t0).
    """
    p = orb.params
    t = orb.t
    k0 = int(np.argmin(np.abs(t - t0)))
    if abs(t[k0] - t0) > 1e-9 * (1 + abs(t0)):
        raise ParameterError("t0", t0, "a node time of the orbit")
    t0 = float(t[k0])
    if orb.event_node[k0] or orb.mode[k0] not in law_of(p).slip_modes:
        raise ParameterError("t0", t0, "a node inside a slipping stretch (V+ or V-), not at "
                             "an event")
    t_end = t0 + period
    if t_end > t[-1] + 1e-12:
        raise ParameterError("period", period, f"at most t_end - t0 = {t[-1] - t0:.9g}")
    k1 = int(np.searchsorted(t, t_end - 1e-12 * (1 + abs(t_end))))
    TF = np.append(t[k0:k1], t_end) if t[k1] > t_end + 1e-12 * (1 + t_end) else t[k0:k1 + 1]
    nsteps = TF.size - 1
    coef = _Coefficients(orb, k0, k0 + nsteps)
    stages = [_stage_coefficients(coef, k0 + k, TF[k], TF[k + 1]) for k in range(nsteps)]
    sigma = np.array([st[0][2] for st in stages] + [stages[-1][2][2]])
    if r is None:
        r = _history_length(orb, t0, float(np.max(t0 - sigma)))
    if t0 - r < t[0] - 1e-12 and not start_of_record:
        raise ParameterError("t0", t0, f"at least r = {r:.6g} after the start of the orbit")
    m = check_int("m", m, 8, 20000)
    hs = r / m
    et = orb.events_t
    if breaks is None:
        win = (et > t_end - r) & (et < t_end)
        breaks = np.unique(et[win] - (t_end - r))
    knots, th, Yb, Db = history_knots(r, m, breaks)
    nk = knots.size
    nc = 2 * nk + 2
    hist = HermiteHistory(th.size + 2 * nsteps + 4, (2, nc))
    for i in range(th.size):
        y = np.zeros((2, nc))
        d = np.zeros((2, nc))
        y[0, :nk] = Yb[i]
        y[1, nk:2 * nk] = Yb[i]
        d[0, :nk] = Db[i]
        d[1, nk:2 * nk] = Db[i]
        hist.append(t0 - r + th[i], y, d, d)
    hist.T[hist.n - 1] = t0
    z = np.zeros((4, nc))
    z[0] = hist.Y[hist.n - 1, 0]
    z[2] = hist.Y[hist.n - 1, 1]
    z[1, 2 * nk] = 1.0
    z[3, 2 * nk + 1] = 1.0
    hist.FP[hist.n - 1] = z[(1, 3), :]
    sal = _saltations(orb, TF)
    for k in range(nsteps):
        s = TF[k + 1] - TF[k]
        (A0, B0, s0), (Am, Bm, sm), (A1, B1, s1) = stages[k]
        d0, dm, d1 = hist.value(s0), hist.value(sm), hist.value(s1)
        k1_ = _field(A0, B0, z, d0)
        hist.FP[hist.n - 1] = k1_[(0, 2), :]
        k2_ = _field(Am, Bm, z + 0.5 * s * k1_, dm)
        k3_ = _field(Am, Bm, z + 0.5 * s * k2_, dm)
        k4_ = _field(A1, B1, z + s * k3_, d1)
        z = z + s * (k1_ + 2.0 * k2_ + 2.0 * k3_ + k4_) / 6.0
        fm = _field(A1, B1, z, d1)[(0, 2), :]
        if k + 1 in sal:
            z = sal[k + 1] @ z
        hist.append(TF[k + 1], z[(0, 2), :], fm, z[(1, 3), :])
    samples = t_end - r + knots
    du = np.zeros((nk, nc))
    dphi = np.zeros((nk, nc))
    for i, s in enumerate(samples[:-1]):
        v = hist.value(s)
        du[i], dphi[i] = v[0], v[1]
    du[-1], dphi[-1] = z[0], z[2]
    M = np.vstack([du, dphi, z[1][None, :], z[3][None, :]])
    return {"M": M, "r": r, "hs": hs, "breaks": np.asarray(breaks), "t0": t0, "knots": knots,
            "unknowns": "du(t0-r+knots), dphi(t0-r+knots), du'(t0), dphi'(t0)"}


def _basis_at(th: np.ndarray, Y: np.ndarray, D: np.ndarray, s: np.ndarray, left: bool = False):
    """Values and slopes at s of the cardinal history functions given on their knots th
    (values Y, slopes D, breaks twice): cubic Hermite between knots reproduces each spline
    piece exactly; at a break the piece on the right is used (on the left if ``left``)."""
    if left:
        k = np.clip(np.searchsorted(th, s, side="left") - 1, 0, th.size - 2)
        while np.any(th[k + 1] == th[k]):  # zero-length segment (a break): step left
            k = np.where(th[k + 1] == th[k], np.maximum(k - 1, 0), k)
    else:
        k = np.clip(np.searchsorted(th, s, side="right") - 1, 0, th.size - 2)
        while np.any(th[k + 1] == th[k]):  # zero-length segment (a break): step right
            k = np.where(th[k + 1] == th[k], np.minimum(k + 1, th.size - 2), k)
    h = (th[k + 1] - th[k])[:, None]
    x = (s - th[k])[:, None] / h
    x2, x3 = x * x, x * x * x
    val = ((2 * x3 - 3 * x2 + 1) * Y[k] + (x3 - 2 * x2 + x) * h * D[k]
           + (-2 * x3 + 3 * x2) * Y[k + 1] + (x3 - x2) * h * D[k + 1])
    der = ((6 * x2 - 6 * x) * Y[k] / h + (3 * x2 - 4 * x + 1) * D[k]
           + (-6 * x2 + 6 * x) * Y[k + 1] / h + (3 * x2 - 2 * x) * D[k + 1])
    return val, der


def _sample(integ, s: np.ndarray, c: int) -> np.ndarray:
    """Cubic Hermite value of history column c of the integrator at times s."""
    return hist_sample(integ.HT, integ.HY, integ.HFM, integ.HFP, int(integ.S[1]), s, c)


def monodromy_finite_difference(integ, period: float, m: int, r: float, breaks,
                                delta: float = 1e-7, columns=None) -> np.ndarray:
    """Monodromy of the period map of the core integrator by central differences, with
    state rollback (independent of the Jacobians and of the saltation matrices).

    ``integ``: a :class:`~fmu_drill.numerics.coupled_integrator.CoupledIntegrator` standing at
    t0 (recording every node), in a slipping mode. Each unknown of :func:`monodromy` (same
    history mesh and ``breaks``) is perturbed by +-delta in the stored history (u and the
    surface rho together, phi; slopes included), the accelerations, delay and depth at t0 are
    re-evaluated, the integrator runs to t0 + period and the image is sampled on the same
    mesh; ``get_state``/``set_state`` restore the clean state between runs.
    """
    from fmu_drill.numerics import coupled_kernel as K

    knots, th, Yb, Db = history_knots(r, m, breaks)
    nk = knots.size
    n = int(integ.S[K.S_N])
    t0 = float(integ.HT[n - 1])
    lo = int(np.searchsorted(integ.HT[:n], t0 - r - 1e-12))
    if lo == 0 and integ.HT[0] > t0 - r + 1e-9:
        raise ParameterError("r", r, "at most the stored history length")
    kk = np.arange(lo, n)
    val, der = _basis_at(th, Yb, Db, integ.HT[kk] - (t0 - r))
    _, der_left = _basis_at(th, Yb, Db, integ.HT[kk] - (t0 - r), left=True)
    clean = integ.get_state()
    samples = t0 + period - r + knots
    nc = 2 * nk + 2
    cols = range(nc) if columns is None else columns

    def image(j, sgn):
        integ.set_state(clean)
        d = sgn * delta
        HY, HFM, HFP = integ.HY, integ.HFM, integ.HFP
        if j < 2 * nk:
            cu, cs = ((K.C_U, K.C_RHO), K.C_UP) if j < nk else ((K.C_PHI,), K.C_PHIP)
            i = j if j < nk else j - nk
            for c in cu:
                HY[kk, c] += d * val[:, i]
                HFM[kk, c] += d * der_left[:, i]
                HFP[kk, c] += d * der[:, i]
            HY[kk, cs] += d * der[:, i]
            HY[n - 1, cs] -= d * der[-1, i]  # the current velocity is its own unknown
        else:
            cs = K.C_UP if j == 2 * nk else K.C_PHIP
            HY[n - 1, cs] += d
        integ.restart(int(integ.S[K.S_MODE]))  # right derivatives, delay and depth at t0
        integ.advance(t0 + period)
        z = integ.state
        return np.concatenate([_sample(integ, samples[:-1], K.C_U), [z[0]],
                               _sample(integ, samples[:-1], K.C_PHI), [z[2]], [z[1], z[3]]])

    M = np.zeros((nc, nc))
    for j in cols:
        M[:, j] = (image(j, 1.0) - image(j, -1.0)) / (2.0 * delta)
    integ.set_state(clean)
    return M


def _history_length(orb: CoupledOrbit, t0: float, r_min: float) -> float:
    """r >= r_min with the window start t0 - r in the middle of a gap between events (the
    kinks of du, dphi): the midpoint of the gap holding t0 - r_min, or of the gap before if
    that midpoint lies after t0 - r_min."""
    s = t0 - r_min
    et = np.unique(orb.events_t)
    j = int(np.searchsorted(et, s))
    if j == 0 or j >= et.size:
        return r_min
    mid = 0.5 * (et[j - 1] + et[j])
    if mid > s:
        if j < 2:
            return r_min
        mid = 0.5 * (et[j - 2] + et[j - 1])
    return t0 - mid


def _section(orb: CoupledOrbit) -> np.ndarray:
    """The section of a cycle that does not stick (:mod:`.coupled_section`): the entries
    into sliding of a law with axial sliding (RGD: :meth:`CoupledOrbit.entries`), else the
    upward crossings of phi' = 0."""
    return section_times(law_of(orb.params), False, orb.events_t, orb.events_from,
                         orb.events_to, orb.t, orb.z[:, 3])[0]


def measure_period(orb: CoupledOrbit, n_last: int = 4) -> tuple[float, float]:
    """(period, spread) from the last crossings of the section (the entries into sliding:
    exact event times): the last interval and the max - min of the last ``n_last``. (nan,
    nan) with fewer crossings."""
    return section_period(_section(orb), n_last)


def choose_t0(orb: CoupledOrbit, period: float) -> float:
    """A node in the middle of the last slipping stretch that leaves one period behind it."""
    t = orb.t
    e = _section(orb)
    e = e[e <= t[-1] - 1e-9]
    limit = t[-1] - period
    cand = e[e <= limit + 1e-12]
    if cand.size == 0:
        raise ParameterError("orbit", f"length {t[-1] - t[0]:.6g}", "at least one period "
                             "after an entry into sliding plus the delay")
    te = cand[-1]
    slide = sliding_mode(law_of(orb.params))
    ex = orb.events_t[(orb.events_t < te) & ((orb.events_to != slide) if slide is not None
                                             else True)]
    ts = ex[-1] if ex.size else te - 0.1 * period
    mid = 0.5 * (ts + te)
    slip = law_of(orb.params).slip_modes
    ok = np.flatnonzero(~orb.event_node & np.isin(orb.mode, slip) & (t > ts) & (t < te))
    if ok.size == 0:
        raise ParameterError("orbit", "no node in a slipping stretch", "record every node")
    return float(t[ok[np.argmin(np.abs(t[ok] - mid))]])


def coupled_floquet(orb: CoupledOrbit, m: int | None = None, period: float | None = None,
                    t0: float | None = None) -> AnalysisResult:
    """Floquet multipliers of the periodic orbit recorded in ``orb`` (its last full period)."""
    t_start = time.perf_counter()
    p = orb.params
    T, spread = measure_period(orb)
    if period is not None:
        T = float(period)
    params = p.to_dict()
    opts = {"source": orb.source}
    if not math.isfinite(T):
        return AnalysisResult(NAME, False, reason="no periodic sliding sequence in the orbit",
                              params=params, options=opts)
    if t0 is None:
        t0 = choose_t0(orb, T)
    h = float(np.median(np.diff(orb.t)))
    if m is None:
        m = max(8, int(round(p.tau_n0 / (2.0 * h))))
    mono = monodromy(orb, t0, T, m)
    mu = np.linalg.eigvals(mono["M"])
    mu = mu[np.argsort(-np.abs(mu))]
    settled = bool(spread <= 1e-4 * T)
    near1 = np.abs(mu - 1.0)
    nontrivial = mu[np.argsort(near1)[2:]] if mu.size > 2 else mu[:0]
    sel = (orb.t >= mono["t0"]) & (orb.t <= mono["t0"] + T)
    diag = {"m": m, "r": mono["r"], "hs": mono["hs"], "t0": mono["t0"], "h": h,
            "period_spread": spread, "history_breaks": mono["breaks"].tolist(),
            "trivial_multipliers": int(np.sum(near1 < TRIVIAL_TOL)),
            "multiplier_one_errors": sorted(float(x) for x in near1)[:2],
            "max_nontrivial_modulus": float(np.abs(nontrivial).max()) if nontrivial.size
            else 0.0, "source": orb.source, "time_s": time.perf_counter() - t_start}
    # the orbit in the axial variables w1 = -(u - u~), w2 = u'/sqrt(n psi) (time: tau)
    w1 = np.interp(orb.t[sel] - orb.tau_n[sel], orb.t, orb.z[:, 0]) - orb.z[sel, 0]
    return AnalysisResult(NAME, settled, period=T, multipliers=mu,
                          orbit_t=orb.t[sel] - mono["t0"], orbit_w1=w1,
                          orbit_w2=orb.z[sel, 1] / math.sqrt(p.n * p.psi), diagnostics=diag,
                          reason="" if settled else
                          f"the orbit is not settled (period spread {spread:.3g})",
                          params=params, options=opts)


# -- plugin ----------------------------------------------------------------------------------------
@hookimpl
def fmu_drill_analyzers():
    return [AnalyzerInfo(NAME, "Floquet multipliers of a periodic orbit of the coupled model "
                         "(8)-(11) (state-dependent delay, sliding) from its Jacobians",
                         True, ("filippov",))]


@hookimpl
def fmu_drill_analyzer_options(name, parser):
    if name != NAME:
        return
    parser.add_argument("--preset", default="anti-resonance",
                        help="coupled preset simulated when no trajectory is given "
                        "(default anti-resonance)")
    parser.add_argument("--trajectory", default=None,
                        help="coupled trajectory .npz ('coupled simulate --out', every node)")
    parser.add_argument("--t-end", dest="t_end", type=float, default=600.0,
                        help="simulated time (dimensionless, in (10, 1e5]; default 600)")
    parser.add_argument("--m", type=int, default=None,
                        help="history mesh m in [8, 20000] (default tau_n0/(2h))")


@hookimpl
def fmu_drill_analyze(name, problem, guess, settings):
    if name != NAME:
        return None
    from fmu_drill.numerics.coupled_integrator import simulate
    from fmu_drill.numerics.coupled_trajectory import CoupledTrajectory
    from fmu_drill.physics.coupled import as_dimensionless, load_preset

    del problem  # the axial problem of the CLI does not apply to the coupled model
    path = settings.get("trajectory")
    if path:
        tr = CoupledTrajectory.load(path)
    elif isinstance(guess, CoupledTrajectory):
        tr = guess
    else:
        t_end = float(settings.get("t_end") or 600.0)
        if not 10.0 < t_end <= 1e5:
            raise ParameterError("t-end", t_end, "in (10, 1e5]")
        from fmu_drill.numerics.budget import KEEP_TIME
        from fmu_drill.numerics.coupled_integrator import default_keep_nodes

        # memory bounded for any t_end: the trailing KEEP_TIME units (every node) are kept
        tr = simulate(as_dimensionless(load_preset(settings.get("preset") or
                                                   "anti-resonance")), t_end=t_end,
                      keep=KEEP_TIME, keep_nodes=default_keep_nodes())
    return coupled_floquet(orbit_from_trajectory(tr), settings.get("m"))
