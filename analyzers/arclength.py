"""The one continuation core: a pseudo-arclength predictor-corrector over point types.

A *point type* (:class:`PointType`, the problem definition; DDE-BIFTOOL's point kinds) says
what a point of the curve is: unknowns X (the last component is the free parameter p), the
residual F(X) (n - 1 equations), its Jacobian [F_X F_p] or an approximation, how a converged
X becomes a consistent point with its Floquet multipliers (:meth:`PointType.finish`), the
norm of the arclength (weights W), and its event tests (boundaries of the smooth piece of the
branch, a stop rule, the event sequence of the orbit). This module owns everything else,
once, for every point type:

* the corrector (:func:`newton`): Newton on [F; c . (X - X_ref)] = 0, c the arclength row
  W t (pseudo-arclength), or e_p (a natural step in p, the start of a branch); chord mode
  with the previous point's Jacobian, a fresh one when the residual stalls
  (``NewtonRules``), optional damping (step halving when a step raises the residual);
* the predictor: the unit tangent (null vector of [F_X F_p], by the bordered system
  [A; (W t_prev)^T] t = e_last, so it keeps the orientation of t_prev), X + ds t;
* step control (``StepRules``): grow after an easy corrector, shrink after a hard one,
  halve on a failure, a cap on the change of p per step; below ds_min a natural step in p
  (a corner of a piecewise-smooth branch) where the point type allows it, else the end;
* detection between two consecutive points, each located by a secant (Illinois) iteration
  along the arclength from the earlier point, every iterate a corrected point: a fold (the
  tangent's p component changes sign), a multiplier through the unit circle (a complex pair:
  torus, Neimark-Sacker; real through -1: period doubling; real through +1 without a turn:
  branch point), a boundary test changing sign (e.g. the start of stick);
* the end of a leg, each with its reason: the parameter range, a stop rule of the point type
  (growth without bound), the corrector's failure at the smallest step, located as the edge
  of the smooth piece when a boundary test is near zero there (grazing, the entry into
  sliding reaching its edge) by a one-sided secant, the number of points, a time budget.

The result is a :class:`~.branch.Branch`.
"""

from __future__ import annotations

import time

import numpy as np

from .branch import BUDGET, MAX_POINTS, PAST_FOLD, RANGE, Branch
from .corrector import (
    Boundary,
    Failure,
    NewtonRules,
    PointType,
    Solution,
    State,
    StepRules,
    natural_step,
    newton,
    orient,
    start,
    step,
    tangent,
)
from .detection import Leg, locate, locate_edge, merge_fold_multipliers


def _trial(leg: Leg, st: State, ds: float, lo: float, hi: float):
    """One step of ``ds`` from ``st``: (new state or None, the failure or None); a natural
    step outside [lo, hi] ends the leg (None, None)."""
    pt = leg.pt
    try:
        if pt.arclength:
            return step(pt, st, ds, leg.tol), None
        p_new = float(st.sol.X[-1]) + leg.direction * ds  # no Jacobian: natural steps in p
        if not lo - 1e-12 <= p_new <= hi + 1e-12:
            leg.finish_leg(RANGE, st, f"{pt.parameter} left [{lo:g}, {hi:g}]")
            return None, None
        return State(pt.correct_at(st.sol, p_new), st.t), None
    except (Failure, np.linalg.LinAlgError) as exc:
        return None, exc


def _keep(leg: Leg, st: State, new: State, lo: float, hi: float, bar) -> bool:
    """Append ``new`` to the leg unless it left the range; False when the leg ends."""
    pt, rules = leg.pt, leg.rules
    p = float(new.sol.X[-1])
    if not lo - 1e-12 <= p <= hi + 1e-12:
        leg.finish_leg(RANGE, st, f"{pt.parameter} left [{lo:g}, {hi:g}]")
        return False
    sig0, sig1 = pt.signature(st.sol), pt.signature(new.sol)
    if sig0 != sig1:
        leg.changes.append({pt.parameter: [float(st.sol.X[-1]), p], "from": sig0, "to": sig1})
    leg.sols.append(new.sol)
    if bar is not None:
        bar.update(1)
        bar.set_postfix_str(f"{pt.parameter}={p:.4f}")
    stop = pt.stop(new.sol)
    if stop is not None:
        leg.finish_leg(stop[0], new, stop[1])
        return False
    if rules.after_fold is not None and leg.last_fold is not None \
            and len(leg.sols) - leg.last_fold > rules.after_fold:
        leg.finish_leg(PAST_FOLD, new, f"followed {rules.after_fold} points past the fold")
        return False
    return True


