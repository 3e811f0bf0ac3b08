"""What one sweep point runs: the sweep's definition (:class:`SweepSpec`: model, preset, fixed
settings, the valid parameter names) and the pure, picklable task :func:`run_point` that
evaluates one point of the axial, coupled or co-simulated model (docs/studies.md)."""

from __future__ import annotations

import functools
import json
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..jsonutil import json_clean as clean
from ..numerics import budget
from . import sweep_values

MODELS = ("axial", "coupled", "cosim")
# outputs that depend on the machine, not on the point (left out when comparing runs)
VOLATILE = frozenset({"elapsed", "wall_time", "real_time_factor"})
RESERVED = ("index", "params", "error", "elapsed")

AXIAL_NAMES = ("tau", "lambda", "v0", "method", "h", "eps", "eta", "tau_s", "t_end", "w1_0",
               "settle", "constraint")
AXIAL_BASE = {"tau": 4.5, "lambda": 10.0, "v0": 1.0}  # the paper's Figs 4, 7, 8
DIM_NAMES = ("n", "psi", "lambda", "beta", "omega0", "v0")
SI_NAMES = ("a", "n", "eps", "zeta", "sigma", "l", "mu", "gamma", "I", "M", "C", "W0",
            "Omega0")
SI_ALIASES = {"rpm": "Omega0", "wob": "W0"}  # surface speed [rev/min], weight on bit [N]
COUPLED_RUN = ("t_end", "h", "method", "frozen", "settle")
COSIM_RUN = ("controller", "t_end", "step", "algorithm", "settle")
TOPDRIVE_PREFIX = "topdrive."
DEFAULT_PRESET = {"coupled": "anti-resonance", "cosim": "field"}
DEFAULT_T_END = {"axial": 400.0, "coupled": 300.0, "cosim": 20.0}
RPM = sweep_values.RPM  # rad/s per rev/min


# -- the sweep's definition ---------------------------------------------------------------------
@dataclass(frozen=True)
class SweepSpec:
    """What every point shares. model: axial, coupled or cosim; preset: base parameters
    (coupled: default anti-resonance; cosim: an SI preset, default field); t_end: default end
    time (axial/coupled dimensionless, cosim in s); analyzer: analyzer per point (axial: any
    axial analyzer; coupled: coupled-floquet); fixed: settings of every point (name, value)
    pairs, overridden by a point's own; fmus: folder of the built FMUs (cosim; not part of the
    sweep's identity)."""

    model: str
    preset: str | None = None
    t_end: float | None = None
    analyzer: str | None = None
    fixed: tuple = ()
    fmus: str | None = field(default=None, compare=False)

    def __post_init__(self):
        if self.model not in MODELS:
            raise ParameterError("model", self.model, "one of " + ", ".join(MODELS))
        if self.model == "axial" and self.preset:
            raise ParameterError("--preset", self.preset, "not given for the axial model "
                                 "(its parameters are tau, lambda, v0)")
        if self.preset is None and self.model in DEFAULT_PRESET:
            object.__setattr__(self, "preset", DEFAULT_PRESET[self.model])
        if self.t_end is not None:
            t = float(self.t_end)
            if not (math.isfinite(t) and 0.0 < t <= 1e7):
                raise ParameterError("--t-end", self.t_end, "in (0, 1e7]")
            object.__setattr__(self, "t_end", t)
        object.__setattr__(self, "fixed", tuple(sorted(dict(self.fixed).items())))
        if self.analyzer is not None:
            _check_analyzer(self.model, self.analyzer)
        if self.model != "axial":
            kind = self.preset_kind()
            if self.model == "cosim" and kind != "si":
                raise ParameterError("--preset", self.preset,
                                     "an SI preset for cosim (e.g. field)")
        self.check_names(dict(self.fixed))
        kind = self.preset_kind() if self.model != "axial" else ""
        if self.t_end is not None:
            sweep_values.table(self.model, kind)["t_end"].full("--t-end", self.t_end)
        sweep_values.check_fixed(self.model, kind, dict(self.fixed))

    def preset_kind(self) -> str:
        return _preset_kind(self.preset)

    def valid_names(self) -> tuple[str, ...]:
        return _valid_names(self.model, self.preset)

    def check_names(self, params: dict, where: str = "parameter") -> None:
        valid = self.valid_names()
        for name in params:
            if name not in valid:
                extra = f" for preset {self.preset}" if self.model != "axial" else ""
                raise ParameterError(where, name, f"a parameter of the {self.model} model"
                                     f"{extra}: one of {', '.join(valid)}")
        for alias, target in SI_ALIASES.items():
            if alias in params and target in params:
                raise ParameterError(where, alias, f"given without {target} (the same "
                                     "parameter twice)")

    def identity(self) -> dict:
        return {"model": self.model, "preset": self.preset, "t_end": self.t_end,
                "analyzer": self.analyzer, "fixed": dict(self.fixed)}


