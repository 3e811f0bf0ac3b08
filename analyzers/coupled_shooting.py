"""Newton shooting for a cycle of the coupled model (8)-(11), as a point type of the
continuation core (:mod:`.arclength`); :func:`continue_shooting` follows it in omega0.

State (the same unknowns as the variational monodromy of :mod:`.coupled_floquet`): the
history of u and phi on the knots of a window [t0 - r, t0] (:class:`.coupled_mesh.Mesh`: m + 1
uniform knots plus the breaks, the events of the cycle inside the window) and the velocities
u'(t0), phi'(t0): z = (u(knots), phi(knots), u'(t0), phi'(t0)). The window is fixed in
*nominal angle*: r = RFAC tau_n0 = RFAC 2 pi/(n omega0), knots and breaks stored as
fractions of r, so that a change of omega0 stretches the mesh smoothly (tau_n(t0) < r is
checked on every run). The part of the window older than the delayed time sigma(t0) does not
act on the future; it only adds multipliers 0.

Period map P(z, T; omega0): the spline history is loaded into the core integrator as it is
(:class:`~fmu_drill.numerics.coupled_integrator.HistoryNodes`), the start is derived by
``CoupledIntegrator.restart``, the integrator runs to t0 + T with every event (stick,
lift-off included), and the image is sampled on the same knots of [t0 + T - r, t0 + T].

Anchor, symmetries and the phase: t0 is a node in the middle of a sliding stretch, where
u'(t0) = -v0 exactly (not an unknown). D depends on u - u~ only, so u -> u + c maps cycles to
cycles: u(t0) = 0 and the image's u samples are taken relative to u(t0 + T). The time shift
is fixed by an integral phase condition on phi relative to a reference cycle (the last
converged point): sum_i w_i (phi_i - phi_ref,i) phi_ref,i' = 0 (trapezoid weights).
Unknowns X = (u without u(t0), phi, phi'(t0), T, omega0): 2 nk + 2 with nk knots;
equations: P - z for u (relative, without u(t0)), phi, phi', and the phase.

Jacobian [M - I, P_T, P_omega; phase] from the monodromy M = dP/dz on the sliding section by
forward differences of the period map (one run per unknown, ~1 ms each). The corrector is the
core's Newton with damping (a step that raises the residual is halved) and a chord matrix
refreshed when it contracts by less than 4. After convergence, while the run's events in its
image window differ from the breaks (by > 1e-9 r), the state is re-sampled from the run's
image with the breaks at those events and corrected again at that omega0 (:meth:`finish`).
Multipliers: the eigenvalues of M on the consistent mesh; two are trivial (the depth
translation, exactly, and the time shift, to the mesh accuracy); the largest of the others
decides stability. Event tests: the entry into sliding reaching the edge F = lambda of the
sliding region (where this smooth piece of the branch ends) and the start of stick.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from fmu_drill.errors import ParameterError, check_int, check_range
from fmu_drill.numerics.coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    IntegrationError,
)
from fmu_drill.physics.coupled import as_dimensionless, load_preset
from fmu_drill.physics.laws import law_of

from . import arclength as core
from .arclength import Boundary, NewtonRules, PointType, Solution
from .branch import Branch, Point, crossing_kind
from .coupled_floquet import measure_period, orbit_from_trajectory
from .coupled_mesh import (
    C_PHI,
    C_PHIP,
    C_U,
    C_UP,
    EV_FROM,
    EV_T,
    EV_TO,
    Mesh,
    ShootingError,
    anchor_from,
    anchor_stretches,
    entry_depth,
    event_list,
    events,
    history,
    min_speed,
    reserve,
    sample,
    sample_at,
    sliding_mode,
)

RFAC = 1.15  # window r = RFAC tau_n0 (tau_n/tau_n0 is 0.98-1.02 on the anti-resonance branch)
FD_REL = 1e-7  # forward-difference step, relative to 1 + |z_j|
TOL = 1e-9  # Newton tolerance on max |P - z| (the map is reproducible to ~1e-12)
TRIVIAL = 2  # multipliers removed as trivial (nearest 1): depth translation and time shift
MAX_MESH = 6  # re-meshings of one point before it counts as failed

__all__ = ["TOL", "CoupledOrbit", "CoupledShooting", "Mesh", "Run", "ShootingError",
           "continue_shooting", "start_from_simulation"]


@dataclass
class Run:
    """One run of the period map: the image ``out`` (u raw, phi on the knots, u', phi' at the
    end), the mode and delay at the start, the events of [0, T] and the integrator."""

    out: np.ndarray
    T: float
    r: float
    omega0: float
    mode0: int
    tau_n0_start: float
    events: np.ndarray
    integ: CoupledIntegrator

    @property
    def min_speed(self) -> float:
        """min of omega0 + phi' over [0, T]."""
        return min_speed(self.integ, self.omega0, 0.0, self.T)

    def breaks(self) -> np.ndarray:
        """The run's events inside its image window, as fractions of the window."""
        T, r = self.T, self.r
        et = self.events[(self.events[:, EV_T] > T - r) & (self.events[:, EV_T] < T), EV_T]
        return (et - (T - r)) / r


