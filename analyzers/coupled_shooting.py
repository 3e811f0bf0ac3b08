"""Newton shooting for a cycle of the coupled model (8)-(11), and its pseudo-arclength
continuation in omega0 (issue 10, item 2).

State (the same unknowns as the variational monodromy of :mod:`.coupled_floquet`): the
history of u and phi on the knots of a window [t0 - r, t0] (m + 1 uniform knots plus the
breaks: the events of the cycle inside the window, where u and phi have kinks; between breaks
each piece is a not-a-knot cubic spline through its knots, :func:`.coupled_floquet.history_knots`)
and the velocities u'(t0), phi'(t0): z = (u(knots), phi(knots), u'(t0), phi'(t0)). The
window is fixed in *nominal angle*: r = RFAC tau_n0 = RFAC 2 pi/(n omega0), and the knots and
breaks are stored as fractions of r, so that a change of omega0 stretches the mesh smoothly
(the delay (10) is 2 pi/n of bit rotation; r covers it with a margin: tau_n(t0) < r is
checked on every run). The part of the window older than the delayed time sigma(t0) does not
act on the future; it only adds multipliers 0.

Period map P(z, T; omega0): the spline history is loaded into the core integrator as it is
(:class:`~fmu_drill.numerics.coupled_integrator.HistoryNodes`: the cubic Hermite nodes of the
spline on its knots reproduce it exactly, the breaks and t0 are queued as breaking points of
the delay), the start is derived by ``CoupledIntegrator.restart`` (the one "start from this
history", also used by :func:`.coupled_floquet.monodromy_finite_difference`), the integrator
runs to t0 + T with every event (stick, lift-off included), and the image is sampled on the
same knots of [t0 + T - r, t0 + T]: u, phi, u'(t0 + T), phi'(t0 + T).

Anchor, symmetries and the phase: t0 is a node in the middle of a sliding stretch, where
u'(t0) = -v0 exactly (not an unknown; the start mode is then sliding by the state itself).
A start at the peak of an axial lunge (V+) was tried first: u'(t0 + T) there depends
quadratically on the lunge's timing and Newton diverged from starts with residual 4e-2.
D depends on u - u~ only, so u -> u + c maps cycles to cycles and u is not periodic (the
rate of penetration of the cycle differs from V0: u gains about 0.8 per period at the
preset): the state is reduced by u(t0) = 0 and the image's u samples are taken relative to
u(t0 + T). The time shift is fixed by an integral phase condition on phi relative to a
reference cycle (the last converged point): sum_i w_i (phi_i - phi_ref,i) phi_ref,i' = 0
(trapezoid weights). Unknowns X = (u without u(t0), phi, phi'(t0), T): 2 nk + 1 with nk
knots; equations: P - z for u (relative, without u(t0)), phi, phi', and the phase.

Newton: the Jacobian [M - I, P_T; phase] from the monodromy M = dP/dz on the sliding
section (u, phi on the knots, phi'), by forward differences of the period map (one map run
per unknown, ~1 ms each), P_T and the omega0 column likewise; a step that raises the
residual is halved. Quadratic convergence to the map's reproducibility (~1e-12). The
variational monodromy of :mod:`.coupled_floquet` is the check of the multipliers (on a
settled orbit with a slipping start); started inside sliding it disagrees (measured,
docs/continuation.md), so it is not used as the Newton matrix. Breaks: after convergence
on a mesh, while the run's events in its image window differ from the breaks (by > 1e-9
r), the state is re-sampled from the run's image with the breaks at those events and
Newton repeated (:meth:`CoupledShooting.solve`).

Floquet multipliers: the eigenvalues of M on the consistent mesh (2 nk + 1 of them; two are
trivial: 1 from the depth translation, exactly, and 1 from the time shift, to the mesh
accuracy); the largest of the others decides stability.

Continuation (:func:`continue_shooting`): pseudo-arclength in Y = (X, omega0), tangent
predictor (null vector of [F_X F_omega], oriented along the previous one), Newton corrector
on F = 0 plus <t, Y - Y_pred>_W = 0 (W weights the samples by 1/nk: the norm of the
functions), step control (halve on failure, x1.4 after an easy corrector), and at every point
the multipliers. Located along the branch by a secant (Illinois) iteration on the arclength,
each iterate a corrected point: the loss of stability (largest non-trivial |mu| = 1; the kind
from the crossing multiplier: a complex pair is a Neimark-Sacker (torus) bifurcation, a real
one at +1 a fold, at -1 a period doubling) and the start of stick (minimum bit speed
omega0 + phi' = 0), if they occur; the ends of the branch are reported with their reason.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from fmu_drill.errors import NumericalError, ParameterError, check_int, check_range
from fmu_drill.numerics import coupled_kernel as K
from fmu_drill.numerics.coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    HistoryNodes,
    IntegrationError,
)
from fmu_drill.physics.coupled import (
    MODE_NAMES,
    OFF_BOTTOM_MODES,
    SLIDE,
    STUCK_MODES,
    DimParams,
    as_dimensionless,
    load_preset,
)

from .continuation import jsonable
from .coupled_floquet import _sample, history_knots, orbit_from_trajectory

RFAC = 1.15  # window r = RFAC tau_n0 (tau_n/tau_n0 is 0.98-1.02 on the anti-resonance branch)
FD_REL = 1e-7  # forward-difference step, relative to 1 + |z_j|
TOL = 1e-9  # Newton tolerance on max |P - z| (the map is reproducible to ~1e-12)
BREAK_TOL = 1e-9  # a mesh is consistent when its breaks match the run's events to this * r
TRIVIAL = 2  # multipliers removed as trivial (nearest 1): depth translation and time shift


class ShootingError(NumericalError):
    """A shooting run or a Newton iteration failed (the reason says how)."""


# -- the mesh ----------------------------------------------------------------------------------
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

    def nodes(self, z: np.ndarray, r: float) -> HistoryNodes:
        """The integrator's history for state z on the window of length r."""
        nk = self.nk
        u, phi = z[:nk], z[nk:2 * nk]
        s = r * (self.knots - 1.0)
        s[-1] = 0.0
        ur, ul = self.SR @ u / r, self.SL @ u / r
        pr, pl = self.SR @ phi / r, self.SL @ phi / r
        y = np.column_stack([u, ur, phi, pr])
        y[-1, 1], y[-1, 3] = z[2 * nk], z[2 * nk + 1]
        r2 = r * r
        fm = np.column_stack([ul, self.A2L @ u / r2, pl, self.A2L @ phi / r2])
        fp = np.column_stack([ur, self.A2R @ u / r2, pr, self.A2R @ phi / r2])
        return HistoryNodes(s, y, fm, fp, tuple(r * (b - 1.0) for b in self.breaks))

    def evaluate(self, z: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, phi) of state z at fractions xi of the window (to move a state to a new mesh)."""
        from .coupled_floquet import _basis_at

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


# -- one run of the period map -------------------------------------------------------------------
@dataclass
class Run:
    """One run of the period map: the image ``out`` (u raw, phi on the knots, u', phi' at the
    end), the depth D and mode at the start, the events of [0, T] and the integrator."""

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
        return _min_speed(self.integ, self.omega0, 0.0, self.T)


def _events(integ) -> np.ndarray:
    ev = integ._ev_chunks + [integ.EV[: integ.S[K.S_NEV]]]
    return np.concatenate(ev, axis=0)


def _min_speed(integ, omega0: float, t_from: float, t_to: float) -> float:
    """min of omega0 + phi' over [t_from, t_to] from the nodes (refined by the parabola through
    the smallest node and its neighbours)."""
    n = int(integ.S[K.S_N])
    T = integ.HT[:n]
    sel = np.flatnonzero((T >= t_from - 1e-12) & (T <= t_to + 1e-12))
    v = integ.HY[sel, K.C_PHIP]
    k = int(np.argmin(v))
    best = float(v[k])
    if 0 < k < sel.size - 1:
        t3 = T[sel[k - 1:k + 2]]
        v3 = v[k - 1:k + 2]
        c = np.polyfit(t3 - t3[1], v3, 2)
        if c[0] > 0:
            best = min(best, float(c[2] - c[1] ** 2 / (4 * c[0])))
    return omega0 + best


class CoupledShooting:
    """Period map, residual, Jacobian and Newton for one coupled parameter set (omega0 free).

    base: the parameters (their omega0 is the start); m: uniform knots of the window; options:
    the integrator's (Filippov; h as the settled runs use)."""

    def __init__(self, base: DimParams, m: int = 80, options: CoupledOptions | None = None,
                 rfac: float = RFAC):
        self.base = base
        self.m = check_int("m", m, 16, 2000)
        self.options = options or CoupledOptions()
        self.rfac = check_range("rfac", rfac, 1.0, 3.0)
        self.runs = 0
        self.run_time = 0.0
        self.jacobians = 0
        self._params = (math.nan, base)

    def params(self, omega0: float) -> DimParams:
        w = float(omega0)
        if self._params[0] != w:
            self._params = (w, replace(self.base, omega0=w))
        return self._params[1]

    def window(self, omega0: float) -> float:
        return self.rfac * 2.0 * math.pi / (self.base.n * omega0)

    # -- the map -------------------------------------------------------------------------------
    def start(self, z, omega0: float, mesh: Mesh, record: int = 0) -> CoupledIntegrator:
        p = self.params(omega0)
        r = self.window(omega0)
        try:
            integ = CoupledIntegrator(p, self.options, mesh.nodes(z, r), record_stride=record,
                                      span=r)
        except ParameterError as exc:
            raise ShootingError(f"start: {exc}") from None
        return integ

    def run(self, z, T: float, omega0: float, mesh: Mesh, record: int = 0,
            extra: float = 0.0) -> Run:
        """One period map run (``extra``: integrate that much further, for re-anchoring)."""
        t_start = time.perf_counter()
        r = self.window(omega0)
        integ = self.start(z, omega0, mesh, record)
        mode0 = integ.mode
        taun = integ.tau_n
        if mode0 != SLIDE:
            raise ShootingError(f"the start is not sliding (mode {MODE_NAMES[mode0]})")
        if not 0.0 < taun < r:
            raise ShootingError(f"tau_n(t0) = {taun:.6g} outside the window r = {r:.6g}")
        if not T > 0.5 * r:
            raise ShootingError(f"period T = {T:.6g} below half the window")
        try:
            integ.advance(T + extra)
        except IntegrationError as exc:
            raise ShootingError(str(exc)) from None
        if not integ.bounded:
            raise ShootingError("unbounded run")
        out = self.image(integ, T, r, mesh)
        ev = _events(integ)
        self.runs += 1
        self.run_time += time.perf_counter() - t_start
        return Run(out, T, r, omega0, mode0, taun, ev, integ)

    @staticmethod
    def image(integ, T: float, r: float, mesh: Mesh) -> np.ndarray:
        """(u, phi) on the knots of [T - r, T], u'(T), phi'(T) from the integrator's history."""
        s = T - r + r * mesh.knots
        s[-1] = T
        n = int(integ.S[K.S_N])
        if integ.HT[0] > s[0] + 1e-12 or integ.HT[n - 1] < T - 1e-12:
            raise ShootingError("the history does not hold the image window")
        cols = []
        for c in (K.C_U, K.C_PHI):
            v = _sample(integ, s, c)
            cols.append(v)
        if abs(integ.HT[n - 1] - T) < 1e-12:
            end = integ.HY[n - 1]
            cols[0][-1], cols[1][-1] = end[K.C_U], end[K.C_PHI]
            vel = [end[K.C_UP], end[K.C_PHIP]]
        else:
            vel = [float(_sample(integ, np.array([T]), c)[0]) for c in (K.C_UP, K.C_PHIP)]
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
        return z, float(X[-1])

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

    @staticmethod
    def _state_columns(nk):
        """Indices in z of the state of the sliding section: u, phi on the knots, phi'(t0)."""
        return np.r_[0:2 * nk, 2 * nk + 1]

    def monodromy_fd(self, z, T, omega0, mesh: Mesh, base: Run) -> tuple[np.ndarray, ...]:
        """d(image)/d(state) on the sliding section (u, phi on the knots, phi'; raw u),
        d(image)/dT and d(image)/d omega0, by forward differences of the period map."""
        nk = mesh.nk
        idx = self._state_columns(nk)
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
        """Newton matrix J of X (2nk+1 square), its omega0 column Jw, the monodromy M."""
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
        return {"J": J, "Jw": Jw, "M": M}

    # -- Newton --------------------------------------------------------------------------------
    def newton(self, z, T, omega0, mesh: Mesh, ref: tuple, tol: float = TOL,
               max_iter: int = 10, arclength: tuple | None = None, chord=None) -> dict:
        """Newton on (X[, omega0]); ``ref`` = (phi_ref, c) of the phase condition;
        ``arclength`` = (Y_pred, t, W): adds omega0 as unknown and <t, Y - Y_pred>_W = 0.
        ``chord``: a Jacobian (dict of :meth:`jacobian`, same size) used as long as it
        contracts the residual by 4 at least (one run per iteration), then a fresh one;
        None: full Newton (a fresh Jacobian at every iteration).
        A step that raises the residual is halved (up to 4 times). Returns the converged
        state with the residual history; raises ShootingError."""
        nk = mesh.nk
        ref_phi, c = ref
        Y = np.append(self.to_X(z, T, nk), float(omega0))

        def evaluate(Y):
            z, T = self.from_X(Y[:-1], nk)
            run = self.run(z, T, float(Y[-1]), mesh)
            F = self.residual_of(run, z, mesh, c, ref_phi)
            if arclength is not None:
                Yp, t, W = arclength
                F = np.append(F, float((W * t) @ (Y - Yp)))
            return z, T, run, F

        z, T, run, F = evaluate(Y)
        hist = [float(np.max(np.abs(F)))]
        for it in range(max_iter + 1):
            res = hist[-1]
            if res < tol:
                return {"z": z, "T": T, "omega0": float(Y[-1]), "run": run, "residual": res,
                        "residuals": hist, "iterations": it}
            if it == max_iter or not math.isfinite(res):
                break
            if chord is not None and chord["J"].shape[0] == F.size - (arclength is not None) \
                    and (len(hist) < 2 or hist[-1] < 0.25 * hist[-2]):
                jac = chord
            else:
                jac = self.jacobian(z, T, float(Y[-1]), mesh, run, c)
                self.jacobians += 1
                if chord is not None:  # chord mode: keep the fresh one
                    chord = jac
            if arclength is None:
                dY = np.append(np.linalg.solve(jac["J"], -F), 0.0)
            else:
                A = np.zeros((F.size, F.size))
                A[:-1, :-1] = jac["J"]
                A[:-1, -1] = jac["Jw"]
                A[-1] = arclength[2] * arclength[1]
                dY = np.linalg.solve(A, -F)
            lam = 1.0
            for _ in range(5):
                try:
                    trial = evaluate(Y + lam * dY)
                    if float(np.max(np.abs(trial[3]))) < res or lam < 0.1:
                        break
                except ShootingError:
                    pass
                trial = None
                lam *= 0.5
            if trial is None:
                break
            Y = Y + lam * dY
            z, T, run, F = trial
            hist.append(float(np.max(np.abs(F))))
        raise ShootingError("Newton did not converge (residuals "
                            + ", ".join(f"{r:.1e}" for r in hist) + ")")

    # -- anchoring and meshes ----------------------------------------------------------------------
    def anchor(self, z, T, omega0, mesh: Mesh):
        """Re-sample the cycle through (z, T) from its own run: t0 in the middle of the
        sliding stretch nearest to T in the second period, breaks at the run's events of the
        new window. Returns (z, mesh, dphi) on the new mesh (dphi: phi' at its knots)."""
        r = self.window(omega0)
        run = self.run(z, T, omega0, mesh, extra=1.5 * T)
        return anchor_from(run.integ, r, self.m, lo=max(r, 0.5 * T), hi=2.5 * T)

    def solve(self, z, T, omega0, mesh: Mesh, tol: float = TOL, max_mesh: int = 6,
              max_iter: int = 10, dphi=None, arclength=None) -> dict:
        """Newton (at fixed omega0, or with ``arclength``), then the mesh made consistent with
        the converged cycle: while the run's events in its image window differ from the
        breaks (by > BREAK_TOL r), the state is re-sampled from the run's image (same anchor,
        breaks at those events) and Newton repeated at that omega0. ``dphi`` (phi' on the
        knots) gives the phase condition's reference (None: re-anchor first at mid-sliding).
        Then the final Jacobian, multipliers and tangent."""
        if dphi is None:
            z, mesh, dphi = self.anchor(z, T, omega0, mesh)
        meshes = 0
        while True:
            c = self.phase_row(z, dphi, mesh)
            out = self.newton(z, T, omega0, mesh, (z[mesh.nk:2 * mesh.nk].copy(), c), tol,
                              max_iter, arclength)
            z, T, omega0, run = out["z"], out["T"], out["omega0"], out["run"]
            arclength = None  # a re-meshed point is corrected at its omega0
            r = run.r
            et = run.events[(run.events[:, 0] > T - r) & (run.events[:, 0] < T), 0]
            new = Mesh(self.m, (et - (T - r)) / r)
            if new.same_as(mesh):
                break
            meshes += 1
            if meshes > max_mesh:
                raise ShootingError("the mesh breaks did not settle")
            z, mesh, dphi = sample_at(run.integ, T, r, self.m)
        out["remeshed"] = meshes
        return self.finish(out, mesh, c)

    def finish(self, out: dict, mesh: Mesh, c) -> dict:
        """Jacobian, multipliers and tangent at a converged point."""
        z, T, w, run = out["z"], out["T"], out["omega0"], out["run"]
        jac = self.jacobian(z, T, w, mesh, run, c)
        mu = np.linalg.eigvals(jac["M"])
        mu = mu[np.argsort(-np.abs(mu))]
        near = np.argsort(np.abs(mu - 1.0))
        triv = mu[near[:TRIVIAL]]
        rest = mu[np.sort(near[TRIVIAL:])]
        A = np.hstack([jac["J"], jac["Jw"][:, None]])
        _, sv, Vt = np.linalg.svd(A)
        t = Vt[-1]
        out.update(mesh=mesh, phase=c, jac=jac, multipliers=mu, trivial=triv, nontrivial=rest,
                   tangent=t, sigma_min=float(sv[-1] / sv[0]),
                   events=_event_list(run.events, 0.0, T))
        return out