def _steps(leg: Leg, st: State, ds: float, lo: float, hi: float, deadline, bar) -> None:
    """The stepping loop of one leg from ``st``: step, halve on a failure (below ds_min a
    corner step or the end), detect and locate, keep, adapt the step."""
    rules = leg.rules
    while leg.end is None:
        if len(leg.sols) >= rules.max_points:
            leg.finish_leg(MAX_POINTS, st, f"max_points = {rules.max_points} reached")
            return
        if deadline is not None and time.perf_counter() > deadline:
            leg.finish_leg(BUDGET, st, "time budget spent")
            return
        ds_use = min(ds, rules.dp_max / max(abs(st.t[-1]), 1e-12))
        new, failed = _trial(leg, st, ds_use, lo, hi)
        if new is None and failed is None:
            return
        if failed is not None:
            if ds * 0.5 >= rules.ds_min:
                ds *= 0.5
                continue
            new = leg.corner(st) if rules.corners else None
            if new is None:
                leg.at_failure(st, failed, ds_use)
                return
            leg.corners.append(float(st.sol.X[-1]))
            ds = rules.ds
        elif leg.detect(st, new, ds_use):
            return
        if not _keep(leg, st, new, lo, hi, bar):
            return
        st = new
        it = new.sol.point.iterations
        if it <= rules.grow_at:
            ds = min(rules.grow * ds, rules.ds_max)
        elif it >= rules.shrink_at:
            ds = max(rules.shrink * ds, rules.ds_min)


def continue_curve(pt: PointType, first: State, rules: StepRules, tol: float,
                   p_range: tuple[float, float], directions=(1,), *,
                   budget_s: float | None = None, progress: bool = False,
                   settings: dict | None = None) -> Branch:
    """Follow the curve of ``pt`` from ``first`` in each of ``directions`` (+1: along the
    first tangent, -1: against it) within ``p_range``; one :class:`Branch` (legs joined
    through the start: the second leg reversed before the first)."""
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    deadline = None if budget_s is None else t_wall + budget_s
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, desc=f"continuation in {pt.parameter}", unit="pt", leave=False)
    legs = []
    try:
        for k, d in enumerate(directions):
            leg = Leg(pt, rules, tol, int(d))
            st = first if d > 0 else State(first.sol, -first.t)
            if k == 0:
                leg.sols.append(first.sol)
            _steps(leg, st, rules.ds, p_range[0], p_range[1], deadline, bar)
            legs.append(leg)
    finally:
        if bar is not None:
            bar.close()
    for leg in legs:
        merge_fold_multipliers(leg.special)
    sols = legs[0].sols
    if len(legs) > 1:
        sols = legs[1].sols[::-1] + sols
    special = [q for leg in legs for q in leg.special]
    br = Branch(pt.orbit, pt.parameter, dict(pt.base), pt.method, [s.point for s in sols],
                special, [leg.end for leg in legs], None,
                [c for leg in legs for c in leg.corners],
                [c for leg in legs for c in leg.changes], dict(settings or {}))
    br.orbits = [s.keep for s in sols]
    br.timings = {"wall_s": time.perf_counter() - t_wall, "cpu_s": time.process_time() - t_cpu}
    return br


__all__ = ["Boundary", "Failure", "NewtonRules", "PointType", "Solution", "State", "StepRules",
           "continue_curve", "locate", "locate_edge", "natural_step", "newton", "orient",
           "start", "step", "tangent"]