class CoupledShooting:
    """Period map, residual and Jacobian for one coupled parameter set (omega0 free).

    base: the parameters (their omega0 is the start); m: uniform knots of the window; options:
    the integrator's (Filippov; h as the settled runs use)."""

    def __init__(self, base, m: int = 80, options: CoupledOptions | None = None,
                 rfac: float = RFAC):
        self.base = base
        self.law = law_of(base)
        self.m = check_int("m", m, 16, 2000)
        self.options = options or CoupledOptions()
        self.rfac = check_range("rfac", rfac, 1.0, 3.0)
        self.runs = 0
        self.run_time = 0.0
        self.jacobians = 0
        self._params = (math.nan, base)

    def params(self, omega0: float):
        w = float(omega0)
        if self._params[0] != w:
            self._params = (w, replace(self.base, omega0=w))
        return self._params[1]

    def window(self, omega0: float) -> float:
        return self.rfac * 2.0 * math.pi / (self.base.n * omega0)

    # -- the map -------------------------------------------------------------------------------
    def start(self, z, omega0: float, mesh: Mesh, record: int = 0) -> CoupledIntegrator:
        try:
            return CoupledIntegrator(self.params(omega0), self.options,
                                     mesh.nodes(z, self.window(omega0), omega0),
                                     record_stride=record, span=self.window(omega0))
        except ParameterError as exc:
            raise ShootingError(f"start: {exc}") from None

    def run(self, z, T: float, omega0: float, mesh: Mesh, record: int = 0,
            extra: float = 0.0) -> Run:
        """One period map run (``extra``: integrate that much further, for re-anchoring)."""
        t_start = time.perf_counter()
        r = self.window(omega0)
        integ = self.start(z, omega0, mesh, record)
        mode0, taun = integ.mode, integ.tau_n
        if self.law.kernel.held(mode0) != 0 or (
                sliding_mode(self.law) is not None and mode0 != sliding_mode(self.law)):
            raise ShootingError(f"the start is not an anchor stretch with u' = -v0 (mode "
                                f"{self.law.mode_names[mode0]})")
        if not 0.0 < taun < r:
            raise ShootingError(f"tau_n(t0) = {taun:.6g} outside the window r = {r:.6g}")
        if not T > 0.5 * r:
            raise ShootingError(f"period T = {T:.6g} below half the window")
        reserve(integ, int(2.0 * (T + extra) / integ.h) + 256)  # the image window kept
        try:
            integ.advance(T + extra)
        except IntegrationError as exc:
            raise ShootingError(str(exc)) from None
        if not integ.bounded:
            raise ShootingError("unbounded run")
        out = self.image(integ, T, r, mesh)
        self.runs += 1
        self.run_time += time.perf_counter() - t_start
        return Run(out, T, r, omega0, mode0, taun, events(integ), integ)

    @staticmethod
    def image(integ, T: float, r: float, mesh: Mesh) -> np.ndarray:
        """(u, phi) on the knots of [T - r, T], u'(T), phi'(T) from the integrator's history."""
        s = T - r + r * mesh.knots
        s[-1] = T
        HT, HY = history(integ)
        if HT[0] > s[0] + 1e-12 or HT[-1] < T - 1e-12:
            raise ShootingError("the history does not hold the image window")
        cols = [sample(integ, s, C_U), sample(integ, s, C_PHI)]
        if abs(HT[-1] - T) < 1e-12:
            end = HY[-1]
            cols[0][-1], cols[1][-1] = end[C_U], end[C_PHI]
            vel = [end[C_UP], end[C_PHIP]]
        else:
            vel = [float(sample(integ, np.array([T]), c)[0]) for c in (C_UP, C_PHIP)]
        return np.concatenate([cols[0], cols[1], vel])

    # -- residual --------------------------------------------------------------------------------
    # z = (u(knots), phi(knots), u'(t0) = -v0 (sliding: fixed), phi'(t0)); the unknowns X drop
    # u(t0) = 0 and u'(t0) and add T; the rows drop u(t0 + T) (the reference) and u'(t0 + T)
    @staticmethod
    def to_X(z, T, nk):
        return np.concatenate([z[:nk - 1], z[nk:2 * nk], z[2 * nk + 1:], [T]])

    def from_X(self, X, nk):
        z = np.concatenate([X[:nk - 1], [0.0], X[nk - 1:2 * nk - 1], [-self.base.v0],
                            X[2 * nk - 1:2 * nk]])
        return z, float(X[2 * nk])

    @staticmethod
    def phase_row(ref_z, ref_dphi, mesh: Mesh) -> np.ndarray:
        """Coefficients c of the phase condition c . (phi - phi_ref) = 0 (time-shift units)."""
        c = mesh.weights * ref_dphi
        return c / float(c @ ref_dphi)

    @staticmethod
    def residual_of(run: Run, z, mesh: Mesh, c, ref_phi) -> np.ndarray:
        nk = mesh.nk
        o = run.out
        fu = (o[:nk] - o[nk - 1]) - z[:nk]
        fphi = o[nk:2 * nk] - z[nk:2 * nk]
        fv = o[2 * nk + 1] - z[2 * nk + 1]
        g = c @ (z[nk:2 * nk] - ref_phi)
        return np.concatenate([fu[:-1], fphi, [fv, g]])

    def monodromy_fd(self, z, T, omega0, mesh: Mesh, base: Run) -> tuple[np.ndarray, ...]:
        """d(image)/d(state) on the sliding section (u, phi on the knots, phi'; raw u),
        d(image)/dT and d(image)/d omega0, by forward differences of the period map."""
        nk = mesh.nk
        idx = np.r_[0:2 * nk, 2 * nk + 1]  # u, phi on the knots, phi'(t0)
        img = base.out[idx]
        M = np.zeros((idx.size, idx.size))
        for col, j in enumerate(idx):
            d = FD_REL * (1.0 + abs(z[j]))
            zz = z.copy()
            zz[j] += d
            M[:, col] = (self.run(zz, T, omega0, mesh).out[idx] - img) / d
        dT = FD_REL * T
        PT = (self.run(z, T + dT, omega0, mesh).out[idx] - img) / dT
        dw = FD_REL * omega0
        Pw = (self.run(z, T, omega0 + dw, mesh).out[idx] - img) / dw
        return M, PT, Pw

    def jacobian(self, z, T, omega0, mesh: Mesh, base: Run, c) -> dict:
        """Newton matrix J of X without omega0 (2nk+1 square), its omega0 column Jw, the
        monodromy M."""
        nk = mesh.nk
        M, PT, Pw = self.monodromy_fd(z, T, omega0, mesh, base)
        n = M.shape[0]  # 2 nk + 1: u (nk), phi (nk), phi'

        def rows(A):  # image -> residual rows (u relative to its last sample, which goes)
            return np.vstack([A[:nk - 1] - A[nk - 1], A[nk:]])

        G = rows(M) - np.delete(np.eye(n), nk - 1, axis=0)
        G = np.delete(G, nk - 1, axis=1)
        J = np.zeros((n, n))
        J[:n - 1, :n - 1] = G
        J[:n - 1, -1] = rows(PT[:, None])[:, 0]
        J[-1, nk - 1:2 * nk - 1] = c
        Jw = np.zeros(n)
        Jw[:n - 1] = rows(Pw[:, None])[:, 0]
        self.jacobians += 1
        return {"J": J, "Jw": Jw, "M": M}

    # -- single points (the start, checks) ----------------------------------------------------
    def anchor(self, z, T, omega0, mesh: Mesh):
        """Re-sample the cycle through (z, T) from its own run: t0 in the middle of the
        sliding stretch nearest to T in the second period. Returns (z, mesh, dphi)."""
        r = self.window(omega0)
        run = self.run(z, T, omega0, mesh, extra=1.5 * T)
        return anchor_from(run.integ, r, self.m, lo=max(r, 0.5 * T), hi=2.5 * T)

    def newton(self, z, T, omega0, mesh: Mesh, ref: tuple, tol: float = TOL,
               max_iter: int = 10) -> dict:
        """Newton at fixed omega0 on one mesh (full Newton, damped); ``ref`` = (phi_ref, c)
        of the phase condition. Returns z, T, omega0, run, residual, residuals, iterations."""
        pt = CoupledOrbit(self)
        X = np.append(self.to_X(z, T, mesh.nk), float(omega0))
        e = np.zeros(X.size)
        e[-1] = 1.0
        rules = replace(pt.natural, max_iter=max_iter)
        X, run, hist, it = core.newton(pt, X, (mesh, ref[1], ref[0]), e, X.copy(), tol=tol,
                                       rules=rules)
        z, T = self.from_X(X[:-1], mesh.nk)
        return {"z": z, "T": T, "omega0": float(X[-1]), "run": run, "residual": hist[-1],
                "residuals": hist, "iterations": it}

    def solve(self, z, T, omega0, mesh: Mesh, tol: float = TOL, dphi=None) -> Solution:
        """The cycle at fixed omega0 from (z, T) on ``mesh`` (``dphi``: phi' on its knots,
        the phase reference; None: re-anchored at mid-sliding first), made consistent with
        its own events, with its Jacobian, multipliers and Point."""
        if dphi is None:
            z, mesh, dphi = self.anchor(z, T, omega0, mesh)
        pt = CoupledOrbit(self)
        frame = (mesh, self.phase_row(z, dphi, mesh), z[mesh.nk:2 * mesh.nk].copy())
        X = np.append(self.to_X(z, T, mesh.nk), float(omega0))
        e = np.zeros(X.size)
        e[-1] = 1.0
        return core.start(pt, X, frame, e, tol, pt.natural, "start").sol