def _event_list(ev: np.ndarray, t_from: float, t_to: float) -> list:
    sel = (ev[:, 0] > t_from + 1e-12) & (ev[:, 0] <= t_to + 1e-12)
    return [(float(e[0]), MODE_NAMES[int(e[1])], MODE_NAMES[int(e[2])]) for e in ev[sel]]


def anchor_from(src, r: float, m: int, lo: float, hi: float):
    """State in the middle of the last complete sliding stretch of ``src`` (an integrator)
    whose middle lies in [lo, hi] with the whole window stored: (z, mesh, dphi). The start
    sits at a node (its state is exact), u'(t0) = -v0 (sliding)."""
    n = int(src.S[K.S_N])
    HT = src.HT[:n]
    ev = _events(src)
    en = ev[(ev[:, 2] == SLIDE), 0]  # entering sliding
    ex = ev[(ev[:, 1] == SLIDE), 0]  # leaving it
    best = None
    for a in en:
        b = ex[ex > a]
        if b.size == 0:
            continue
        mid = 0.5 * (a + b[0])
        k = int(np.argmin(np.abs(HT - mid)))
        tk = float(HT[k])
        if lo <= tk <= hi and tk - r >= HT[0] and a < tk < b[0] \
                and src.HY[k, K.C_UP] == -src.params.v0:
            best = k
    if best is None:
        raise ShootingError(f"no complete sliding stretch with its middle in [{lo:.4g}, "
                            f"{hi:.4g}]")
    return sample_at(src, float(HT[best]), r, m)


