"""Parameter sweeps over any model, streamed to a resumable JSON-lines file.

A sweep is a :class:`SweepSpec` (the model, its base parameters and fixed settings) and a list
of points (dicts of parameter values: a grid, a list, or both). Each point is a pure function
of the spec and its parameters (:func:`run_point`, a picklable task), evaluated on a local
process pool or on a dask.distributed cluster; every finished point is written at once, as
one JSON line, flushed and fsynced, so a killed sweep resumes without losing or repeating a
finished point.

Models (parameter names: :meth:`SweepSpec.valid_names`):

* ``axial``: the decoupled axial equation (27)-(28), :class:`AxialIntegrator` + the measures
  (period, extrema, sliding fraction, boundedness); with ``analyzer`` (shooting, floquet,
  dfm, fdm) the analyzer's result instead;
* ``coupled``: the coupled model (8)-(11) from a preset, dimensionless or SI (the preset's
  kind), with the metrics and the regime label of MODEL.md section 7; analyzer
  ``coupled-floquet`` adds the Floquet multipliers of the simulated orbit;
* ``cosim``: the co-simulated system (DrillBit + TopDrive FMUs, built once before the sweep),
  one co-simulation per point, with its metrics.

File format (one JSON object per line; docs/studies.md):

* line 1, the header: ``{"fmu_drill_sweep": 1, "id": ..., "model": ..., "spec": {...},
  "names": [...], "points": N, "points_hash": ...}``; ``id`` hashes model, spec and points,
  and a resume against a file of another sweep is refused;
* one line per finished point, in completion order: ``{"index": i, "params": {...},
  "error": null, <every output>, "elapsed": seconds}``; a point that raised has ``error``
  (``"ExceptionType: message"``) and no outputs. Non-finite numbers are written as null.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..jsonutil import json_clean as clean

FORMAT = 1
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
RPM = 2.0 * math.pi / 60.0  # rad/s per rev/min


# -- points -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GridAxis:
    """One axis of a grid: a parameter name and its values."""

    name: str
    values: tuple
    spacing: str = "linear"  # linear, log or list


def parse_grid(text: str) -> GridAxis:
    """``NAME=START:STOP:N`` (linear), ``NAME=START:STOP:N:log`` (geometric), ``NAME=V`` or
    ``NAME=V1,V2,...`` (the values as given; numbers or words)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise ParameterError("--grid", text, "NAME=START:STOP:N, NAME=START:STOP:N:log, "
                             "NAME=VALUE or NAME=V1,V2,...")
    if ":" not in spec:
        vals = tuple(_scalar(v.strip()) for v in spec.split(","))
        if any(v == "" for v in vals):
            raise ParameterError(f"--grid {name}", spec, "a comma-separated list of values")
        return GridAxis(name, vals, "list")
    parts = [s.strip() for s in spec.split(":")]
    spacing = "linear"
    if len(parts) == 4 and parts[3].lower() in ("log", "lin", "linear"):
        spacing = "log" if parts[3].lower() == "log" else "linear"
        parts = parts[:3]
    if len(parts) != 3:
        raise ParameterError(f"--grid {name}", spec, "START:STOP:N or START:STOP:N:log")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(f"--grid {name}", spec, "START:STOP:N with numbers START < STOP"
                             ) from None
    try:
        n = int(parts[2])
    except ValueError:
        raise ParameterError(f"--grid {name} N", parts[2], "an integer >= 1") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"--grid {name}", spec, "finite START and STOP")
    if n < 1:
        raise ParameterError(f"--grid {name} N", n, "an integer >= 1")
    if n == 1:
        if a != b:
            raise ParameterError(f"--grid {name}", spec, "START = STOP when N = 1 (one value)")
        return GridAxis(name, (a,), spacing)
    if b < a:
        raise ParameterError(f"--grid {name}", spec, "START < STOP (the range is reversed)")
    if b == a:
        raise ParameterError(f"--grid {name}", spec, "START < STOP (the range is empty)")
    if spacing == "log":
        if a <= 0:
            raise ParameterError(f"--grid {name}", spec, "START > 0 for log spacing")
        vals = np.geomspace(a, b, n)
    else:
        vals = np.linspace(a, b, n)
    return GridAxis(name, tuple(float(v) for v in vals), spacing)