class CoupledOrbit(PointType):
    """Point type: the coupled cycle by Newton shooting on the period map, omega0 free."""

    newton = NewtonRules(max_iter=8, contraction=0.25, max_refresh=None, damping=5)
    natural = NewtonRules(max_iter=10, contraction=0.25, max_refresh=None, damping=5)
    parameter = "omega0"
    orbit = "coupled cycle"

    def __init__(self, sh: CoupledShooting, tol: float = TOL):
        self.sh, self.tol = sh, tol
        self.base = {k: v for k, v in sh.base.to_dict().items() if k != "omega0"}
        self.method = (f"Newton shooting on the period map (m = {sh.m}, window "
                       f"{sh.rfac:g} tau_n0, h = {sh.options.h or 'default'}), integral phase "
                       "condition, finite-difference monodromy")

    def nk(self, X) -> int:
        return (X.size - 2) // 2

    def weights(self, X) -> np.ndarray:
        nk = self.nk(X)
        return np.concatenate([np.full(2 * nk - 1, 1.0 / nk), [1.0, 1.0, 1.0]])

    def split(self, X):
        z, T = self.sh.from_X(X[:-1], self.nk(X))
        return z, T, float(X[-1])

    def residual(self, X, frame, ctx, fast: bool):
        mesh, c, ref_phi = frame
        z, T, w = self.split(X)
        if not (math.isfinite(w) and w > 0):
            raise ShootingError(f"omega0 left (0, inf): {w:g}")
        run = self.sh.run(z, T, w, mesh)
        return self.sh.residual_of(run, z, mesh, c, ref_phi), run

    def _jac(self, X, frame, run) -> dict:
        mesh, c, _ = frame
        z, T, w = self.split(X)
        return self.sh.jacobian(z, T, w, mesh, run, c)

    def jacobian(self, X, frame, ctx) -> np.ndarray:
        jac = self._jac(X, frame, ctx)
        return np.hstack([jac["J"], jac["Jw"][:, None]])

    def finish(self, X, frame, run, info: dict) -> Solution:
        """The mesh made consistent with the run's events (re-sampled and corrected at this
        omega0 until it is), then the Jacobian, multipliers and the Point."""
        residuals = list(info["residuals"])
        for _ in range(MAX_MESH + 1):
            mesh = frame[0]
            if Mesh(self.sh.m, run.breaks()).same_as(mesh):
                break
            _, T, w = self.split(X)
            z2, mesh2, dphi = sample_at(run.integ, T, run.r, self.sh.m)
            frame = (mesh2, self.sh.phase_row(z2, dphi, mesh2), z2[mesh2.nk:2 * mesh2.nk].copy())
            X = np.append(self.sh.to_X(z2, T, mesh2.nk), w)
            e = np.zeros(X.size)
            e[-1] = 1.0
            X, run, hist, _ = core.newton(self, X, frame, e, X.copy(), tol=self.tol,
                                          rules=self.natural)
            residuals += hist
        else:
            raise ShootingError("the mesh breaks did not settle")
        jac = self._jac(X, frame, run)
        mu = np.linalg.eigvals(jac["M"])
        mu = mu[np.argsort(-np.abs(mu))]
        near = np.argsort(np.abs(mu - 1.0))
        triv, rest = mu[near[:TRIVIAL]], mu[np.sort(near[TRIVIAL:])]
        mx = rest[np.argmax(np.abs(rest))] if rest.size else 0j
        z, T, w = self.split(X)
        mesh = frame[0]
        point = Point(
            self.orbit, "omega0", w, {**self.base, "omega0": w}, T, bool(abs(mx) < 1.0),
            float(abs(mx)), crossing_kind(complex(mx)),
            [[float(q.real), float(q.imag)] for q in rest[:6]],
            sorted(float(abs(q - 1.0)) for q in triv), self.method, info["how"],
            residual=float(residuals[-1]), iterations=int(info["iterations"]),
            step=float(info["step"]),
            measures={"min_bit_speed": float(run.min_speed),
                      "entry_F": entry_depth(run.events, run.T, self.sh.law),
                      "stick_fraction": stuck_time(run.events, T, self.sh.law) / T,
                      "events": [f"{a}->{b}" for _, a, b in event_list(run.events, 0.0, T,
                                                                       self.sh.law)],
                      "residuals": [float(r) for r in residuals], "nk": int(mesh.nk),
                      "mesh_breaks": [float(b) for b in mesh.breaks]})
        nxt = (mesh, frame[1], z[mesh.nk:2 * mesh.nk].copy())  # this cycle: the next phase ref
        return Solution(X, nxt, np.hstack([jac["J"], jac["Jw"][:, None]]), point, rest,
                        keep=triv, run=run)

    # -- event tests -----------------------------------------------------------------------------
    def boundaries(self, sol: Solution) -> list:
        law = self.sh.law
        out = [Boundary("starts to stick", _stick_test(sol, law), self.sh.base.omega0,
                        "the cycle starts to stick or leave the bottom (min bit speed 0)")]
        if sliding_mode(law) is not None:
            lam = self.sh.base.lambda_
            out.insert(0, Boundary("sliding entry", lam - sol.point.measures["entry_F"], lam,
                                   "the entry into sliding reaches the edge F = lambda of the "
                                   "sliding region (beyond it the lunge ends in a bounce "
                                   "into V- and this smooth piece of the branch ends)"))
        return out

    def signature(self, sol: Solution):
        return tuple(sol.point.measures["events"])