def sample_at(src, t0: float, r: float, m: int):
    """State (z, mesh, dphi) of the stored solution of ``src`` (an integrator) on the window
    [t0 - r, t0], breaks at its events there; t0 must be a node in sliding."""
    n = int(src.S[K.S_N])
    HT = src.HT[:n]
    k = int(np.searchsorted(HT, t0))
    if k >= n or HT[k] != t0 or src.HY[k, K.C_UP] != -src.params.v0:
        raise ShootingError(f"t0 = {t0:.9g} is not a node in sliding")
    ev = _events(src)
    et = ev[(ev[:, 0] > t0 - r) & (ev[:, 0] < t0), 0]
    mesh = Mesh(m, (et - (t0 - r)) / r)
    s = t0 - r + r * mesh.knots
    s[-1] = t0
    u = _sample(src, s, K.C_U)
    phi = _sample(src, s, K.C_PHI)
    row = src.HY[k]
    u[-1], phi[-1] = row[K.C_U], row[K.C_PHI]
    z = np.concatenate([u - row[K.C_U], phi, [-src.params.v0, row[K.C_PHIP]]])
    dphi = _sample(src, s, K.C_PHIP)
    return z, mesh, dphi


# -- a point and a branch ------------------------------------------------------------------------
@dataclass
class ShootingPoint:
    omega0: float
    period: float
    stable: bool
    max_multiplier: float
    crossing: str  # kind of the largest non-trivial multiplier
    min_bit_speed: float
    residual: float
    iterations: int
    residuals: list = field(default_factory=list)
    multipliers: list = field(default_factory=list)  # largest non-trivial, [re, im]
    trivial_errors: list = field(default_factory=list)
    events: list = field(default_factory=list)  # event sequence of one period
    nk: int = 0
    mesh_breaks: list = field(default_factory=list)
    step: float = math.nan
    kind: str = "branch"  # or "loses stability", "starts to stick", ...
    entry_F: float = math.nan  # F = D - w_in at the entries into sliding (largest): <= lambda


