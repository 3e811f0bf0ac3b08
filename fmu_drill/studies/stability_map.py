"""Stability maps of steady drilling over two parameters (issue 17 item 3).

Each point is the certified root set of :meth:`fmu_drill.numerics.stability.LinearDrilling.
roots` at that point: the largest real part, its frequency and the number of roots with
Re s > 0 up to ``fmax`` (NaN where the count is not certified). A map is computed row by row
(one task per value of the vertical parameter, a pure function of the spec: picklable) on a
local process pool (``workers``) or on a dask.distributed scheduler (``scheduler``, through
:func:`fmu_drill.studies.sweep_dask.connect`, as the sweeps). With ``simulate`` [s] every
point is also run in the in-process system from steady drilling and labelled by its regime
(MODEL.md section 7: stick-slip when the bit sticks, bit bouncing when it leaves the rock,
oscillating when the bit speed swings by more than 5 % (SSI > 0.05), else smooth; metrics
over the second half; a bit the string pulls up lifts off the rock: bit bouncing), the
regime map of the same grid.

Parameters (:data:`MAP_PARAMS`): ``rpm`` [rev/min], ``wob`` [N], the bit's SI fields
(``eps``, ``zeta``, ``M``, ``I``, ``C``, ...), ``damping`` and ``axial_damping`` [1/s] (every
section), ``pipe_length`` [m] (the first section) and the top drive's fields (``J``,
``k_soft``, ``f_t``, ``kp_stiff``, ``ki_stiff``, ``k_zt``, ``f_hp``, ``Jc``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import NumericalError, ParameterError
from ..physics.coupled import SIParams
from ..physics.string import StringPreset, as_preset
from ..physics.topdrive import TopDriveParams

BIT_PARAMS = tuple(f for f in SIParams.__dataclass_fields__ if f not in ("W0", "Omega0", "n"))
TD_PARAMS = ("J", "k_soft", "f_t", "kp_stiff", "ki_stiff", "k_zt", "f_hp", "Jc", "tau_max")
MAP_PARAMS = ("rpm", "wob", "damping", "axial_damping", "pipe_length", *BIT_PARAMS,
              *TD_PARAMS)


@dataclass(frozen=True)
class MapSpec:
    """A map: the preset, the loop (controller, family, rotation, hook), the frequency limit
    fmax [Hz], the two parameters x (columns) and y (rows) with their values, and
    ``simulate`` [s] (0: no regime map)."""

    preset: StringPreset
    x: str
    xs: tuple
    y: str
    ys: tuple
    controller: str = "softspeed"
    family: str = "coupled"
    rotation: str | None = None
    hook: str = "load"
    fmax: float = 10.0
    re_min: float = -1.0
    simulate: float = 0.0
    fixed: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "preset", as_preset(self.preset))
        for name in (self.x, self.y, *self.fixed):
            if name not in MAP_PARAMS:
                raise ParameterError("map parameter", name, "one of " + ", ".join(MAP_PARAMS))
        if self.x == self.y:
            raise ParameterError("map parameters", f"{self.x}, {self.y}", "two different "
                                 "parameters")
        for name, vals in ((self.x, self.xs), (self.y, self.ys)):
            if not vals or not all(isinstance(v, int | float) and math.isfinite(v)
                                   for v in vals):
                raise ParameterError(f"map {name}", vals, "finite numbers")
        if not 0.0 <= self.simulate <= 600.0:
            raise ParameterError("simulate", self.simulate, "in [0, 600] s")
        configure(self.preset, {self.x: self.xs[0], self.y: self.ys[0], **self.fixed})


def configure(preset: StringPreset, params: dict) -> tuple[StringPreset, float | None,
                                                            float | None, dict]:
    """(preset, rpm, wob, topdrive overrides) with ``params`` applied (checked: the string's
    and the bit's own validation)."""
    p = preset
    rpm = params.get("rpm")
    wob = params.get("wob")
    bit = {k: v for k, v in params.items() if k in BIT_PARAMS}
    td = {k: v for k, v in params.items() if k in TD_PARAMS}
    secs = list(p.string.sections)
    if "damping" in params:
        secs = [replace(s, damping=params["damping"]) for s in secs]
    if "axial_damping" in params:
        secs = [replace(s, axial_damping=params["axial_damping"]) for s in secs]
    if "pipe_length" in params:
        secs[0] = replace(secs[0], length=params["pipe_length"])
    string = replace(p.string, sections=tuple(secs))
    if bit:
        SIParams(**{**p.bit, "Omega0": 1.0, **bit})  # validates
    p = replace(p, string=string, bit={**p.bit, **bit},
                topdrive={**p.topdrive, **td}, well=None if "pipe_length" in params
                and p.well is not None and p.well.frictionless else p.well)
    if td:
        TopDriveParams(**{k: v for k, v in p.topdrive.items()})
    return p, rpm, wob, td


def point(spec: MapSpec, xv: float, yv: float) -> dict:
    """The root set (and the simulated regime) at one point of the map."""
    from ..numerics.stability import linear_from_preset

    p, rpm, wob, _ = configure(spec.preset, {**spec.fixed, spec.x: xv, spec.y: yv})
    out = {"x": xv, "y": yv, "rmax": math.nan, "freq_hz": math.nan, "count": math.nan,
           "certified": False, "error": None, "regime": None}
    try:
        lin = linear_from_preset(p, spec.controller, rpm, wob, spec.family, spec.rotation,
                                 spec.hook)
        rs = lin.roots(spec.fmax, spec.re_min)
    except ParameterError as exc:  # no steady drilling there
        out["error"] = str(exc)
        return out
    if rs.roots.size:
        out["rmax"] = float(rs.roots[0].real)
        out["freq_hz"] = float(rs.roots[0].imag / (2 * math.pi))
    out["certified"] = rs.certified
    out["count"] = rs.unstable_count if rs.certified else math.nan
    if spec.simulate > 0:
        try:
            out["regime"], out["ssi"] = _regime(p, spec, rpm, wob)
        except (ParameterError, NumericalError) as exc:  # the bit model refused a state
            out["regime"] = "failed"
            out["ssi"] = math.nan
            out["error"] = f"simulation: {exc}"
    return out


def _regime(p, spec: MapSpec, rpm, wob) -> tuple[str, float]:
    from ..numerics.drilling_system import DrillingSystem, drilling_metrics

    sys_ = DrillingSystem.from_preset(p, spec.controller, rpm, wob, hook=spec.hook)
    res = sys_.run(round(spec.simulate / sys_.h) * sys_.h, record_every=10)
    m = drilling_metrics(res, sys_.bit_params.a)
    if m["stick_fraction"] > 0:
        return "stick-slip", m["ssi"]
    if m["bounce_fraction"] > 0:
        return "bit bouncing", m["ssi"]
    return ("oscillating" if m["ssi"] > 0.05 else "smooth"), m["ssi"]


def row(spec: MapSpec, j: int) -> list[dict]:
    """Row j (y = ys[j]) of the map: a task of the pool."""
    return [point(spec, xv, spec.ys[j]) for xv in spec.xs]


def _init_worker(parent: int) -> None:
    """A map worker: Ctrl-C and SIGTERM are the parent's (it terminates the pool); the
    worker ends with its parent (as the sweep's, :func:`.sweep_pool.die_with_parent`)."""
    # the signals first (blocked by the parent since before the fork, so that a SIGTERM
    # meanwhile never runs the command line's handler inherited by the fork; one sent
    # meanwhile acts now); sweep_pool is imported already, in the parent
    from .sweep_pool import die_with_parent, worker_signals

    worker_signals()
    die_with_parent(parent)


def stability_map(spec: MapSpec, workers: int = 1, scheduler: str | None = None) -> dict:
    """The map: arrays (rows y, columns x) rmax [1/s], freq_hz, count, certified, regime and
    the wall time [s]."""
    t0 = time.perf_counter()
    ny = len(spec.ys)
    if scheduler:
        from .sweep_dask import connect

        client = connect(scheduler)
        try:
            rows = client.gather(client.map(row, [spec] * ny, range(ny), pure=False))
        finally:
            client.close()
    elif workers > 1:
        import multiprocessing as mp

        # Pool's exit terminates the workers: Ctrl-C or an error leaves none running. The
        # signals are blocked while it forks them, until each worker's handlers are its own
        from .sweep_pool import signals_blocked

        with signals_blocked():
            pool = mp.get_context("fork").Pool(min(workers, ny), _init_worker, (os.getpid(),))
        with pool:
            res = pool.starmap_async(row, [(spec, j) for j in range(ny)], chunksize=1)
            while not res.ready():  # short waits: Ctrl-C and SIGTERM are seen at once
                res.wait(0.2)
            rows = res.get()
    else:
        rows = [row(spec, j) for j in range(ny)]
    grid = {k: np.array([[pt[k] for pt in r] for r in rows], dtype=object if k in (
        "regime", "error") else float) for k in ("rmax", "freq_hz", "count", "certified",
                                                  "regime", "error")}
    grid["certified"] = grid["certified"].astype(bool)
    return {"x": spec.x, "y": spec.y, "xs": np.array(spec.xs), "ys": np.array(spec.ys),
            **grid, "wall_time": time.perf_counter() - t0, "points": ny * len(spec.xs)}


def map_summary(m: dict) -> dict:
    """JSON-ready summary of a map (the grids as lists)."""
    out = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in m.items()}
    out["uncertified"] = int(np.sum(~m["certified"]))
    out["unstable_points"] = int(np.sum(np.nan_to_num(m["rmax"], nan=-1.0) > 0))
    return out


__all__ = ["MapSpec", "MAP_PARAMS", "configure", "point", "row", "stability_map",
           "map_summary"]