@functools.lru_cache(maxsize=32)
def _preset_kind(preset: str) -> str:
    from ..physics.coupled import preset_info

    return str(preset_info(preset).get("preset", {}).get("kind", "dimensionless"))


@functools.lru_cache(maxsize=32)
def _valid_names(model: str, preset: str | None) -> tuple[str, ...]:
    if model == "axial":
        return AXIAL_NAMES
    if model == "coupled":
        if _preset_kind(preset) == "si":
            return SI_NAMES + tuple(SI_ALIASES) + COUPLED_RUN
        return DIM_NAMES + COUPLED_RUN
    from ..physics.topdrive import TopDriveParams

    td = tuple(TOPDRIVE_PREFIX + f for f in TopDriveParams.__dataclass_fields__
               if f != "controller")
    return SI_NAMES + tuple(SI_ALIASES) + COSIM_RUN + td


def _check_analyzer(model: str, name: str) -> None:
    from fmu_drill_analyzers.manager import analyzers

    known = [n for n in analyzers() if (n == "coupled-floquet") == (model == "coupled")]
    if model == "cosim" or name not in known:
        allowed = ("one of " + ", ".join(known)) if model != "cosim" else \
            "not given for cosim (no analyzer takes a co-simulation point)"
        raise ParameterError("--analyzer", name, allowed)


def check_points(spec: SweepSpec, points: Iterable[dict]) -> None:
    """Every name of every point is a parameter of the model, and every value of the kind
    it needs (a number, a known choice: :mod:`.sweep_values`), before any work starts."""
    fixed = dict(spec.fixed)
    keys = points.key_sets() if hasattr(points, "key_sets") else enumerate(points)
    for k, p in keys:  # a PointSet: one point per list row (the grid adds the same names)
        spec.check_names({**fixed, **dict.fromkeys(p)},
                         "parameter" if k == 0 else f"parameter (point {k})")
    kind = spec.preset_kind() if spec.model != "axial" else ""
    if hasattr(points, "axes"):  # a PointSet: its axes and its list rows
        groups = [("--grid", {a.name: a.values for a in points.axes}), ("--list", {})]
        rows = [] if points.rows == ({},) else points.rows
    else:
        groups, rows = [("parameter", {})], points
    for row in rows:
        for name, v in row.items():
            groups[-1][1].setdefault(name, []).append(v)
    for where, values in groups:
        sweep_values.check_kinds(spec.model, kind, values, where)


# -- one point ------------------------------------------------------------------------------------
def run_point(spec: SweepSpec, index: int, params: dict) -> dict:
    """Evaluate one point; never raises: a failure is a record with ``error`` set."""
    t0 = time.perf_counter()
    try:
        out = evaluate(spec, params)
        rec = {"index": index, "params": params, "error": None}
        rec.update({k: v for k, v in out.items() if k not in RESERVED})
    except Exception as exc:  # noqa: BLE001 - recorded; the sweep goes on
        msg = str(exc).splitlines()[0] if str(exc) else ""
        rec = {"index": index, "params": params, "error": f"{type(exc).__name__}: {msg}"}
    rec["elapsed"] = time.perf_counter() - t0
    rec = clean(rec)
    try:
        json.dumps(rec, allow_nan=False)
    except (TypeError, ValueError) as exc:  # an output JSON cannot hold: record that
        rec = {"index": index, "params": clean(params),
               "error": f"{type(exc).__name__}: an output is not JSON ({exc})",
               "elapsed": rec["elapsed"]}
    return rec