def _entry_F(run: Run) -> float:
    """Largest F = D at an entry into sliding over the period (the sliding region is
    0 <= F <= lambda: at F = lambda the entry becomes a bounce into V-)."""
    ev = run.events
    sel = (ev[:, 2] == SLIDE) & (ev[:, 0] > 1e-12) & (ev[:, 0] <= run.T + 1e-12)
    return float(np.max(ev[sel, 10])) if np.any(sel) else math.nan


def _kind(mu: complex) -> str:
    if abs(mu.imag) > 1e-6 * max(abs(mu), 1e-300):
        return "complex pair"
    return "real > 0" if mu.real > 0 else "real < 0"


def point_of(sol: dict, step: float = math.nan, kind: str = "branch") -> ShootingPoint:
    rest = sol["nontrivial"]
    mx = rest[np.argmax(np.abs(rest))] if rest.size else 0j
    return ShootingPoint(
        omega0=float(sol["omega0"]), period=float(sol["T"]), stable=bool(abs(mx) < 1.0),
        max_multiplier=float(abs(mx)), crossing=_kind(complex(mx)),
        min_bit_speed=float(sol["run"].min_speed), residual=float(sol["residual"]),
        iterations=int(sol["iterations"]), residuals=[float(x) for x in sol["residuals"]],
        multipliers=[[float(m.real), float(m.imag)] for m in rest[:6]],
        trivial_errors=sorted(float(abs(m - 1.0)) for m in sol["trivial"]),
        events=[f"{a}->{b}" for _, a, b in sol["events"]], nk=int(sol["mesh"].nk),
        entry_F=_entry_F(sol["run"]),
        mesh_breaks=[float(b) for b in sol["mesh"].breaks], step=float(step), kind=kind)