def stuck_time(ev: np.ndarray, T: float, law) -> float:
    """Time of (0, T] spent in the law's stuck modes, from a run's events (the run starts
    turning: the anchor is a slip stretch)."""
    sel = ev[(ev[:, EV_T] > 0) & (ev[:, EV_T] <= T)]
    stuck_modes = tuple(law.stuck_modes)
    stuck, t_in = 0.0, None
    for e in sel:
        if int(e[EV_TO]) in stuck_modes and t_in is None:
            t_in = e[EV_T]
        elif int(e[EV_TO]) not in stuck_modes and t_in is not None:
            stuck += e[EV_T] - t_in
            t_in = None
    if t_in is not None:
        stuck += T - t_in
    return float(stuck)


def _stick_test(sol: Solution, law) -> float:
    """Min bit speed of a cycle that does not stick; minus its stuck time over the period if
    it sticks or leaves the bottom (so that the start of stick is a sign change). Not
    exercised on the anti-resonance branch (it never sticks)."""
    run, T = sol.run, sol.point.period
    ev = run.events
    sel = ev[(ev[:, EV_T] > 0) & (ev[:, EV_T] <= T)]
    odd = tuple(law.stuck_modes) + tuple(law.off_bottom_modes)
    if not any(int(e[EV_TO]) in odd or int(e[EV_FROM]) in odd for e in sel):
        return float(run.min_speed)
    return -max(stuck_time(ev, T, law), 1e-12) / T


