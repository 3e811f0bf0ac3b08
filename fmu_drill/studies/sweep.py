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

Modules: :mod:`.sweep_points` (grid axes, list files, the point set), :mod:`.sweep_models`
(the spec and one point), :mod:`.sweep_file` (the file and resume), :mod:`.sweep_dask` (the
dask runner); this one runs a sweep (:func:`run_sweep`) and re-exports their public names.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from ..errors import ParameterError
from .sweep_dask import (  # noqa: F401 - the sweep's public API lives here too
    M_MMAP_THRESHOLD,
    MMAP_THRESHOLD,
    check_workers,
    code_digest,
    connect,
    dask_results,
    mmap_served,
    prepare_worker,
    resume_worker,
    tune_allocator,
    worker_code,
)
from .sweep_file import (  # noqa: F401
    FORMAT,
    Writer,
    comparable,
    first_error,
    header,
    iter_lines,
    load_sweep,
    locked,
    prepare_output,
    read_records,
)
from .sweep_models import (  # noqa: F401
    AXIAL_BASE,
    AXIAL_NAMES,
    COSIM_RUN,
    COUPLED_RUN,
    DEFAULT_PRESET,
    DEFAULT_T_END,
    DIM_NAMES,
    MODELS,
    RESERVED,
    RPM,
    SI_ALIASES,
    SI_NAMES,
    TOPDRIVE_PREFIX,
    VOLATILE,
    SweepSpec,
    check_points,
    evaluate,
    run_point,
    si_params,
    warm,
)
from .sweep_points import (  # noqa: F401
    GridAxis,
    PointSet,
    build_points,
    max_points,
    parse_grid,
    read_list,
)
from .sweep_pool import pool_results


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


def run_sweep(spec: SweepSpec, points: Sequence[dict], out: str | Path, *,
              workers: int | None = None, scheduler: str | None = None, client=None,
              resume: bool = False, progress: bool = True,
              tune_workers: bool = True) -> SweepSummary:
    """Run every point not yet in ``out`` and append each result as it finishes.

    points: a :class:`~.sweep_points.PointSet` (:func:`build_points`) or any sequence of
    dicts; workers: local process pool size (default: all cores; 1 runs in this process; the
    pool has at most one worker per point to run); scheduler: a dask.distributed address (or
    pass a ``client``); tune_workers: set each dask worker's allocator for numpy temporaries
    first (:func:`tune_allocator`) and pause its statistical profiler until the sweep ends
    (:func:`prepare_worker`, :func:`resume_worker`). Every check is made before the first
    point runs (names, output file and its lock, scheduler). ``workers`` in the summary is
    the number of processes that ran points (0 when none was left)."""
    t0 = time.perf_counter()
    if not isinstance(points, Sequence):  # an iterable of dicts (a generator, say)
        points = [dict(p) for p in points]
    check_points(spec, points)
    if workers is not None and (int(workers) != workers or not 1 <= workers <= 1024):
        raise ParameterError("--workers", workers, "an integer in [1, 1024]")
    head = header(spec, points)
    out = Path(out)
    with ExitStack() as stack:
        lock = stack.enter_context(locked(out))
        done = prepare_output(out, head, points, resume)
        failed = done.failed
        ntodo = len(points) - len(done)
        todo = (i for i in range(len(points)) if i not in done)
        if scheduler is not None and client is None:
            client = connect(scheduler)
            stack.callback(client.close)
        if client is not None:
            check_workers(client, scheduler)
        if spec.model == "cosim" and ntodo:
            from ..cosim.system import fmu_dir

            spec = _with_fmus(spec, str(fmu_dir(spec.fmus)))  # build once, before the points
        writer = Writer(out, None if out.stat().st_size else head)
        stack.callback(writer.close)
        if client is not None:
            nworkers = len(client.scheduler_info().get("workers", {})) or "dask"
            results = dask_results(client, spec, points, todo, ntodo, stack, tune_workers)
        else:
            results, nworkers = pool_results(spec, points, todo, ntodo,
                                             workers or os.cpu_count() or 1, stack, (lock,))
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
    return SweepSummary(str(out), head["id"], len(points), len(done), ntodo, failed,
                        nworkers, time.perf_counter() - t0)


def _with_fmus(spec: SweepSpec, fmus: str) -> SweepSpec:
    return SweepSpec(spec.model, spec.preset, spec.t_end, spec.analyzer, spec.fixed, fmus)
