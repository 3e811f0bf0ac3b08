"""The corrector and predictor of the continuation core (:mod:`.arclength`): the point-type
contract, Newton on [F; c . (X - X_ref)] = 0 (chord, damping), the tangent, one step.

Everything is dimensionless; X's last component is the free parameter p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from fmu_drill.errors import NumericalError

from .branch import Point


class Failure(NumericalError):
    """A corrector (or one run of a map) failed; the text says why."""


@dataclass
class NewtonRules:
    """How a point type's corrector iterates."""

    max_iter: int = 9  # Newton steps per correction
    contraction: float = 0.5  # the chord matrix is kept while the residual falls by this
    max_refresh: int | None = 1  # fresh Jacobians when the chord stalls (None: any number)
    damping: int = 0  # halvings of a step that raises the residual (0: none)
    monotone: bool = False  # fail when the residual does not fall (natural corner steps)


@dataclass
class StepRules:
    """Step control and detection settings of one continuation."""

    ds: float = 0.05  # first arclength step (W-norm)
    ds_min: float = 1e-4
    ds_max: float = 0.12
    dp_max: float = math.inf  # largest change of the parameter per step
    grow: float = 1.3
    grow_at: int = 3  # grow after at most this many Newton steps
    shrink: float = 0.7
    shrink_at: int = 7  # shrink after at least this many
    corners: bool = False  # natural steps in p where the arclength corrector fails
    neutral: float = 0.0  # |mu| - 1 inside this band is no crossing (a linear centre)
    fold_tol: float = 1e-6  # |t_p| below this beside a sign change: a vertical stretch
    after_fold: int | None = None  # points followed past the last fold
    max_points: int = 1000
    edge_near: float = 0.02  # a boundary below this fraction of its scale: locate the edge
    fold_f_tol: float = 1e-10  # the fold secant stops at |t_p| below this
    mu_tol: float = 1e-6  # the crossing secant stops at ||mu| - 1| below this
    p_tol: float = 1e-6  # ... or at a parameter bracket below this


@dataclass
class Boundary:
    """An event test of a point: ``value`` > 0 on the followed piece of the branch."""

    name: str  # label of the located point ("grazing", "sliding entry", "starts to stick")
    value: float
    scale: float  # the edge is located at a failure when value < edge_near * scale
    text: str  # what reaching zero means
    terminal: bool = True  # crossing it ends the leg


@dataclass
class Solution:
    """A converged, consistent point: unknowns, frame, Jacobian and the Point."""

    X: np.ndarray
    frame: object  # what a corrector from here needs (the history split, mesh, phase ref)
    A: np.ndarray  # [F_X F_p] at X ((n - 1) x n)
    point: Point
    mu: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))  # non-trivial, all
    keep: object = None  # kept per point by the branch (not saved)
    run: object = None  # the point's last run (event tests), not kept


@dataclass
class State:
    sol: Solution
    t: np.ndarray  # unit tangent (W-norm), oriented along the branch