def start_from_simulation(sh: CoupledShooting, omega0: float, t_settle: float = 200.0,
                          history=None):
    """(z, T, mesh, dphi) in the middle of a sliding stretch of a settled simulation (the
    Newton start)."""
    p = sh.params(omega0)
    integ = CoupledIntegrator(p, sh.options, history, record_stride=1,
                              span=3.0 * p.tau_n0 + 1.0)
    reserve(integ, int(2.0 * t_settle / integ.h) + 256)  # the stretches found in the history
    integ.advance(t_settle)
    if sliding_mode(sh.law) is not None:
        T, _ = measure_period(orbit_from_trajectory(integ.trajectory()), 8)
    else:  # the recurrence of the anchor stretches' starts
        starts = np.array([a for a, _ in anchor_stretches(integ)])
        T = float(np.diff(starts)[-1]) if starts.size >= 2 else math.nan
    if not math.isfinite(T):
        raise ShootingError(f"no cycle through an anchor stretch (u' = -v0) at omega0 = "
                            f"{omega0:g} after {t_settle:g}")
    r = sh.window(omega0)
    z, mesh, dphi = anchor_from(integ, r, sh.m, lo=t_settle - 2.5 * T, hi=t_settle)
    return z, T, mesh, dphi


def continue_shooting(preset: str = "anti-resonance", omega_min: float = 1.0,
                      omega_max: float = 2.0, m: int = 90, ds: float = 0.02,
                      ds_max: float = 0.08, ds_min: float = 5e-4, dw_max: float = 0.025,
                      max_points: int = 200, tol: float = TOL, h: float | None = None,
                      direction: int = 0, t_settle: float = 300.0, progress: bool = False,
                      budget_s: float | None = None, history=None) -> Branch:
    """Follow the preset's cycle by Newton shooting and pseudo-arclength continuation from
    its omega0 up to ``omega_max`` and down to ``omega_min`` (``direction`` 0: both, +1, -1).
    The preset names its bit-rock law (any law of the registry); the start is a simulation
    of ``t_settle`` from ``history`` (None: the law's default, a small perturbation of
    steady rotation; :func:`~fmu_drill.physics.laws.base.rest_history`: the bit at rest).

    The core's steps: predictor along the tangent (W-norm step, at most ``dw_max`` in
    omega0), chord-Newton corrector, mesh made consistent, fresh Jacobian (multipliers, next
    tangent); x1.4 after <= 5 corrector steps, x0.7 after >= 8, /2 on failure (the leg ends
    below ``ds_min``, at the sliding edge located when it is near). A multiplier leaving the
    unit circle, and the start of stick, are located by the secant iteration."""
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    base = as_dimensionless(load_preset(preset))
    if not omega_min <= base.omega0 <= omega_max:
        raise ParameterError("omega range", f"[{omega_min:g}, {omega_max:g}]",
                             f"a range containing the preset's omega0 = {base.omega0:g}")
    sh = CoupledShooting(base, m=m, options=CoupledOptions(h=h))
    z, T, mesh, dphi = start_from_simulation(sh, base.omega0, t_settle, history)
    pt = CoupledOrbit(sh, tol)
    frame = (mesh, sh.phase_row(z, dphi, mesh), z[mesh.nk:2 * mesh.nk].copy())
    X = np.append(sh.to_X(z, T, mesh.nk), base.omega0)
    e = np.zeros(X.size)
    e[-1] = 1.0
    first = core.start(pt, X, frame, e, tol, pt.natural, "start: settled simulation")
    rules = core.StepRules(ds=ds, ds_min=ds_min, ds_max=ds_max, dp_max=dw_max, grow=1.4,
                           grow_at=5, shrink=0.7, shrink_at=8, max_points=max_points)
    settings = {"m": m, "ds": ds, "ds_max": ds_max, "ds_min": ds_min, "dw_max": dw_max,
                "tol": tol, "h": sh.options.h if sh.options.h else None, "rfac": sh.rfac,
                "t_settle": t_settle, "fd_rel": FD_REL, "preset": preset}
    remaining = None if budget_s is None else budget_s - (time.perf_counter() - t_wall)
    br = core.continue_curve(pt, first, rules, tol, (omega_min, omega_max),
                             (1, -1) if direction == 0 else (int(direction),),
                             budget_s=remaining, progress=progress, settings=settings)
    br.timings = {"wall_s": time.perf_counter() - t_wall, "cpu_s": time.process_time() - t_cpu,
                  "runs": sh.runs, "jacobians": sh.jacobians, "run_s": sh.run_time}
    return br


