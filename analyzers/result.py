"""The one result type of every analyzer: a periodic orbit estimate with its diagnostics.

All quantities are dimensionless (time tbar of MODEL.md section 3). A failure to converge is
a result too (``converged`` false, ``reason`` says why), never an exception.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class AnalysisResult:
    """Periodic orbit of (27)-(28) as computed by one analyzer.

    analyzer: plugin name; converged: whether the method met its tolerance; reason: why not
    (empty if converged); period: T (nan if none); multipliers: Floquet multipliers (complex
    array) or None where the method gives none; orbit_t, orbit_w1, orbit_w2: the orbit over
    one period (t from 0 to T); diagnostics: iterations, residual norms, singular values of
    the Newton matrix, method-specific numbers; params/options: the problem (as dicts).
    """

    analyzer: str
    converged: bool
    period: float = math.nan
    multipliers: np.ndarray | None = None
    orbit_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    orbit_w1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    orbit_w2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    diagnostics: dict = field(default_factory=dict)
    reason: str = ""
    params: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    @property
    def frequency(self) -> float:
        """Angular frequency 2 pi / T (rad per unit of tbar)."""
        return 2.0 * math.pi / self.period if self.period > 0 else math.nan

    def extrema(self) -> dict:
        out = {}
        for name, v in (("w1", self.orbit_w1), ("w2", self.orbit_w2)):
            ok = v.size > 0
            out[f"{name}_min"] = float(v.min()) if ok else math.nan
            out[f"{name}_max"] = float(v.max()) if ok else math.nan
        return out

    def trivial_multipliers(self, tol: float = 1e-6) -> int:
        """Number of multipliers within ``tol`` of 1."""
        if self.multipliers is None:
            return 0
        return int(np.sum(np.abs(self.multipliers - 1.0) < tol))

    def to_dict(self, orbit: bool = False) -> dict:
        """Plain dict for JSON (multipliers as [re, im] pairs, largest modulus first)."""
        d = {"analyzer": self.analyzer, "converged": bool(self.converged),
             "reason": self.reason, "period": self.period, "frequency": self.frequency}
        if self.multipliers is not None:
            mu = self.multipliers[np.argsort(-np.abs(self.multipliers))]
            d["multipliers"] = [[float(z.real), float(z.imag)] for z in mu]
            d["trivial_multipliers"] = self.trivial_multipliers()
        else:
            d["multipliers"] = None
        d.update(self.extrema())
        d["diagnostics"] = self.diagnostics
        d["params"] = self.params
        d["options"] = self.options
        d["units"] = "dimensionless (MODEL.md section 3)"
        if orbit:
            d["orbit"] = {"t": self.orbit_t, "w1": self.orbit_w1, "w2": self.orbit_w2}
        return d

    def to_json(self, orbit: bool = False) -> str:
        from fmu_drill.jsonutil import json_clean

        return json.dumps(json_clean(self.to_dict(orbit)), allow_nan=False)

    def write_json(self, path, orbit: bool = True) -> None:
        with open(path, "w") as f:
            f.write(self.to_json(orbit))

    def plot(self, path) -> None:
        """Orbit in the (w1, w2) plane with the zones, time series and multipliers (PNG)."""
        from fmu_drill.plotting import plot_analysis

        plot_analysis(self, path)


def failure(analyzer: str, reason: str, problem=None, **diagnostics) -> AnalysisResult:
    """A result that says why the method found no orbit."""
    r = AnalysisResult(analyzer=analyzer, converged=False, reason=reason,
                       diagnostics=diagnostics)
    if problem is not None:
        r.params, r.options = problem.describe()
    return r