def start_from_simulation(sh: CoupledShooting, omega0: float, t_settle: float = 200.0,
                          history=None):
    """(z, T, mesh, dphi) at a lunge peak of a settled simulation (the Newton start)."""
    from .coupled_floquet import measure_period

    p = sh.params(omega0)
    integ = CoupledIntegrator(p, sh.options, history, record_stride=1,
                              span=3.0 * p.tau_n0 + 1.0)
    integ.advance(t_settle)
    tr = integ.trajectory()
    T, _ = measure_period(orbit_from_trajectory(tr), 8)
    if not math.isfinite(T):
        raise ShootingError(f"no sliding cycle at omega0 = {omega0:g} after {t_settle:g}")
    r = sh.window(omega0)
    z, mesh, dphi = anchor_from(integ, r, sh.m, lo=t_settle - 2.5 * T, hi=t_settle)
    return z, T, mesh, dphi


# -- continuation ----------------------------------------------------------------------------------
@dataclass
class ShootingBranch:
    preset: str
    params: dict
    points: list
    loses_stability: float | None = None
    stability_loss: dict = field(default_factory=dict)
    starts_to_stick: float | None = None
    stick: dict = field(default_factory=dict)
    ends: list = field(default_factory=list)  # per leg: omega0 and the reason it ended
    end_reason: str = ""
    method: str = ("Newton shooting on the coupled period map (sampled history on the delay "
                   "window, integral phase condition), pseudo-arclength in omega0, Floquet "
                   "multipliers from the finite-difference monodromy")
    settings: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    event_changes: list = field(default_factory=list)
    sliding_boundary: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"preset": self.preset, "params": self.params, "method": self.method,
                "loses_stability": self.loses_stability, "stability_loss": self.stability_loss,
                "starts_to_stick": self.starts_to_stick, "stick": self.stick,
                "ends": self.ends, "end_reason": self.end_reason,
                "event_changes": self.event_changes, "settings": self.settings,
                "sliding_boundary": self.sliding_boundary,
                "timings": self.timings, "n_points": len(self.points),
                "n_unstable": int(sum(not p.stable for p in self.points)),
                "branch": [asdict(p) for p in self.points]}

    def to_json(self) -> str:
        return json.dumps(jsonable(self.to_dict()), allow_nan=False)

    def plot(self, path) -> None:
        from fmu_drill.plotting.continuation import plot_coupled_branch

        pts = [p for p in self.points if p.kind == "branch"]
        d = {k: [getattr(p, k) for p in pts]
             for k in ("omega0", "period", "max_multiplier", "min_bit_speed", "stable")}
        marks = []
        if self.loses_stability is not None:
            kind = str(self.stability_loss.get("kind", "")).split(":")[0]
            marks.append((self.loses_stability, f"loses stability ({kind})", "C3"))
        if self.starts_to_stick is not None:
            marks.append((self.starts_to_stick, "starts to stick", "C1"))
        for e in self.sliding_boundary:
            marks.append((e["omega0"], "end: sliding entry at F = lambda", "0.3"))
        d.update(marks=marks, title=f"coupled cycle of the preset {self.preset}, shooting "
                 f"continuation in omega0 (n={self.params['n']}, psi={self.params['psi']:g}, "
                 f"lambda={self.params['lambda_']:g}, beta={self.params['beta']:g}, "
                 f"v0={self.params['v0']:g})")
        plot_coupled_branch(d, path)