def coupled_summary(br: Branch, omega_ref: float) -> dict:
    """The numbers of a coupled branch: the loss of stability nearest ``omega_ref`` (kind,
    multipliers, bracket), the start of stick, the sliding edge, the ends."""
    loss = [q for q in br.stability_changes() if q.location.get("stability") == "loses"]
    q = min(loss, key=lambda q: abs(q.value - omega_ref)) if loss else None
    stick = br.labelled("starts to stick")
    edge = br.labelled("sliding entry")
    return {
        "loses_stability": q.value if q else None,
        "stability_loss": {"omega0": q.value, "kind": q.location["text"], "label": q.label,
                           "period": q.period, "max_multiplier": q.max_multiplier,
                           "multipliers": q.multipliers[:2], "residual": q.residual,
                           "bracket": q.location.get("bracket"),
                           "iterations": q.location.get("iterations")} if q else {},
        "starts_to_stick": stick[0].value if stick else None,
        "lower_end": edge[0].location.get("estimate") if edge else None,
        "lower_end_entry_F": edge[0].measures["entry_F"] if edge else None,
        "end_reason": br.end_reason, "n_points": len(br.points),
        "n_unstable": int(sum(not p.stable for p in br.points)),
        "max_residual": max([p.residual for p in br.points] + [p.residual for p in br.special]),
        "max_multiplier_range": [min(p.max_multiplier for p in br.points),
                                 max(p.max_multiplier for p in br.points)],
        "min_bit_speed_min": min(p.measures["min_bit_speed"] for p in br.points)}