class PointType:
    """The contract of a point kind handed to the core (override the methods).

    ``orbit`` (what kind of orbit), ``parameter`` (name of p, the last unknown), ``base`` (the
    fixed parameters), ``method`` (how a point is computed), ``newton`` and ``natural``
    (:class:`NewtonRules` of the arclength corrector and of natural steps)."""

    orbit = ""
    parameter = ""
    method = ""
    base: dict = {}
    arclength = True  # False: no residual or Jacobian, natural steps by correct_at
    newton = NewtonRules()
    natural = NewtonRules(max_iter=18, max_refresh=None, monotone=True)

    def weights(self, X: np.ndarray) -> np.ndarray:
        """W of the arclength norm <a, b>_W = sum W a b on unknowns of X's size."""
        raise NotImplementedError

    def residual(self, X, frame, ctx, fast: bool):
        """(F(X), ctx): the n - 1 equations; ctx is handed to the next call and to
        :meth:`jacobian` (the last run, the history split). ``fast``: inside a chord
        corrector the point type may return a residual of a run not yet consistent with
        its own events while the residual is large. Raises :class:`Failure`."""
        raise NotImplementedError

    def jacobian(self, X, frame, ctx) -> np.ndarray:
        """[F_X F_p] at X ((n - 1) x n). Raises :class:`Failure`."""
        raise NotImplementedError

    def finish(self, X, frame, ctx, info: dict) -> Solution:
        """The converged X made consistent (the point type may re-mesh and correct again at
        fixed p), its Jacobian, multipliers and Point. ``info``: iterations, residuals, how,
        step. Raises :class:`Failure`."""
        raise NotImplementedError

    def boundaries(self, sol: Solution) -> list:
        """Event tests of the point (:class:`Boundary`)."""
        return []

    def stop(self, sol: Solution):
        """(kind, reason) when the leg must end at this (kept) point, else None."""
        return None

    def signature(self, sol: Solution):
        """The event sequence of the orbit (changes are reported), or None."""
        return None

    def correct_at(self, sol: Solution, p: float) -> Solution:
        """(Point types without a Jacobian) the point at parameter p from ``sol``; raises
        :class:`Failure` when there is none. The core then takes natural steps in p and
        brackets, but cannot locate, what changes between two points."""
        raise NotImplementedError

    def reframe(self, frame, p_old: float, p_new: float):
        """The frame of a point moved from parameter p_old to p_new (natural steps)."""
        return frame


# -- the corrector -------------------------------------------------------------------------------
def _norm(F) -> float:
    return float(np.max(np.abs(F))) if F.size else 0.0


def newton(pt: PointType, X, frame, row, X_ref, *, tol: float, rules: NewtonRules,
           chord=None, fast: bool = False, ctx=None):
    """Newton on [F(X); row . (X - X_ref)] = 0 from X. ``chord``: a Jacobian [F_X F_p] used
    while the residual falls by ``rules.contraction`` per step (then a fresh one, at most
    ``rules.max_refresh`` times); None: a fresh Jacobian at every step (full Newton).
    Returns (X, ctx, residuals, steps); raises :class:`Failure`."""
    X = np.array(X, dtype=float)

    def evaluate(Y, c):
        F, c = pt.residual(Y, frame, c, fast)
        return np.append(F, float(row @ (Y - X_ref))), c

    F, ctx = evaluate(X, ctx)
    hist = [_norm(F)]
    A, lu, refreshed = chord, None, 0
    for it in range(rules.max_iter + 1):
        res = hist[-1]
        if res < tol:
            return X, ctx, hist, it
        if it == rules.max_iter or not math.isfinite(res):
            break
        if rules.monotone and len(hist) > 1 and not hist[-1] < hist[-2]:
            break
        stalled = len(hist) > 1 and not hist[-1] < rules.contraction * hist[-2]
        if chord is None or A is None or A.shape[0] != F.size - 1 or stalled:
            if chord is not None and stalled:
                if rules.max_refresh is not None and refreshed >= rules.max_refresh:
                    break
                refreshed += 1
            A, lu = pt.jacobian(X, frame, ctx), None
        Z = np.vstack([A, row[None, :]])
        if chord is None:
            dX = np.linalg.solve(Z, -F)
        else:
            if lu is None:
                lu = sla.lu_factor(Z)
            dX = sla.lu_solve(lu, -F)
        X, F, ctx = _damped(evaluate, X, dX, ctx, res, rules.damping)
        hist.append(_norm(F))
    raise Failure("Newton did not converge (residuals " + ", ".join(f"{r:.1e}" for r in hist)
                  + ")")