@dataclass
class _State:
    sol: dict
    t: np.ndarray  # unit tangent in Y = (X, omega0), W-norm
    W: np.ndarray


def _weights(nk: int) -> np.ndarray:
    """Arclength weights on Y = (u (nk-1), phi (nk), phi', T, omega0): samples by 1/nk."""
    return np.concatenate([np.full(2 * nk - 1, 1.0 / nk), [1.0, 1.0, 1.0]])


def _Y(sh: CoupledShooting, sol: dict) -> np.ndarray:
    return np.append(sh.to_X(sol["z"], sol["T"], sol["mesh"].nk), sol["omega0"])


def _state(sh, sol, prev: _State | None, sign: int) -> _State:
    nk = sol["mesh"].nk
    W = _weights(nk)
    t = sol["tangent"] / math.sqrt(float(W @ sol["tangent"] ** 2))
    if prev is not None and prev.t.size == t.size:
        if float((W * t) @ prev.t) < 0:
            t = -t
    elif t[-1] * sign < 0:
        t = -t
    return _State(sol, t, W)


def _corrected(sh: CoupledShooting, st: _State, ds: float, tol: float,
               max_iter: int = 8) -> dict:
    """The point at arclength ds from st along its tangent (corrector + consistent mesh)."""
    sol = st.sol
    mesh = sol["mesh"]
    Yp = _Y(sh, sol) + ds * st.t
    z, T = sh.from_X(Yp[:-1], mesh.nk)
    phi_ref = sol["z"][mesh.nk:2 * mesh.nk]
    dphi_ref = None
    # the phase reference: the last point itself (its phi and phi')
    c = sol["phase"]
    out = sh.newton(z, T, float(Yp[-1]), mesh, (phi_ref, c), tol, max_iter,
                    arclength=(Yp, st.t, st.W), chord=sol["jac"])
    # the mesh made consistent at the new omega0 (natural Newton), then Jacobian etc.
    run = out["run"]
    if Mesh(sh.m, _breaks_of(run)).same_as(mesh):
        out["remeshed"] = 0
        fin = sh.finish(out, mesh, c)
    else:
        z2, mesh2, dphi_ref = sample_at(run.integ, out["T"], run.r, sh.m)
        fin = sh.solve(z2, out["T"], out["omega0"], mesh2, tol, dphi=dphi_ref)
        fin["residuals"] = out["residuals"] + fin["residuals"]
    fin["iterations"] = out["iterations"]  # of the arclength corrector
    return fin


def _breaks_of(run: Run) -> np.ndarray:
    T, r = run.T, run.r
    et = run.events[(run.events[:, 0] > T - r) & (run.events[:, 0] < T), 0]
    return (et - (T - r)) / r


def _stick_f(sol: dict) -> float:
    """Min bit speed of a cycle that does not stick; minus its stuck time over the period if
    it does (so that the start of stick is a sign change). Not exercised on the
    anti-resonance branch (it never sticks)."""
    if not _sticks(sol):
        return float(sol["run"].min_speed)
    ev = sol["run"].events
    stuck, t_in = 0.0, None
    for e in ev[(ev[:, 0] > 0) & (ev[:, 0] <= sol["T"])]:
        if int(e[2]) in STUCK_MODES and t_in is None:
            t_in = e[0]
        elif int(e[2]) not in STUCK_MODES and t_in is not None:
            stuck += e[0] - t_in
            t_in = None
    if t_in is not None:
        stuck += sol["T"] - t_in
    return -max(stuck, 1e-12) / sol["T"]


def _sticks(sol: dict) -> bool:
    return any(b in (MODE_NAMES[s] for s in STUCK_MODES + OFF_BOTTOM_MODES)
               for _, _, b in sol["events"])


def _locate(sh, st: _State, ds_hi: float, f, f0: float, f1: float, tol_w: float, tol_f: float,
            tol: float, max_it: int = 30):
    """Secant (Illinois) iteration on f(point) along the arclength in (0, ds_hi) from st,
    with f0 = f(st) and f1 = f(point at ds_hi) of opposite signs. Returns (sol, bracket in
    omega0, iterations)."""
    a, fa, b, fb = 0.0, f0, ds_hi, f1
    wa, wb = st.sol["omega0"], None
    side = 0
    best = None
    for it in range(1, max_it + 1):
        s = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not a < s < b:
            s = 0.5 * (a + b)
        sol = _corrected(sh, st, s, tol)
        fs = f(sol)
        best = sol
        if fs * fb < 0:
            a, fa, wa = b, fb, wb
            side = 0
        else:
            if side == -1:
                fa *= 0.5
            side = -1
        b, fb, wb = s, fs, sol["omega0"]
        if abs(fs) < tol_f or (wa is not None and wb is not None and abs(wa - wb) < tol_w):
            return best, (min(wa, wb), max(wa, wb)), it
    return best, (wa, wb), max_it