def _scalar(s: str):
    """A number if the text is one (int if integral in form), else the text."""
    low = s.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def read_list(path: str | Path) -> list[dict]:
    """Points from a file: JSON lines (one object per line; ``.json`` may hold one list) or
    CSV with a header row of parameter names (``.csv``)."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("--list", str(path), "an existing .jsonl, .json or .csv file")
    text = path.read_text()
    rows: list[dict] = []
    if path.suffix.lower() == ".csv":
        reader = csv.DictReader(text.splitlines())
        if not reader.fieldnames:
            raise ParameterError("--list", str(path), "a CSV file with a header row of names")
        for k, row in enumerate(reader, start=2):
            if None in row or any(v is None for v in row.values()):
                raise ParameterError(f"--list {path.name} line {k}", row,
                                     "as many fields as the header")
            rows.append({n.strip(): _scalar(v.strip()) for n, v in row.items()})
    else:
        stripped = text.strip()
        if stripped.startswith("["):
            try:
                data = json.loads(stripped)
            except json.JSONDecodeError as exc:
                raise ParameterError("--list", str(path), f"valid JSON ({exc})") from None
            items = list(enumerate(data, start=1))
        else:
            items = []
            for k, line in enumerate(text.splitlines(), start=1):
                if line.strip():
                    try:
                        items.append((k, json.loads(line)))
                    except json.JSONDecodeError as exc:
                        raise ParameterError(f"--list {path.name} line {k}", line[:60],
                                             f"one JSON object ({exc.msg})") from None
        for k, obj in items:
            if not isinstance(obj, dict) or not obj:
                raise ParameterError(f"--list {path.name} line {k}", obj,
                                     "a JSON object of parameter values")
            rows.append(obj)
    if not rows:
        raise ParameterError("--list", str(path), "a file with at least one point")
    return rows


def build_points(axes: Sequence[GridAxis] = (), rows: Sequence[dict] | None = None
                 ) -> list[dict]:
    """The Cartesian product of the grid axes (first axis slowest), times the list rows."""
    names = [a.name for a in axes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ParameterError("--grid", sorted(dup)[0], "given once")
    grid = [dict(zip(names, vals, strict=True))
            for vals in itertools.product(*(a.values for a in axes))] if axes else [{}]
    rows = list(rows) if rows else [{}]
    clash = set(names) & set().union(*(r.keys() for r in rows))
    if clash:
        raise ParameterError("--grid", sorted(clash)[0], "not also a column of --list")
    points = [{**r, **g} for r in rows for g in grid]
    if points == [{}]:
        raise ParameterError("sweep", "no points", "at least one --grid or a --list")
    return points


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
    """Every name of every point is a parameter of the model (before any work starts)."""
    fixed = dict(spec.fixed)
    for k, p in enumerate(points):
        spec.check_names({**fixed, **p}, "parameter" if k == 0 else f"parameter (point {k})")


def _canonical(obj) -> str:
    return json.dumps(clean(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def header(spec: SweepSpec, points: Sequence[dict]) -> dict:
    """The file's first line: identifies the sweep (model, spec, points)."""
    ph = hashlib.sha256(_canonical(points).encode()).hexdigest()[:16]
    ident = spec.identity()
    sid = hashlib.sha256(_canonical({"spec": ident, "points": ph}).encode()).hexdigest()[:16]
    names = list(dict.fromkeys(k for p in points for k in p))  # order of first appearance
    return {"fmu_drill_sweep": FORMAT, "id": sid, "model": spec.model, "spec": ident,
            "names": names, "points": len(points), "points_hash": ph}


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
    from ..numerics.integrators import AxialIntegrator

    t_end = float(b.get("t_end", spec.t_end or DEFAULT_T_END["axial"]))
    if not 0.0 < t_end <= 1e7:
        raise ParameterError("t_end", t_end, "in (0, 1e7]")
    integ = AxialIntegrator(params, MethodOptions(**kw), w1_0=b.get("w1_0"))
    integ.advance(t_end)
    tr = integ.trajectory()
    from ..numerics.measure import measure

    m = measure(tr, settle=float(b.get("settle", 0.5)))
    out = m.to_dict()
    out.update({"t_end": float(tr.t[-1]), "events": int(len(tr.events)), "steps": integ.steps,
                "invariant_drift": abs(integ.invariant() - integ.invariant0),
                "wall_time": integ.wall_time, "units": "dimensionless"})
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
    from ..numerics.coupled_integrator import CoupledOptions, simulate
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
    tr = simulate(p, opts, t_end)
    m = coupled_metrics(tr, settle=settle, si=si)
    out = m.to_dict()
    dim = p.to_dict()
    dim["lambda"] = dim.pop("lambda_")
    out.update({"dimensionless": dim, "tau_n0": p.tau_n0, "h": tr.options["h"],
                "steps": tr.steps, "events": int(len(tr.events)), "wall_time": tr.wall_time})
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
    from ..cosim.system import cosimulate

    base, _ = _preset(spec.preset)
    si = si_params(base, q)
    td = {k[len(TOPDRIVE_PREFIX):]: float(v) for k, v in q.items()
          if k.startswith(TOPDRIVE_PREFIX)}
    t_end = float(q.get("t_end", spec.t_end or DEFAULT_T_END["cosim"]))
    _, summary = cosimulate(controller=str(q.get("controller", "softspeed")), preset=None,
                            t_end=t_end, step=float(q.get("step", 1e-3)),
                            algorithm=str(q.get("algorithm", "gauss-seidel")), fmus=spec.fmus,
                            drillbit={k: getattr(si, k) for k in SI_NAMES}, topdrive=td or None)
    summary.pop("preset", None)
    summary.update({"rpm": si.Omega0 / RPM, "wob": si.W0})
    return summary


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Hash of the fmu_drill and analyzers sources this process runs (workers must match)."""
    import fmu_drill_analyzers

    import fmu_drill

    h = hashlib.sha256()
    for pkg in (fmu_drill, fmu_drill_analyzers):
        root = Path(pkg.__file__).resolve().parent
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root.parent)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def worker_code() -> tuple[str, str]:
    """(code digest, fmu_drill folder) of the calling process (run on every dask worker)."""
    import fmu_drill

    return code_digest(), str(Path(fmu_drill.__file__).resolve().parent)


# glibc's mallopt parameter: allocations above this size are served by mmap (and unmapped on
# free). glibc adapts it upwards (up to 32 MiB) as a program frees large blocks, but setting
# MALLOC_TRIM_THRESHOLD_ in the environment, as dask's nanny does for every worker
# (distributed.nanny.pre-spawn-environ), freezes it at 128 KiB: then every numpy temporary
# above 128 KiB (a coupled point makes ~270 of 0.15-3.5 MB) is a fresh mmap whose pages are
# faulted in and zeroed again, +25-45 % CPU per point (docs/studies.md, "Dask overhead").
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 4 << 20  # 4 MiB: above the largest temporary of a point, below glibc's cap


def tune_allocator(threshold: int = MMAP_THRESHOLD) -> bool:
    """Serve blocks below ``threshold`` bytes from the heap in this process (glibc only).

    Run on every dask worker before a sweep (:func:`prepare_worker`). The trim threshold that
    dask sets is kept, so freed memory is still given back to the system. Returns whether the
    setting was applied (False on a C library without ``mallopt``)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        return bool(libc.mallopt(M_MMAP_THRESHOLD, int(threshold)))
    except (OSError, AttributeError):
        return False