def evaluate(spec: SweepSpec, params: dict) -> dict:
    """The outputs of one point (raises on failure)."""
    merged = {**dict(spec.fixed), **params}
    if spec.model == "axial":
        return _axial(spec, merged)
    if spec.model == "coupled":
        return _coupled(spec, merged)
    return _cosim(spec, merged)


def _axial(spec: SweepSpec, q: dict) -> dict:
    from ..physics.axial import AxialParams, MethodOptions

    b = {**AXIAL_BASE, **q}
    params = AxialParams(b["tau"], b["lambda"], b["v0"])
    kw = {k: b[k] for k in ("method", "h", "eps", "eta", "tau_s") if k in b}
    if spec.analyzer:
        from fmu_drill_analyzers.manager import analyze
        from fmu_drill_analyzers.problem import AxialProblem

        if kw.get("method") is None and spec.analyzer == "fdm":
            kw.setdefault("method", "smooth")
            kw.setdefault("eps", 100.0)
        prob = AxialProblem(params, MethodOptions(**kw), bool(b.get("constraint", True)))
        res = analyze(spec.analyzer, prob)
        out = {k: v for k, v in res.to_dict().items() if k not in ("params", "options")}
        mu = res.multipliers
        if mu is not None and len(mu):
            mod = np.sort(np.abs(np.asarray(mu)))[::-1]
            nontriv = mod[np.abs(mod - 1.0) > 1e-6] if res.trivial_multipliers() else mod
            out["max_multiplier"] = float(nontriv[0]) if nontriv.size else math.nan
        return out
    from ..numerics.integrators import AxialIntegrator, check_work, default_keep_nodes

    t_end = float(b.get("t_end", spec.t_end or DEFAULT_T_END["axial"]))
    if not 0.0 < t_end <= 1e7:
        raise ParameterError("t_end", t_end, "in (0, 1e7]")
    opts = MethodOptions(**kw)
    check_work(params, opts, t_end)
    # the record keeps a trailing window, as `axial simulate` does: memory is bounded for
    # any t_end (the default runs, t_end 400, are shorter than the window)
    integ = AxialIntegrator(params, opts, w1_0=b.get("w1_0"), keep=budget.KEEP_TIME,
                            keep_nodes=default_keep_nodes())
    integ.advance(t_end)
    tr = integ.trajectory()
    from ..numerics.measure import measure

    m = measure(tr, settle=float(b.get("settle", 0.5)))
    out = m.to_dict()
    out.update({"t_end": float(tr.t[-1]), "events": int(len(tr.events) + integ.dropped_events),
                "steps": integ.steps, "invariant_drift": abs(integ.invariant() - integ.invariant0),
                "wall_time": integ.wall_time, "units": "dimensionless",
                "kept": dict(tr.window, events=int(len(tr.events)))})
    return out


@functools.lru_cache(maxsize=16)
def _preset(name: str):
    from ..physics.coupled import load_preset, preset_info

    return load_preset(name), dict(preset_info(name).get("run", {}))


def si_params(base, q: dict):
    """SIParams from a base set and a point's SI values (rpm [rev/min] -> Omega0, wob [N] ->
    W0)."""
    from ..physics.coupled import SIParams

    f = base.to_dict()
    for k in SI_NAMES:
        if k in q:
            f[k] = q[k]
    if "rpm" in q:
        f["Omega0"] = float(q["rpm"]) * RPM
    if "wob" in q:
        f["W0"] = float(q["wob"])
    return SIParams(**f)