def _locate_edge(sh, st: _State, ds_fail: float, f, tol_f: float, tol: float,
                 max_it: int = 10):
    """Where f (> 0 on the branch) reaches 0 at the end of the branch, beyond which the
    corrector fails (a boundary of the smooth piece, e.g. F = lambda at the sliding entry):
    secant from the converged side on f(s) along the arclength, a failed or overshooting
    trial halving the step. Returns (sol, (omega0 of the last point with f > 0, the
    secant's root estimate), iterations)."""
    a, fa = 0.0, f(st.sol)
    sol_a = st.sol
    s_prev, f_prev = None, None
    hi = ds_fail
    it = 0
    while it < max_it:
        it += 1
        if s_prev is not None and f_prev != fa:
            s = a - fa * (a - s_prev) / (fa - f_prev)
        else:
            s = 0.5 * (a + hi)
        if not a < s < hi:
            s = 0.5 * (a + hi)
        try:
            sol = _corrected(sh, st, s, tol, max_iter=5)
            fs = f(sol)
        except (ShootingError, np.linalg.LinAlgError):
            sol, fs = None, -1.0
        if sol is None or fs <= 0:
            hi = s
            continue
        s_prev, f_prev, a, fa, sol_a = a, fa, s, fs, sol
        if fs < tol_f or hi - a < 1e-9:
            break
    # the root estimate from the last two converged points
    w_root = sol_a["omega0"]
    if s_prev is not None and f_prev != fa:
        s_r = a - fa * (a - s_prev) / (fa - f_prev)
        w_root = float(sol_a["omega0"] + (s_r - a) * st.t[-1])
    return sol_a, (float(sol_a["omega0"]), w_root), it