def mmap_served(nbytes: int = 1 << 20) -> bool | None:
    """Whether a numpy array of ``nbytes`` is served by its own mmap in this process (glibc's
    mallinfo2 count of mmapped blocks; None where that is not available). A diagnostic of
    :func:`tune_allocator` (tests, benchmarks/bench_sweep.py)."""
    import ctypes
    import ctypes.util

    class Info(ctypes.Structure):
        _fields_ = [(k, ctypes.c_size_t) for k in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    name = ctypes.util.find_library("c")
    try:
        info = ctypes.CDLL(name).mallinfo2
    except (OSError, AttributeError, TypeError):
        return None
    info.restype = Info
    before = info().hblks
    a = np.ones(nbytes // 8)
    grew = info().hblks > before
    del a
    return grew


# dask's statistical profiler: a worker samples its task threads' Python stacks every 10 ms
# (distributed.worker.profile); on compute-bound points it cost ~5 % (docs/studies.md)
_PROFILER = ("profile", "profile-cycle")


def prepare_worker(spec: SweepSpec, dask_worker=None) -> bool:
    """On a dask worker: tune its allocator for numpy temporaries, pause its statistical
    profiler for the sweep (:func:`resume_worker` restarts what this stopped), load the
    kernels."""
    tuned = tune_allocator()
    if dask_worker is not None:
        pc = getattr(dask_worker, "periodic_callbacks", {})
        stopped = [k for k in _PROFILER if k in pc and pc[k].is_running()]
        for k in stopped:
            pc[k].stop()
        paused = getattr(dask_worker, "_fmu_drill_paused", [])
        dask_worker._fmu_drill_paused = paused + stopped
    warm(spec)
    return tuned


def resume_worker(dask_worker=None) -> list[str]:
    """On a dask worker after a sweep: restart the periodic callbacks that
    :func:`prepare_worker` stopped; returns their names."""
    names = list(getattr(dask_worker, "_fmu_drill_paused", []))
    pc = getattr(dask_worker, "periodic_callbacks", {})
    for k in names:
        if k in pc:
            pc[k].start()
    if dask_worker is not None:
        dask_worker._fmu_drill_paused = []
    return names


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


# -- the file -------------------------------------------------------------------------------
def read_records(path: str | Path, repair: bool = False) -> tuple[dict | None, list[dict]]:
    """(header, point records) of a sweep file. A last line cut by a kill (no newline or not
    JSON) is ignored, and removed from the file when ``repair``."""
    path = Path(path)
    data = path.read_bytes()
    if not data:
        return None, []
    lines = data.split(b"\n")
    complete = lines[:-1]  # the part after the last newline is unfinished (or empty)
    keep = len(data) - len(lines[-1])
    recs: list[dict] = []
    head = None
    for k, line in enumerate(complete):
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            if k == len(complete) - 1:  # written partly before a crash: drop it
                keep -= len(line) + 1
                break
            raise ParameterError("sweep file", f"{path} line {k + 1}", "one JSON object per "
                                 "line (the file is damaged)") from None
        if k == 0:
            head = obj
        else:
            recs.append(obj)
    if repair and keep < len(data):
        with open(path, "r+b") as f:
            f.truncate(keep)
            f.flush()
            os.fsync(f.fileno())
    return head, recs


def load_sweep(path: str | Path) -> tuple[dict, list[dict]]:
    """(header, records sorted by index) of a sweep file."""
    head, recs = read_records(path)
    if not head or head.get("fmu_drill_sweep") != FORMAT:
        raise ParameterError("sweep file", str(path), "a file written by fmu-drill sweep "
                             "(header line with fmu_drill_sweep = 1)")
    return head, sorted(recs, key=lambda r: r["index"])


def comparable(rec: dict) -> dict:
    """A record without its machine-dependent entries (timings)."""
    return {k: v for k, v in rec.items() if k not in VOLATILE}


def prepare_output(path: str | Path, head: dict, points: Sequence[dict], resume: bool
                   ) -> dict[int, dict]:
    """Check the output file before any work; return the finished records (by index).

    Without ``resume`` an existing file is refused; with it, the file must hold the same
    sweep (same id) and its records the same params as the points."""
    path = Path(path)
    if path.exists() and path.stat().st_size > 0:
        if not resume:
            raise ParameterError("--out", str(path), "a new file (it exists: add --resume to "
                                 "continue that sweep, or remove it)")
        old, recs = read_records(path, repair=False)
        if not old or old.get("fmu_drill_sweep") != FORMAT:
            raise ParameterError("--resume", str(path), "a file written by fmu-drill sweep")
        if old.get("id") != head["id"]:
            diff = [k for k in ("model", "spec", "points_hash") if old.get(k) != head.get(k)]
            raise ParameterError("--resume", str(path), "a file of this sweep (it holds sweep "
                                 f"{old.get('id')}, this is {head['id']}; different "
                                 f"{', '.join(diff) or 'id'})")
        done: dict[int, dict] = {}
        for r in recs:
            i = r.get("index")
            if not isinstance(i, int) or not 0 <= i < len(points) or \
                    r.get("params") != clean(points[i]):
                raise ParameterError("--resume", str(path), f"records of this sweep (record "
                                     f"{i} does not match point {i})")
            done.setdefault(i, r)
        read_records(path, repair=True)  # drop a line cut by the kill
        return done
    if path.parent and not path.parent.exists():
        raise ParameterError("--out", str(path), "a file in an existing folder")
    return {}


class _Writer:
    """Appends one line per record, flushed and fsynced at once."""

    def __init__(self, path: Path, head: dict | None):
        self.f = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        if head is not None:
            self.write(head)

    def write(self, obj: dict) -> None:
        self.f.write(json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()


# -- running ----------------------------------------------------------------------------------
@dataclass
class SweepSummary:
    out: str
    id: str
    points: int
    done_before: int  # finished in an earlier run (resume)
    computed: int
    failed: int  # points with an error (over the whole file)
    workers: int | str
    wall_time: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def connect(address: str, timeout: float = 3.0):
    """A dask.distributed Client on ``address``; unreachable -> ParameterError (one line)."""
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler", address, "usable after installing dask "
                             "(pip install 'fmu-drill[dask]')") from None
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParameterError("--scheduler", address, f"a reachable dask scheduler (tcp://HOST:"
                             f"PORT); connecting failed within {timeout:g} s: {msg}") from None


def run_sweep(spec: SweepSpec, points: Sequence[dict], out: str | Path, *,
              workers: int | None = None, scheduler: str | None = None, client=None,
              resume: bool = False, progress: bool = True,
              tune_workers: bool = True) -> SweepSummary:
    """Run every point not yet in ``out`` and append each result as it finishes.

    workers: local process pool size (default: all cores; 1 runs in this process);
    scheduler: a dask.distributed address (or pass a ``client``); tune_workers: set each dask
    worker's allocator for numpy temporaries first (:func:`tune_allocator`) and pause its
    statistical profiler until the sweep ends (:func:`prepare_worker`, :func:`resume_worker`).
    Every check is made before the first point runs (names, output file, scheduler)."""
    t0 = time.perf_counter()
    points = [dict(p) for p in points]
    check_points(spec, points)
    if workers is not None and (int(workers) != workers or not 1 <= workers <= 1024):
        raise ParameterError("--workers", workers, "an integer in [1, 1024]")
    head = header(spec, points)
    out = Path(out)
    done = prepare_output(out, head, points, resume)
    failed = sum(1 for r in done.values() if r.get("error"))
    todo = [i for i in range(len(points)) if i not in done]
    with ExitStack() as stack:
        if scheduler is not None and client is None:
            client = connect(scheduler)
            stack.callback(client.close)
        if client is not None:
            check_workers(client, scheduler)
        if spec.model == "cosim" and todo:
            from ..cosim.system import fmu_dir

            spec = _with_fmus(spec, str(fmu_dir(spec.fmus)))  # build once, before the points
        fresh = not (out.exists() and out.stat().st_size)
        writer = _Writer(out, head if fresh else None)
        stack.callback(writer.close)
        if client is not None:
            nworkers = len(client.scheduler_info().get("workers", {})) or "dask"
            results = _dask_results(client, spec, points, todo, stack, tune_workers)
        else:
            nworkers = workers or os.cpu_count() or 1
            results = _local_results(spec, points, todo, nworkers, stack)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = stack.enter_context(tqdm(total=len(points), initial=len(done),
                                           desc=f"sweep {spec.model}", unit="pt",
                                           dynamic_ncols=True))
        for rec in results:
            writer.write(rec)
            failed += bool(rec.get("error"))
            if bar is not None:
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed)
    return SweepSummary(str(out), head["id"], len(points), len(done), len(todo), failed,
                        nworkers, time.perf_counter() - t0)


def check_workers(client, address=None) -> None:
    """Every dask worker runs this very fmu_drill source (else its results could differ)."""
    mine = code_digest()
    try:
        theirs = client.run(worker_code)
    except Exception as exc:  # noqa: BLE001 - workers without fmu_drill, etc.
        raise ParameterError("--scheduler", address or "client", "a cluster whose workers can "
                             f"import fmu_drill ({type(exc).__name__}: {exc})") from None
    if not theirs:
        raise ParameterError("--scheduler", address or "client", "a cluster with at least "
                             "one worker (it has none)")
    bad = {w: v for w, v in theirs.items() if v[0] != mine}
    if bad:
        w, (dig, where) = next(iter(bad.items()))
        raise ParameterError("--scheduler", address or "client", f"workers running this "
                             f"fmu_drill source (digest {mine}); worker {w} runs {dig} from "
                             f"{where}")


def _with_fmus(spec: SweepSpec, fmus: str) -> SweepSpec:
    return SweepSpec(spec.model, spec.preset, spec.t_end, spec.analyzer, spec.fixed, fmus)


def _local_results(spec, points, todo, nworkers, stack: ExitStack) -> Iterator[dict]:
    """Results in completion order; the pool is started (forked) here, before any thread of
    the progress bar exists."""
    if not todo:
        return iter(())
    if nworkers == 1 or len(todo) == 1:
        return (run_point(spec, i, points[i]) for i in todo)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    warm(spec)  # the compiled kernels are inherited by the forked workers
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    ex = stack.enter_context(ProcessPoolExecutor(max_workers=min(nworkers, len(todo)),
                                                 mp_context=ctx))
    futs = [ex.submit(run_point, spec, i, points[i]) for i in todo]
    stack.callback(lambda: [f.cancel() for f in futs])
    return (f.result() for f in as_completed(futs))


def _dask_results(client, spec, points, todo, stack: ExitStack,
                  tune: bool = True) -> Iterator[dict]:
    if not todo:
        return iter(())
    from distributed import as_completed

    client.run(prepare_worker if tune else warm, spec)  # allocator, profiler, kernels
    if tune:  # the workers' profiler runs again after the sweep, however it ends
        stack.callback(client.run, resume_worker)
    futs = client.map(run_point, [spec] * len(todo), todo, [points[i] for i in todo],
                      pure=False)
    stack.callback(client.cancel, futs)
    # with_results: the client fetches the results of the tasks that finish together in one
    # gather, not one round trip each (each result is still yielded as soon as it is here)
    return (r for _, r in as_completed(futs, loop=client.loop, with_results=True))
