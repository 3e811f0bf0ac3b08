"""What the continuation core (:mod:`.arclength`) detects between two consecutive points, and
how it locates it: a fold (the tangent's p component changes sign), a multiplier through the
unit circle (by kind: a complex pair, real through -1, real through +1 without a turn), a
boundary test changing sign; at the corrector's failure the edge of the smooth piece when a
boundary test is near zero. Each is located by a secant (Illinois) iteration along the
arclength from the earlier point, every iterate a corrected point (:func:`locate`), or from
the converged side only at an edge (:func:`locate_edge`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .branch import (
    BRANCH_POINT,
    CORRECTOR,
    CROSSING_LABELS,
    CROSSING_TEXT,
    FOLD,
    UNBOUNDED,
    End,
    Point,
    crossing_kind,
)
from .corrector import Failure, PointType, State, StepRules, natural_step, step


# -- located points ------------------------------------------------------------------------------
def locate(pt, st: State, ds_hi: float, f, f0: float, f1: float, tol: float, *,
           f_tol: float, p_tol: float = 0.0, s_tol: float = 1e-12, max_it: int = 30):
    """Secant (Illinois) iteration on f(state) along the arclength in (0, ds_hi) from ``st``,
    f0 = f(st) and f1 = f(point at ds_hi) of opposite signs; each iterate is a corrected
    point. Stops at |f| < f_tol, a parameter bracket below p_tol or an arclength bracket
    below s_tol. Returns (state, (p_lo, p_hi) bracket, iterations, f)."""
    a, fa, b, fb = 0.0, f0, ds_hi, f1
    pa, pb = float(st.sol.X[-1]), None
    side, best, fs = 0, None, math.nan
    for it in range(1, max_it + 1):
        s = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not a < s < b:  # (once the far end moved below a: bisection)
            s = 0.5 * (a + b)
        new = step(pt, st, s, tol)
        fs = f(new)
        best = new
        if fs * fb < 0:
            a, fa, pa = b, fb, pb
            side = 0
        else:
            if side == -1:
                fa *= 0.5
            side = -1
        b, fb, pb = s, fs, float(new.sol.X[-1])
        if abs(fs) < f_tol or (pa is not None and abs(pa - pb) < p_tol) or abs(b - a) < s_tol:
            return best, (min(pa, pb), max(pa, pb)) if pa is not None else (pb, pb), it, fs
    return best, (pa, pb), max_it, fs


def locate_edge(pt, st: State, ds_fail: float, f, f_tol: float, tol: float, max_it: int = 10):
    """Where f (> 0 on the branch) reaches 0 at the end of the branch, beyond which the
    corrector fails (the edge of the smooth piece): a secant from the converged side along
    the arclength, a failed or overshooting trial halving the step. Returns (state of the
    last point with f > 0, the secant's root estimate of p, iterations)."""
    a, fa, st_a = 0.0, f(st), st
    s_prev, f_prev, hi = None, None, ds_fail
    it = 0
    while it < max_it:
        it += 1
        s = (a - fa * (a - s_prev) / (fa - f_prev)) if s_prev is not None and f_prev != fa \
            else 0.5 * (a + hi)
        if not a < s < hi:
            s = 0.5 * (a + hi)
        try:
            new = step(pt, st, s, tol, max_iter=5)
            fs = f(new)
        except (Failure, np.linalg.LinAlgError):
            new, fs = None, -1.0
        if new is None or fs <= 0:
            hi = s
            continue
        s_prev, f_prev, a, fa, st_a = a, fa, s, fs, new
        if fs < f_tol or hi - a < 1e-9:
            break
    p_root = float(st_a.sol.X[-1])
    if s_prev is not None and f_prev != fa:
        s_r = a - fa * (a - s_prev) / (fa - f_prev)
        p_root = float(st_a.sol.X[-1] + (s_r - a) * st.t[-1])
    return st_a, p_root, it


def _mark(new: State, label: str, location: dict) -> Point:
    """A copy of the point of ``new`` labelled as a located point."""
    return replace(new.sol.point, label=label, location=location)


# -- detection between two points ----------------------------------------------------------------
def _kind_test(mu: np.ndarray, kind: str) -> float:
    """Largest |mu| of the non-trivial multipliers of one kind, minus 1 (-1: none)."""
    sel = [abs(z) for z in mu if crossing_kind(complex(z)) == kind]
    return (max(sel) if sel else 0.0) - 1.0


def _sign(x: float, band: float) -> int:
    return 0 if abs(x) <= band or not math.isfinite(x) else (1 if x > 0 else -1)


@dataclass
class Leg:
    pt: PointType
    rules: StepRules
    tol: float
    direction: int
    sols: list = field(default_factory=list)
    special: list = field(default_factory=list)
    corners: list = field(default_factory=list)
    changes: list = field(default_factory=list)
    end: End | None = None
    last_fold: int | None = None
    crossed: list = field(default_factory=list)  # non-terminal boundaries passed

    def finish_leg(self, kind: str, st: State, reason: str) -> None:
        self.end = End(self.direction, kind, float(st.sol.X[-1]), reason)

    # -- detection -------------------------------------------------------------------------------
    def detect(self, st: State, new: State, ds: float) -> bool:
        """Locate what happened between st and new; True when a terminal boundary was
        crossed (the leg ends before new)."""
        if not self.pt.arclength:
            return self._bracket(st, new)
        a, b = float(st.t[-1]), float(new.t[-1])
        fold = a * b < 0 and min(abs(a), abs(b)) > self.rules.fold_tol
        if fold:
            self._fold(st, new, ds)
        for kind in ("complex pair", "real < 0", "real > 0"):
            f0, f1 = _kind_test(st.sol.mu, kind), _kind_test(new.sol.mu, kind)
            band = self.rules.neutral
            if _sign(f0, band) * _sign(f1, band) >= 0:
                continue
            if kind == "real > 0" and fold:  # the fold's own multiplier
                self.special[-1].location["stability"] = "loses" if f1 > 0 else "gains"
                continue
            self._crossing(st, ds, kind, f0, f1)
        return self._boundaries(st, new, ds)

    def _bracket(self, st: State, new: State) -> bool:
        """Natural steps: a change of stability between two points is bracketed (the new
        point labelled with the bracket), not located."""
        a, b = st.sol.point, new.sol.point
        if a.stable != b.stable:
            kind = crossing_kind(complex(*(b.multipliers or a.multipliers or [[1.0, 0.0]])[0]))
            label = CROSSING_LABELS[kind]
            self.special.append(_mark(new, label, {
                "bracket": sorted([a.value, b.value]), "located": False,
                "stability": "loses" if a.stable else "gains", "was_stable": a.stable,
                "text": CROSSING_TEXT[label] + " (bracketed by two points, not located)"}))
        return False

    def _fold(self, st: State, new: State, ds: float) -> None:
        try:
            q, br, it, f = locate(self.pt, st, ds, lambda s: float(s.t[-1]), float(st.t[-1]),
                                  float(new.t[-1]), self.tol, f_tol=self.rules.fold_f_tol)
        except (Failure, np.linalg.LinAlgError) as exc:
            self.special.append(_mark(new, FOLD, {"converged": False, "error": str(exc),
                                                  "index": len(self.sols) - 1}))
            self.last_fold = len(self.sols) - 1
            return
        sv = np.linalg.svd(q.sol.A[:, :-1], compute_uv=False)
        self.special.append(_mark(q, FOLD, {
            "test": "t_p (parameter component of the tangent)", "test_value": abs(f),
            "iterations": it, "bracket": list(br), "converged": bool(abs(f) < 1e-7),
            "sigma_min": float(sv[-1] / sv[0]), "text": CROSSING_TEXT[FOLD],
            "index": len(self.sols) - 1}))
        self.last_fold = len(self.sols) - 1  # the point before the turn

    def _crossing(self, st: State, ds: float, kind: str, f0: float, f1: float) -> None:
        label = CROSSING_LABELS[kind]
        try:
            q, br, it, f = locate(self.pt, st, ds, lambda s: _kind_test(s.sol.mu, kind), f0, f1,
                                  self.tol, f_tol=self.rules.mu_tol, p_tol=self.rules.p_tol)
        except (Failure, np.linalg.LinAlgError):
            return
        self.special.append(_mark(q, label, {
            "test": f"largest |mu| ({kind}) - 1", "test_value": f, "iterations": it,
            "bracket": list(br), "stability": "loses" if f1 > 0 else "gains",
            "was_stable": bool(st.sol.point.stable), "text": CROSSING_TEXT[label],
            "index": len(self.sols) - 1}))

    def _boundaries(self, st: State, new: State, ds: float) -> bool:
        after = {b.name: b for b in self.pt.boundaries(new.sol)}
        for b0 in self.pt.boundaries(st.sol):
            b1 = after.get(b0.name)
            if b1 is None or not (b0.value > 0 >= b1.value):
                continue

            def f(s, name=b0.name):
                return next(b.value for b in self.pt.boundaries(s.sol) if b.name == name)

            try:
                q, br, it, fv = locate(self.pt, st, ds, f, b0.value, b1.value, self.tol,
                                       f_tol=1e-6 * b0.scale, p_tol=self.rules.p_tol)
                self.special.append(_mark(q, b0.name, {
                    "test": b0.text, "test_value": fv, "iterations": it,
                    "bracket": list(br), "estimate": float(q.sol.X[-1])}))
            except (Failure, np.linalg.LinAlgError) as exc:
                self.special.append(_mark(new, b0.name, {"error": str(exc)}))
            self.crossed.append(self.special[-1])
            if b0.terminal:
                self.finish_leg(b0.name, st, f"{b0.text} at {self.pt.parameter} = "
                                f"{self.special[-1].value:.6g}")
                return True
        return False

    # -- the end at a failure ----------------------------------------------------------------
    def at_failure(self, st: State, exc, ds: float) -> None:
        if not self.pt.arclength:
            p_fail = float(st.sol.X[-1]) + self.direction * ds
            self.finish_leg(CORRECTOR, st, f"no point at {self.pt.parameter} = {p_fail:.6g} "
                            f"(the smallest step {ds:.3g} from {st.sol.X[-1]:.6g}): {exc}")
            self.end.failed_at = p_fail
            return
        why = (f"corrector failed at ds < ds_min = {self.rules.ds_min:g} after "
               f"{self.pt.parameter} = {st.sol.X[-1]:.6g}: {exc}")
        if self.crossed:  # past a boundary the branch went on: its end follows from it
            q = self.crossed[-1]
            self.finish_leg(q.label, st, f"{why} (past the {q.label} located at "
                            f"{self.pt.parameter} = {q.value:.6g})")
            return
        for b in self.pt.boundaries(st.sol):
            if not (math.isfinite(b.value) and 0 < b.value < self.rules.edge_near * b.scale):
                continue

            def f(s, name=b.name):
                return next(c.value for c in self.pt.boundaries(s.sol) if c.name == name)

            q, p_root, it = locate_edge(self.pt, st, ds, f, 1e-6 * b.scale, self.tol)
            point = _mark(q, b.name, {"test": b.text, "test_value": f(q), "iterations": it,
                                      "estimate": p_root, "last_point": float(q.sol.X[-1])})
            self.special.append(point)
            self.finish_leg(b.name, st, f"{b.text} at {self.pt.parameter} = {p_root:.6f} "
                            f"(test {f(q):.3g} at the last point {q.sol.X[-1]:.6f}); {why}")
            return
        kind = UNBOUNDED if "bound" in str(exc) else CORRECTOR
        self.finish_leg(kind, st, why)

    def corner(self, st: State):
        """A natural step in p past a corner of a piecewise-smooth branch (the arclength
        corrector fails there at every step), or None."""
        sign = math.copysign(1.0, st.t[-1]) if abs(st.t[-1]) > 1e-3 else float(self.direction)
        for k in (1.0, 0.25, 0.0625):
            p = float(st.sol.X[-1]) + sign * k * self.rules.ds
            try:
                return natural_step(self.pt, st.sol, p, self.tol, how="natural step (corner)")
            except (Failure, np.linalg.LinAlgError):
                continue
        return None


FOLD_NEIGHBOURS = 5  # a real multiplier through +1 this many points from a fold is its own


def merge_fold_multipliers(special: list) -> None:
    """A real multiplier through +1 located within FOLD_NEIGHBOURS points of a fold is the
    fold's (the discretized monodromy's eigenvalue 1 and the singularity of F_X coincide
    only in the limit): kept as the fold's ``multiplier_crossing``, not a branch point."""
    folds = [q for q in special if q.label == FOLD]
    for q in [q for q in special if q.label == BRANCH_POINT]:
        near = [f for f in folds if abs(f.location.get("index", -99) - q.location["index"])
                <= FOLD_NEIGHBOURS]
        if near:
            near[0].location["multiplier_crossing"] = q.value
            near[0].location.setdefault("stability", q.location["stability"])
            special.remove(q)