def _damped(evaluate, X, dX, ctx, res, damping):
    """X + lam dX with lam halved (up to ``damping`` times) while the residual rises or the
    run fails; without damping the full step, failures raised."""
    if damping <= 0:
        F, c = evaluate(X + dX, ctx)
        return X + dX, F, c
    lam = 1.0
    for _ in range(damping):
        try:
            F, c = evaluate(X + lam * dX, ctx)
            if _norm(F) < res or lam < 0.1:
                return X + lam * dX, F, c
        except Failure:
            pass
        lam *= 0.5
    raise Failure("every damped Newton step failed or raised the residual")


def tangent(A, W, t_prev) -> np.ndarray:
    """Unit tangent (W-norm) of the curve F = 0 at a point with Jacobian A: the null vector
    of A, by [A; (W t_prev)^T] t = e_last, so that <t, t_prev>_W > 0."""
    Z = np.vstack([A, (W * t_prev)[None, :]])
    rhs = np.zeros(A.shape[0] + 1)
    rhs[-1] = 1.0
    t = np.linalg.solve(Z, rhs)
    return t / math.sqrt(float(t @ (W * t)))


def orient(pt: PointType, sol: Solution, t_prev) -> State:
    """The state at ``sol`` with its tangent oriented along ``t_prev`` (on another mesh:
    along the sign of its parameter component)."""
    n = sol.X.size
    if t_prev.size != n:
        e = np.zeros(n)
        e[-1] = math.copysign(1.0, t_prev[-1])
        t_prev = e
    W = pt.weights(sol.X)
    t = tangent(sol.A, W, t_prev)
    sol.point.tangent_p = float(t[-1])
    return State(sol, t)


def step(pt: PointType, st: State, ds: float, tol: float, max_iter: int | None = None
         ) -> State:
    """The point at arclength ``ds`` from ``st`` along its tangent (predictor, corrector,
    consistency), with its oriented tangent."""
    W = pt.weights(st.sol.X)
    Xp = st.sol.X + ds * st.t
    rules = pt.newton if max_iter is None else NewtonRules(
        max_iter, pt.newton.contraction, pt.newton.max_refresh, pt.newton.damping)
    X, ctx, hist, it = newton(pt, Xp, st.sol.frame, W * st.t, Xp, tol=tol, rules=rules,
                              chord=st.sol.A, fast=True)
    sol = pt.finish(X, st.sol.frame, ctx, {"iterations": it, "residuals": hist,
                                           "how": "arclength step", "step": ds})
    return orient(pt, sol, st.t)


def natural_step(pt: PointType, sol: Solution, p: float, tol: float, t_prev=None,
                 how: str = "natural step") -> State:
    """The point at parameter ``p`` by Newton at fixed p from ``sol`` (a corner of the
    branch), its tangent oriented along ``t_prev`` (None: along the secant from ``sol``)."""
    X0 = sol.X.copy()
    X0[-1] = p
    e = np.zeros(X0.size)
    e[-1] = 1.0
    frame = pt.reframe(sol.frame, float(sol.X[-1]), p)
    X, ctx, hist, it = newton(pt, X0, frame, e, X0, tol=tol, rules=pt.natural)
    new = pt.finish(X, frame, ctx, {"iterations": it, "residuals": hist, "how": how,
                                    "step": abs(p - float(sol.X[-1]))})
    if t_prev is None and new.X.size == sol.X.size:
        t_prev = new.X - sol.X
    elif t_prev is None:
        t_prev = np.append(np.zeros(new.X.size - 1), p - float(sol.X[-1]))
    return orient(pt, new, t_prev)


def start(pt: PointType, X, frame, t, tol: float, rules: NewtonRules | None = None,
          how: str = "start") -> State:
    """The first point: X corrected on the hyperplane through X orthogonal to t (full
    Newton), its tangent oriented along t."""
    X = np.array(X, dtype=float)
    W = pt.weights(X)
    Xc, ctx, hist, it = newton(pt, X, frame, W * t, X.copy(), tol=tol,
                               rules=rules or pt.natural)
    sol = pt.finish(Xc, frame, ctx, {"iterations": it, "residuals": hist, "how": how,
                                     "step": 0.0})
    return orient(pt, sol, t)