def continue_shooting(preset: str = "anti-resonance", omega_min: float = 1.0,
                      omega_max: float = 2.0, m: int = 90, ds: float = 0.02,
                      ds_max: float = 0.08, ds_min: float = 5e-4, dw_max: float = 0.025,
                      max_points: int = 200, tol: float = TOL, h: float | None = None,
                      direction: int = 0, t_settle: float = 300.0, locate: bool = True,
                      progress: bool = False, budget_s: float | None = None) -> ShootingBranch:
    """Follow the preset's cycle by Newton shooting and pseudo-arclength continuation from
    its omega0 up to ``omega_max`` and down to ``omega_min`` (``direction`` 0: both, +1, -1).

    Each step: predictor along the tangent (W-norm step ds, at most ``dw_max`` in omega0),
    corrector (chord Newton with the last Jacobian, refreshed when it stalls), mesh made
    consistent, fresh Jacobian: multipliers and the next tangent. Step: x1.4 after <= 5 (chord)
    corrector iterations, /2 on failure (ends below ``ds_min``). The loss of stability and
    the start of stick are located by the secant iteration when they are crossed."""
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    base = as_dimensionless(load_preset(preset))
    if not omega_min < base.omega0 < omega_max:
        raise ParameterError("omega range", f"[{omega_min:g}, {omega_max:g}]",
                             f"a range containing the preset's omega0 = {base.omega0:g}")
    sh = CoupledShooting(base, m=m, options=CoupledOptions(h=h))
    z, T, mesh, dphi = start_from_simulation(sh, base.omega0, t_settle)
    sol0 = sh.solve(z, T, base.omega0, mesh, tol, dphi=dphi)
    p0 = point_of(sol0)
    dirs = (1, -1) if direction == 0 else (int(direction),)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc="coupled shooting", unit="pt", leave=False)
    legs, ends, located, changes, edges = [], [], [], [], []
    loss_info: dict = {}
    stick_info: dict = {}
    for sgn in dirs:
        st = _state(sh, sol0, None, sgn)
        pts = [p0] if sgn == dirs[0] else []
        step = ds
        reason = ""
        while True:
            if len(pts) >= max_points:
                reason = "max points"
                break
            if budget_s is not None and time.perf_counter() - t_wall > budget_s:
                reason = f"time budget {budget_s:g} s"
                break
            s_use = min(step, dw_max / max(abs(st.t[-1]), 1e-12))
            try:
                sol = _corrected(sh, st, s_use, tol)
                if not np.isfinite(sol["omega0"]):
                    raise ShootingError("no omega0")
            except (ShootingError, np.linalg.LinAlgError) as exc:
                if step / 2 >= ds_min:
                    step /= 2
                    continue
                reason = f"corrector failed at step {step:.3g}: {exc}"
                lam = base.lambda_
                fe = point_of(st.sol).entry_F
                if locate and math.isfinite(fe) and lam - fe < 0.02 * lam:
                    # the entry into sliding reaches the edge F = lambda of the sliding region
                    s_e, br_e, it_e = _locate_edge(
                        sh, st, s_use, lambda q, lam=lam: lam - _entry_F(q["run"]),
                        1e-6 * lam, tol)
                    q = point_of(s_e, kind="sliding boundary")
                    # (its finite-difference multipliers straddle the corner F = lambda:
                    # not reported; the last branch point's are)
                    edges.append({"omega0": br_e[1], "last_point": br_e[0],
                                  "entry_F": q.entry_F, "iterations": it_e,
                                  "period": q.period, "residual": q.residual,
                                  "max_multiplier_last_point": point_of(st.sol).max_multiplier,
                                  "min_bit_speed": q.min_bit_speed})
                    reason = (f"the entry into sliding reaches the edge F = lambda of the "
                              f"sliding region at omega0 = {br_e[1]:.6f} (F = "
                              f"{q.entry_F:.7f} at the last point {br_e[0]:.6f}; beyond it "
                              "the lunge ends in a bounce into V- instead of sliding and this "
                              "smooth piece of the branch ends): " + reason)
                break
            if bar is not None:
                bar.update(1)
            w = sol["omega0"]
            if not omega_min <= w <= omega_max:
                reason = "range end"
                break
            if _sticks(sol):
                # the cycle now sticks or leaves the bottom: locate where min speed = 0
                if locate and not stick_info:
                    try:
                        s_st, br, it = _locate(
                            sh, st, s_use, _stick_f, _stick_f(st.sol), _stick_f(sol), 1e-6,
                            1e-6, tol)
                        stick_info = {"omega0": s_st["omega0"], "bracket": br,
                                      "iterations": it,
                                      "min_bit_speed": s_st["run"].min_speed}
                        located.append(point_of(s_st, kind="starts to stick"))
                    except ShootingError as exc:
                        stick_info = {"omega0": None, "error": str(exc)}
                reason = (f"the cycle sticks or lifts off at omega0 = {w:.6g} (events "
                          f"{[b for _, _, b in sol['events']]})")
                break
            pt = point_of(sol, step=s_use)
            prev = st.sol
            if pt.events != point_of(prev).events:
                changes.append({"omega0": [prev["omega0"], w], "from": point_of(prev).events,
                                "to": pt.events})
            # stability change: locate |mu| = 1 by the secant iteration
            mx0 = float(np.max(np.abs(prev["nontrivial"])))
            if locate and (mx0 - 1.0) * (pt.max_multiplier - 1.0) < 0:
                try:
                    s_l, br_l, it_l = _locate(
                        sh, st, s_use, lambda q: float(np.max(np.abs(q["nontrivial"]))) - 1.0,
                        mx0 - 1.0, pt.max_multiplier - 1.0, 1e-6, 1e-6, tol)
                    q = point_of(s_l, kind="loses stability" if mx0 < 1 else
                                 "gains stability")
                    located.append(q)
                    loss_info[id(q)] = {"bracket": list(br_l), "iterations": it_l}
                except ShootingError:
                    pass
            pts.append(pt)
            st = _state(sh, sol, st, sgn)
            it = sol["iterations"]
            step = min(step * 1.4, ds_max) if it <= 5 else (step * 0.7 if it >= 8 else step)
        ends.append({"direction": sgn, "omega0": float(st.sol["omega0"]), "reason": reason,
                     "short": reason.split(":")[0][:40]})
        legs.append(pts)
    if bar is not None:
        bar.close()
    pts = (legs[1][::-1] + legs[0]) if len(legs) > 1 else (
        legs[0] if dirs[0] == 1 else legs[0][::-1])
    br = ShootingBranch(preset, base.to_dict(), pts + located, ends=ends,
                        end_reason="; ".join(f"{'up' if e['direction'] > 0 else 'down'}: "
                                             f"{e['reason']} (omega0 {e['omega0']:.6g})"
                                             for e in ends), event_changes=changes)
    loss = [q for q in located if q.kind == "loses stability"]
    if loss:
        q = min(loss, key=lambda q: abs(q.omega0 - base.omega0))
        br.loses_stability = q.omega0
        br.stability_loss = {"omega0": q.omega0, "kind": _bifurcation(q), "period": q.period,
                             "max_multiplier": q.max_multiplier, "multipliers": q.multipliers[:2],
                             "residual": q.residual, **loss_info.get(id(q), {})}
    if stick_info.get("omega0") is not None:
        br.starts_to_stick = stick_info["omega0"]
    br.stick = stick_info
    br.sliding_boundary = edges
    br.settings = {"m": m, "ds": ds, "ds_max": ds_max, "ds_min": ds_min, "dw_max": dw_max,
                   "tol": tol, "h": sh.options.h if sh.options.h else None,
                   "rfac": sh.rfac, "t_settle": t_settle, "fd_rel": FD_REL}
    br.timings = {"wall_s": time.perf_counter() - t_wall, "cpu_s": time.process_time() - t_cpu,
                  "runs": sh.runs, "jacobians": sh.jacobians, "run_s": sh.run_time}
    return br


def _bifurcation(q: ShootingPoint) -> str:
    if q.crossing == "complex pair":
        return "Neimark-Sacker (torus): a complex pair leaves the unit circle"
    if q.crossing == "real < 0":
        return "period doubling: a real multiplier leaves through -1"
    return "fold (cyclic saddle-node): a real multiplier leaves through +1"