def _coupled(spec: SweepSpec, q: dict) -> dict:
    from ..numerics.coupled_integrator import CoupledOptions, default_keep_nodes, simulate
    from ..numerics.metrics import coupled_metrics
    from ..physics.coupled import DimParams, SIParams

    base, run = _preset(spec.preset)
    si = None
    if isinstance(base, SIParams):
        si = si_params(base, q)
        p = si.to_dimensionless()
    else:
        f = base.to_dict()
        f.update({("lambda_" if k == "lambda" else k): q[k] for k in DIM_NAMES if k in q})
        p = DimParams(**f)
    t_end = float(q.get("t_end", spec.t_end or run.get("t_end", DEFAULT_T_END["coupled"])))
    opts = CoupledOptions(method=q.get("method", "filippov"), h=q.get("h"),
                          frozen=bool(q.get("frozen", False)))
    settle = float(q.get("settle", 0.5))
    if not 0.0 <= settle <= 0.95:
        raise ParameterError("settle", settle, "in [0, 0.95]")
    tr = simulate(p, opts, t_end, keep=budget.KEEP_TIME, keep_nodes=default_keep_nodes())
    m = coupled_metrics(tr, settle=settle, si=si)
    out = m.to_dict()
    dim = p.to_dict()
    dim["lambda"] = dim.pop("lambda_")
    out.update({"dimensionless": dim, "tau_n0": p.tau_n0, "h": tr.options["h"],
                "steps": tr.steps,
                "events": int(len(tr.events) + tr.window.get("dropped_events", 0)),
                "wall_time": tr.wall_time, "kept": dict(tr.window, events=len(tr.events))})
    if si is not None:
        out.update({"rpm": si.Omega0 / RPM, "wob": si.W0, "V0": si.V0, "T0": si.T0})
    if spec.analyzer:
        from fmu_drill_analyzers.manager import analyze

        res = analyze(spec.analyzer, None, guess=tr)
        a = {k: v for k, v in res.to_dict().items() if k not in ("params", "options")}
        mu = res.multipliers
        if mu is not None and len(mu):
            mod = np.sort(np.abs(np.asarray(mu)))[::-1]
            a["max_multiplier"] = float(mod[np.abs(mod - 1.0) > 1e-3][0]) \
                if np.any(np.abs(mod - 1.0) > 1e-3) else math.nan
        if isinstance(a.get("multipliers"), list):
            a["multipliers"] = a["multipliers"][:8]  # the largest (the rest are ~0)
        out["analysis"] = a
    return out


def _cosim(spec: SweepSpec, q: dict) -> dict:
    from ..cosim.system import cosimulate, metrics

    base, _ = _preset(spec.preset)
    si = si_params(base, q)
    td = {k[len(TOPDRIVE_PREFIX):]: float(v) for k, v in q.items()
          if k.startswith(TOPDRIVE_PREFIX)}
    t_end = float(q.get("t_end", spec.t_end or DEFAULT_T_END["cosim"]))
    settle = float(q.get("settle", 0.5))
    if not 0.0 <= settle <= 0.95:
        raise ParameterError("settle", settle, "in [0, 0.95]")
    res, summary = cosimulate(controller=str(q.get("controller", "softspeed")), preset=None,
                            t_end=t_end, step=float(q.get("step", 1e-3)),
                            algorithm=str(q.get("algorithm", "gauss-seidel")), fmus=spec.fmus,
                            drillbit={k: getattr(si, k) for k in SI_NAMES}, topdrive=td or None,
                            keep=budget.COSIM_KEEP)
    if settle != 0.5:  # the metrics over the last 1 - settle of the run
        summary.update(metrics(res, si.a, settle))
    summary.pop("preset", None)
    summary.update({"rpm": si.Omega0 / RPM, "wob": si.W0})
    return summary


def warm(spec: SweepSpec) -> None:
    """Load the compiled kernels (numba cache) in this process: a tiny run of the model."""
    try:
        if spec.model == "axial":
            from ..numerics.integrators import AxialIntegrator
            from ..physics.axial import AxialParams

            AxialIntegrator(AxialParams(**{"tau": 4.5, "lambda_": 10.0, "v0": 1.0})).advance(1.0)
        elif spec.model == "coupled":
            from ..numerics.coupled_integrator import simulate
            from ..physics.coupled import as_dimensionless

            base, _ = _preset(spec.preset)
            simulate(as_dimensionless(base), None, 1.0)
            from ..numerics import metrics  # noqa: F401 - import it too
    except Exception:  # noqa: BLE001 - a bad base shows in the points themselves
        pass


