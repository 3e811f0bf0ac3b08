"""The axial limit cycle of (27)-(28) with constraint (34) as a point type of the
continuation core (:mod:`.arclength`): the Filippov, switch and smoothed (30) cycles alike.

Unknowns X = (y_0..y_m, T, p): the sampled history (33) on m + 1 nodes (m fixed along the
branch, hs = tau/m), the period and the free parameter (taubar, lambda or vbar0). Residual
(the shooting system of :mod:`.shooting` plus the anchor):

    F(y, T, p) = [x_T - x0 ; y[-1] - c] = 0,

c the anchor level (the equilibrium's w2, crossed upwards, fixed along the branch). F_(y,T)
from the variational equation (``shooting.newton_matrix``), F_p by a forward difference
against the converged run (same history split, so one smooth map; its O(1e-6) error cannot
move a fold: t_p = 0 exactly where F_(y,T) is singular). The frame of a point is the
history split (its orbit's events in the last window); inside the chord corrector the split
lags one iterate behind while the residual is above the tolerance and the events moved by
less than LAG_SHIFT times the residual, and a converged point is always a run consistent
with its own events. Multipliers: the eigenvalues of the constrained monodromy, the one
nearest 1 removed (trivial). Event tests: the grazing of the T- zone (w1_min + lambda > 0
on the branch; at 0 the cycle touches w1 = -lambda and this smooth piece ends) and a stop
when w2_max grows past w2_stop (growth without bound).
"""

from __future__ import annotations

import math

import numpy as np

from fmu_drill.numerics import budget
from fmu_drill.numerics.integrators import IntegrationError
from fmu_drill.physics.axial import AxialParams, MethodOptions

from . import shooting as S
from . import variational as V
from .arclength import Boundary, Failure, NewtonRules, PointType, Solution
from .branch import UNBOUNDED, Point, crossing_kind
from .problem import AxialProblem

# corrector: the run's moved events are kept for the next iterate (no second run) while they
# moved by less than LAG_SHIFT times the residual and the residual is above the tolerance
LAG_SHIFT = 100.0
NODE_BYTES = 8 * 8 * 2  # a recorded node of a run: 8 columns, in the record and the trajectory
STABLE_MARGIN = 1e-9  # stable: largest non-trivial |mu| < 1 - STABLE_MARGIN


def monodromy_bytes(m: int, nodes: float) -> float:
    """Memory of the variational monodromy (``variational.propagate``: three arrays of
    (m + 1 + 2 nodes) rows and m + 2 columns) plus the matrices of one point."""
    return 24.0 * (m + 2) * (m + 1 + 2 * nodes) + 8.0 * 8 * (m + 3) ** 2


def point_bytes(params: AxialParams, options: MethodOptions, m: int, period: float) -> float:
    """Memory one point of the branch needs at this period: the run's record and the
    variational monodromy on its nodes."""
    from fmu_drill.numerics.integrators import estimate_steps

    nodes = estimate_steps(params, options, period) + params.tau / min(options.h, params.tau)
    return nodes * NODE_BYTES + monodromy_bytes(m, nodes)


