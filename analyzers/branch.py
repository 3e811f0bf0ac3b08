"""One Branch and one Point type for every continuation (axial cycle, coupled cycle).

A :class:`Point` is one periodic orbit of a branch (or a located special point of it): its
free parameter and value, every parameter of the problem, the period, the Floquet
multipliers (the non-trivial ones, largest modulus first) and the stability they give, what
kind of orbit it is (``orbit``) and how it was computed (``method``: the discretization;
``how``: the step that reached it or how it was located). Numbers that only one kind of orbit
has (the axial cycle's w2 range, the coupled cycle's minimum bit speed or event sequence) are
in ``measures``.

A :class:`Branch` holds the regular points in order along the curve, the located special
points (``special``: Hopf, fold, torus, period doubling, grazing, sliding entry, start of
stick, ...), the end of each leg with its reason (:class:`End`), and for the axial cycle the
threshold (:class:`Threshold`). ``to_dict``/``from_dict`` round-trip through plain JSON values
(:func:`fmu_drill.jsonutil.dumps` writes them); ``plot`` draws the branch.

Time and every parameter are dimensionless (MODEL.md sections 2-3): taubar, lambda, vbar0,
omega0; the period in the same time unit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from fmu_drill import jsonutil

REGULAR = "regular"
# labels of located points (Point.label)
HOPF = "hopf"
FOLD = "fold"
TORUS = "torus"
PERIOD_DOUBLING = "period doubling"
BRANCH_POINT = "branch point"
# end kinds (End.kind) that are not located points
RANGE = "range"
CORRECTOR = "corrector failure"
UNBOUNDED = "growth without bound"
MAX_POINTS = "max points"
PAST_FOLD = "past the fold"
BUDGET = "time budget"

CROSSING_LABELS = {"complex pair": TORUS, "real < 0": PERIOD_DOUBLING, "real > 0": BRANCH_POINT}
CROSSING_TEXT = {
    TORUS: "Neimark-Sacker (torus): a complex pair leaves the unit circle",
    PERIOD_DOUBLING: "period doubling: a real multiplier leaves through -1",
    BRANCH_POINT: "a real multiplier through +1 without a turn of the parameter",
    FOLD: "fold (cyclic saddle-node): the parameter turns, a real multiplier through +1",
}


def crossing_kind(mu: complex) -> str:
    """The kind of a multiplier: a complex pair, real > 0 or real < 0."""
    if abs(mu.imag) > 1e-6 * max(abs(mu), 1e-300):
        return "complex pair"
    return "real > 0" if mu.real > 0 else "real < 0"


@dataclass
class Point:
    """One periodic orbit of a branch (dimensionless; units of MODEL.md)."""

    orbit: str  # what kind of orbit, e.g. "axial cycle (filippov)", "coupled cycle"
    parameter: str  # the free parameter's name (tau, lambda, v0, omega0)
    value: float  # its value at this point
    params: dict  # every parameter of the problem at this point
    period: float  # period T (time unit of the model)
    stable: bool  # every non-trivial multiplier inside the unit circle
    max_multiplier: float  # largest non-trivial |mu|
    crossing: str  # kind of that multiplier (complex pair, real > 0, real < 0)
    multipliers: list = field(default_factory=list)  # non-trivial, [re, im], largest first
    trivial_errors: list = field(default_factory=list)  # |mu - 1| of the trivial ones
    method: str = ""  # how it was computed (discretization, corrector)
    how: str = ""  # the step that reached it ("arclength", "natural", "start", ...)
    label: str = REGULAR  # REGULAR or the kind of a located point
    residual: float = math.nan  # max |F| at convergence
    iterations: int = 0  # Newton steps of the corrector
    step: float = math.nan  # arclength (or parameter) step that reached it
    tangent_p: float = math.nan  # parameter component of the unit tangent (sign: fold)
    measures: dict = field(default_factory=dict)  # numbers particular to the orbit kind
    location: dict = field(default_factory=dict)  # located points: test, bracket, iterations

    def get(self, key: str):
        """An attribute, a parameter (``tau``, ``lambda``, ``omega0``) or a measure."""
        if key in self.params:
            return self.params[key]
        if key in self.measures:
            return self.measures[key]
        return getattr(self, key)

    def multiplier_values(self) -> np.ndarray:
        return np.array([complex(a, b) for a, b in self.multipliers], dtype=complex)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Point:
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        for k in ("value", "period", "max_multiplier", "residual", "step", "tangent_p"):
            if kw.get(k) is None:
                kw[k] = math.nan  # JSON null: a non-finite number
        return cls(**kw)


@dataclass
class End:
    """How one leg of a branch ended (direction +1: increasing parameter at the start)."""

    direction: int
    kind: str  # RANGE, CORRECTOR, UNBOUNDED, a located boundary label, ...
    value: float  # the parameter at the last point of the leg
    reason: str  # one sentence
    failed_at: float | None = None  # natural steps: the parameter where no point was found


@dataclass
class Threshold:
    """Largest parameter with a bounded stable orbit (the axial branch's taubar*)."""

    value: float  # midpoint of the bracket, or the fold where the stable branch turns
    bracket: tuple  # (bounded stable, not), from simulations
    tol: float
    how: str
    simulations: int = 0
    simulation_value: float = math.nan  # midpoint of the simulation bracket


@dataclass
class Branch:
    """A continuation run: points in order along the curve, located points, leg ends."""

    orbit: str
    parameter: str
    base: dict  # the fixed parameters
    method: str
    points: list = field(default_factory=list)
    special: list = field(default_factory=list)
    ends: list = field(default_factory=list)
    threshold: Threshold | None = None
    corners: list = field(default_factory=list)  # parameter where a natural step passed a corner
    event_changes: list = field(default_factory=list)  # the orbit's event sequence changed
    settings: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    orbits: list = field(default_factory=list, repr=False)  # per point, not saved

    # -- views ---------------------------------------------------------------------------------
    def labelled(self, label: str) -> list:
        return [q for q in self.special if q.label == label]

    @property
    def hopf(self) -> Point | None:
        h = self.labelled(HOPF)
        return h[0] if h else None

    @property
    def folds(self) -> list:
        return self.labelled(FOLD)

    @property
    def end_reason(self) -> str:
        if len(self.ends) == 1:
            return self.ends[0].reason
        return "; ".join(f"{'up' if e.direction > 0 else 'down'}: {e.reason} "
                         f"({self.parameter} {e.value:.6g})" for e in self.ends)

    def values(self, key: str) -> np.ndarray:
        """``key`` (attribute, parameter or measure) over the regular points."""
        return np.array([q.get(key) for q in self.points], dtype=float)

    def stability_changes(self) -> list:
        """Located points where a multiplier crossed the unit circle (torus, period doubling,
        branch point, fold), with ``location['stability']`` 'loses'/'gains'."""
        return [q for q in self.special if "stability" in q.location]

    # -- serialization -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"orbit": self.orbit, "parameter": self.parameter, "base": self.base,
                "method": self.method, "n_points": len(self.points),
                "n_unstable": int(sum(not q.stable for q in self.points)),
                "end_reason": self.end_reason,
                "points": [q.to_dict() for q in self.points],
                "special": [q.to_dict() for q in self.special],
                "ends": [asdict(e) for e in self.ends],
                "threshold": asdict(self.threshold) if self.threshold else None,
                "corners": list(self.corners), "event_changes": list(self.event_changes),
                "settings": self.settings, "timings": self.timings}

    @classmethod
    def from_dict(cls, d: dict) -> Branch:
        thr = d.get("threshold")
        if thr is not None:
            thr = Threshold(**{**thr, "bracket": tuple(thr["bracket"])})
            if thr.value is None:
                thr.value = math.nan
        return cls(d["orbit"], d["parameter"], d["base"], d["method"],
                   [Point.from_dict(q) for q in d["points"]],
                   [Point.from_dict(q) for q in d["special"]],
                   [End(**e) for e in d["ends"]], thr, list(d.get("corners", [])),
                   list(d.get("event_changes", [])), d.get("settings", {}),
                   d.get("timings", {}))

    def to_json(self, **kw) -> str:
        return jsonutil.dumps(self.to_dict(), **kw)

    # -- figure --------------------------------------------------------------------------------
    def plot(self, path, title: str | None = None) -> None:
        """Period, largest non-trivial multiplier and the orbit's own measure (max w2 for the
        axial cycle, min bit speed for the coupled one) against the parameter, stable solid,
        unstable dashed, with the located points and the threshold."""
        from fmu_drill.plotting.continuation import plot_branch

        measure = next((k for k in ("w2_max", "min_bit_speed")
                        if self.points and k in self.points[0].measures), None)
        plot_branch({
            "param": self.parameter, "p": self.values("value"), "period": self.values("period"),
            "max_multiplier": self.values("max_multiplier"),
            "measure": (measure, self.values(measure) if measure else None),
            "stable": np.array([q.stable for q in self.points], dtype=bool),
            "special": [(q.label, q.value, q.period, q.get(measure) if measure else math.nan)
                        for q in self.special if q.label != HOPF or math.isfinite(q.period)],
            "threshold": self.threshold.value if self.threshold else None,
            "title": title or f"{self.orbit}: {self.method}"}, path)