class AxialOrbit(PointType):
    """Point type: the axial cycle with (34) by shooting on the sampled history map."""

    newton = NewtonRules(max_iter=9, contraction=0.5, max_refresh=1)
    natural = NewtonRules(max_iter=18, contraction=0.5, max_refresh=None, monotone=True)
    start_rules = NewtonRules(max_iter=38, contraction=0.5, max_refresh=None)

    def __init__(self, base: AxialParams, options: MethodOptions, param: str, m: int,
                 c: float, w2_stop: float = math.inf):
        self.base_params, self.options, self.param, self.m, self.c = (base, options, param,
                                                                      m, c)
        self.parameter = param
        self.w2_stop = w2_stop
        self.orbit = f"axial cycle ({options.method})"
        law = {"smooth": f", eps = {options.eps:g}",
               "switch": f", eta = {options.eta:g}, tau_s = {options.tau_s:g}"}
        self.method = (f"shooting on the sampled history (33), m = {m}, h = {options.h:g}"
                       f"{law.get(options.method, '')}, constraint (34), variational monodromy")
        self.base = {"tau": base.tau, "lambda": base.lambda_, "v0": base.v0}
        self.base.pop(param)
        self.w = np.ones(m + 3)
        self.w[: m + 1] = 1.0 / (m + 1)
        self.runs = 0
        self.jacobians = 0

    # -- parameters ------------------------------------------------------------------------------
    def params(self, p: float) -> AxialParams:
        b = self.base_params
        if self.param == "tau":
            return AxialParams(p, b.lambda_, b.v0)
        if self.param == "lambda":
            return AxialParams(b.tau, p, b.v0)
        return AxialParams(b.tau, b.lambda_, p)

    def problem(self, p: float) -> AxialProblem:
        return AxialProblem(self.params(p), self.options, True)

    def split(self, X):
        return X[: self.m + 1], float(X[self.m + 1]), float(X[self.m + 2])

    def weights(self, X) -> np.ndarray:
        return self.w

    def reframe(self, frame, p_old: float, p_new: float):
        if frame is None or self.param != "tau":
            return frame
        return frame * (p_new / p_old)  # the split is in time: it stretches with tau

    # -- the map ---------------------------------------------------------------------------------
    def _run(self, prob, y, T, breaks):
        try:
            tr, b = S.period_map(prob, y, T, breaks=breaks)
        except (RuntimeError, IntegrationError, ValueError) as exc:
            raise Failure(str(exc)) from None
        self.runs += 2 if breaks is None else 1
        return tr, b

    def evaluate(self, X, breaks, exact_below: float = 0.0):
        """(residual, trajectory, breaks) at X with the history split at ``breaks`` (None:
        found by a first run). ``exact_below`` > 0 (the chord corrector): while the residual
        is above it and the events moved by less than LAG_SHIFT times the residual, the
        moved events are returned for the next iterate instead of a second run."""
        y, T, p = self.split(X)
        if not (p > 0 and np.isfinite(p)):
            raise Failure(f"parameter left (0, inf): {p:g}")
        prob = self.problem(p)
        if not T > prob.params.tau:
            raise Failure(f"period {T:g} below the delay")
        if not T < 5.0 * (prob.params.tau + 2.0 * math.pi):  # a diverged iterate: no long run
            raise Failure(f"period {T:g} far above the delay {prob.params.tau:g}")
        tr, b = self._run(prob, y, T, breaks)
        if breaks is not None:
            nb = S.orbit_breaks(tr, T, prob.params.tau)
            moved = nb.size != b.size or bool(np.any(np.abs(nb - b) > 1e-13))
            if moved and exact_below > 0 and nb.size == b.size:
                r = S.residual(prob, tr, y, T, self.c)
                norm = float(np.abs(r).max())
                if norm > exact_below and float(np.abs(nb - b).max()) < LAG_SHIFT * norm:
                    return r, tr, nb
            if moved:
                tr, b = self._run(prob, y, T, nb)
        return S.residual(prob, tr, y, T, self.c), tr, b

    def residual(self, X, frame, ctx, fast: bool):
        breaks = frame if ctx is None else ctx[1]
        r, tr, b = self.evaluate(X, breaks, exact_below=self.tol if fast else 0.0)
        return r, (tr, b)

    tol = 1e-9  # the corrector tolerance (set by the driver): the lag stops below it

    def jacobian_and_monodromy(self, X, tr, breaks):
        """[F_(y,T) F_p] ((m+2) x (m+3)) and the monodromy dict. F_p by a forward difference
        against the residual of the run ``tr`` (made with the same ``breaks``): one run."""
        y, T, p = self.split(X)
        prob = self.problem(p)
        need = monodromy_bytes(self.m, tr.t.size)
        if need > budget.memory_limit():
            raise Failure(f"the variational monodromy at {self.param} = {p:.6g} needs "
                          f"{budget.human_bytes(need)}, over FMU_DRILL_MEMORY_LIMIT = "
                          f"{budget.human_bytes(budget.memory_limit())}")
        try:
            J, mono = S.newton_matrix(prob, tr, y, T, breaks)
        except (RuntimeError, ValueError) as exc:
            raise Failure(str(exc)) from None
        r0 = S.residual(prob, tr, y, T, self.c)
        d = 1e-6 * max(1.0, abs(p))
        Xq = X.copy()
        Xq[-1] = p + d
        r, _, _ = self.evaluate_fixed(Xq, self.reframe(breaks, p, p + d))
        self.jacobians += 1
        return np.hstack([J, ((r - r0) / d)[:, None]]), mono

    def evaluate_fixed(self, X, breaks):
        """The residual of one run split at ``breaks`` (no consistency run)."""
        y, T, p = self.split(X)
        prob = self.problem(p)
        tr, b = self._run(prob, y, T, breaks)
        return S.residual(prob, tr, y, T, self.c), tr, b

    def jacobian(self, X, frame, ctx) -> np.ndarray:
        tr, breaks = ctx
        return self.jacobian_and_monodromy(X, tr, breaks)[0]

    # -- a converged point -----------------------------------------------------------------------
    def finish(self, X, frame, ctx, info: dict) -> Solution:
        tr, breaks = ctx
        A, mono = self.jacobian_and_monodromy(X, tr, breaks)
        y, T, p = self.split(X)
        pr = self.params(p)
        mu = np.linalg.eigvals(V.constrained(mono["M2"], mono["q"]))
        mu = mu[np.argsort(-np.abs(mu))]
        k = int(np.argmin(np.abs(mu - 1.0)))
        rest = np.delete(mu, k)
        mx = float(np.abs(rest).max()) if rest.size else 0.0
        sel = tr.t <= T + 1e-12 * (1 + T)
        w1, w2 = tr.y[sel, 0], tr.y[sel, 1]
        point = Point(
            self.orbit, self.param, p, {"tau": pr.tau, "lambda": pr.lambda_, "v0": pr.v0}, T,
            bool(mx < 1.0 - STABLE_MARGIN), mx,
            crossing_kind(complex(rest[0])) if rest.size else "",
            [[float(z.real), float(z.imag)] for z in rest[:6]], [float(abs(mu[k] - 1.0))],
            self.method, info["how"], residual=float(info["residuals"][-1]),
            iterations=int(info["iterations"]), step=float(info["step"]),
            measures={"w2_min": float(w2.min()), "w2_max": float(w2.max()),
                      "w1_min": float(w1.min()), "w1_max": float(w1.max()),
                      "trivial_error": float(abs(mu[k] - 1.0))})
        orbit = (tr.t[sel].copy(), w2.copy(), T)
        return Solution(X, breaks, A, point, rest, keep=orbit)

    # -- event tests -----------------------------------------------------------------------------
    def boundaries(self, sol: Solution) -> list:
        lam = sol.point.params["lambda"]
        return [Boundary("grazing", sol.point.measures["w1_min"] + lam, lam,
                         "the cycle grazes the T- zone (w1_min reaches -lambda)",
                         terminal=False)]

    def stop(self, sol: Solution):
        if sol.point.measures["w2_max"] > self.w2_stop:
            return UNBOUNDED, f"w2_max above {self.w2_stop:g} (the cycle grows without bound)"
        return None
