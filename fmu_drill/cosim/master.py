"""Fixed-step co-simulation master over fmpy's ``FMU2Slave``: Gauss-Seidel or Jacobi coupling,
optional step rejection by rollback and a recorded trajectory, for any FMI 2.0 co-simulation
FMUs (the DrillBit Jacobian check is in :mod:`fmu_drill.cosim.jacobian_check`).

Statuses: every FMI call's status is checked. fmi2OK goes on; fmi2Warning is logged (python
``logging``, logger ``fmu_drill.cosim.master``) and the run goes on; fmi2Discard of a doStep
is a rejected step when rollback is on, else an error; fmi2Error and fmi2Fatal raise
:class:`CosimError` naming the FMU, the call, the time and the FMU's last messages. The FMUs'
own log messages go to the same logger (debug for ok, info for discard, warning, error).

The loop calls the FMI functions of the loaded libraries directly (fmpy's ``_functions``, with
prototypes that take addresses), reads outputs straight into the rows of the record array and
feeds inputs from them, so the master adds almost nothing to the cost of the FMUs
(benchmarks/bench_cosim.py measures it against a bare fmpy loop). Without rollback the steps
run in C (``master_loop.c``, compiled with the C compiler on first use and cached; the same
calls in the same order as the Python loop, which runs instead without a compiler or with
``FMU_DRILL_MASTER_C=0``): any status but fmi2OK hands the step back to Python.

Time of step k is ``t0 + k h`` (no accumulation), as in libcosim, so two masters hand the FMUs
identical communication points.
"""

from __future__ import annotations

import ctypes
import gc
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from ..errors import ParameterError, check_positive, reading
from .interrupt import DeferredSignals

_DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                           ctypes.c_int)
_RW = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                       ctypes.c_void_p)
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
LEVELS = (logging.DEBUG, logging.WARNING, logging.INFO, logging.ERROR, logging.CRITICAL,
          logging.DEBUG)
LOG_KEEP = 1000  # FMU messages kept in Master.log (the newest)
LOG = logging.getLogger(__name__)
LOOP_ENV = "FMU_DRILL_MASTER_C"  # "0": the Python loop
_C_LOOP: list = []  # [the compiled fmu_drill_cosim_steps or None], once per process
_CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetBoolean")


def c_loop():
    """The compiled step loop (master_loop.c), or None (no C compiler, or FMU_DRILL_MASTER_C=0)."""
    if os.environ.get(LOOP_ENV, "1") == "0":
        return None
    if not _C_LOOP:
        fn = None
        try:
            from .build import LOOP_SOURCE, c_library

            lib, why = c_library(LOOP_SOURCE, "loop")
            if lib is None:
                LOG.info("master loop in Python: master_loop.c not compiled (%s)", why)
            else:
                fn = ctypes.CDLL(str(lib)).fmu_drill_cosim_steps
                fn.restype = ctypes.c_int
                P, LL = ctypes.c_void_p, ctypes.c_longlong
                fn.argtypes = [P, ctypes.c_int, P, P, ctypes.c_int, ctypes.c_double,
                               ctypes.c_double, LL, LL, LL, P, LL, P, LL, P]
        except Exception as exc:  # noqa: BLE001 - the Python loop does the same
            LOG.info("master loop in Python: %s: %s", type(exc).__name__, exc)
        _C_LOOP.append(fn)
    return _C_LOOP[0]


class CosimError(RuntimeError):
    """An FMU call failed; the message names the FMU, the call, the time and the FMU's log."""


@dataclass
class FmuSpec:
    """One FMU of the system: instance ``name``, ``path`` of the .fmu, ``start`` values."""

    name: str
    path: str | Path
    start: dict = field(default_factory=dict)


@dataclass
class CosimResult:
    """Recorded co-simulation on the communication grid.

    t [s]: (N,) times; data: {"instance.variable": (N,) values in the variable's unit};
    units: {"instance.variable": unit}; steps: communication steps; rejected: steps redone
    after a rollback; wall_time [s]; algorithm; step [s]; meta (start values, FMU paths);
    kept: what the record keeps of the run (``t_start``, ``t_end``, ``run_start`` [s],
    ``record_every`` (every K-th communication point), ``keep`` [s], ``rows``, ``complete``).
    """

    t: np.ndarray
    data: dict
    units: dict
    steps: int
    rejected: int
    wall_time: float
    algorithm: str
    step: float
    meta: dict = field(default_factory=dict)
    kept: dict = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]

    def save(self, path) -> None:
        import json

        np.savez_compressed(path, t=self.t, **{k.replace(".", "__"): v
                                                for k, v in self.data.items()},
                            meta=np.array(json.dumps({
                                "units": self.units, "steps": self.steps,
                                "rejected": self.rejected, "wall_time": self.wall_time,
                                "algorithm": self.algorithm, "step": self.step,
                                "meta": self.meta, "kept": self.kept})))


class _Fmu:
    """An instantiated FMU with its variables and raw FMI entry points."""

    def __init__(self, spec: FmuSpec, log: list):
        self.name = spec.name
        with reading(spec.path, "an FMI 2.0 FMU", broad=True):
            self.md = read_model_description(str(spec.path))
            self.dir = extract(str(spec.path))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=spec.name)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log = log

        def logger(env, instance, status, category, message):
            text = message.decode(errors="replace") if message else ""
            name = STATUS[status] if 0 <= status < 6 else str(status)
            self.log.append((spec.name, name, text))
            if len(self.log) > 2 * LOG_KEEP:
                del self.log[:-LOG_KEEP]
            LOG.log(LEVELS[status] if 0 <= status < 6 else logging.ERROR, "%s (%s): %s",
                    spec.name, name, text)

        self._logger = fmi2CallbackLoggerTYPE(logger)
        self.slave.instantiate(callbacks=self._make_callbacks(), loggingOn=True)
        f = self.slave._functions
        self.comp = self.slave.component
        addr = ctypes.cast(f["fmi2DoStep"], ctypes.c_void_p).value
        self.do_step = _DOSTEP(addr)
        self.get_real = _RW(ctypes.cast(f["fmi2GetReal"], ctypes.c_void_p).value)
        self.set_real = _RW(ctypes.cast(f["fmi2SetReal"], ctypes.c_void_p).value)
        self.get_bool = _RW(ctypes.cast(f["fmi2GetBoolean"], ctypes.c_void_p).value)

    def _make_callbacks(self):
        cb = fmi2CallbackFunctions()
        cb.logger = self._logger
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        cb.stepFinished = defaultCallbacks.stepFinished
        cb.componentEnvironment = None
        self._callbacks = cb
        return cb

    def vr(self, name: str) -> int:
        if name not in self.vars:
            raise ParameterError(f"{self.name}.{name}", name,
                                 f"a variable of {self.md.modelName}")
        return self.vars[name].valueReference

    def call(self, name: str, *args, t: float | None = None, **kwargs):
        """fmpy's ``FMU2Slave.<name>(*args, **kwargs)``; fmi2Error/fmi2Fatal raise CosimError
        (fmi2Warning: the FMU's message is logged by the callback)."""
        try:
            return getattr(self.slave, name)(*args, **kwargs)
        except FMICallException as exc:
            raise CosimError(self.failure(f"fmi2{name[0].upper()}{name[1:]}", exc.status,
                                          t)) from None

    def failure(self, call: str, st: int, t: float | None) -> str:
        msgs = "; ".join(m for n, s, m in self.log[-8:] if n == self.name and s != "ok")
        when = "" if t is None else f" at t = {t:.9g} s"
        return (f"{self.name}: {call} returned {STATUS[st] if 0 <= st < 6 else st}{when}"
                + (f": {msgs}" if msgs else ""))

    def set_start(self, start: dict) -> None:
        for name, value in start.items():
            v = self.vars.get(name)
            if v is None:
                raise ParameterError(f"{self.name}.{name}", value,
                                     f"a variable of {self.md.modelName}")
            if v.type == "Real":
                self.call("setReal", [v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.call("setInteger", [v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.call("setBoolean", [v.valueReference], [bool(value)])


class Recorder:
    """What a run keeps of its communication points: every ``record_every``-th one inside the
    trailing window of ``keep`` seconds (None: the whole run), collected block by block, so
    its memory is bounded by the window whatever the length of the run."""

    BLOCK = 4096  # rows of the master's working buffer

    def __init__(self, n: int, step: float, t0: float, record_every: int = 1,
                 keep: float | None = None):
        if int(record_every) != record_every or record_every < 1:
            raise ParameterError("record_every", record_every, "an integer >= 1")
        if keep is not None and not (keep > 0 and np.isfinite(keep)):
            raise ParameterError("keep", keep, "a time > 0 s (or None: the whole run)")
        self.n, self.step, self.t0 = n, step, t0
        self.every = int(record_every)
        self.keep = keep
        first = 0 if keep is None else max(0, n - int(np.floor(keep / step + 1e-9)))
        # first kept index: a multiple of record_every, at most the last one (never empty)
        self.first = min(-(-first // self.every) * self.every, n - n % self.every)
        self.rows: list[np.ndarray] = []
        self.brows: list[np.ndarray] = []
        self.index: list[np.ndarray] = []

    def add(self, rec: np.ndarray, brec: np.ndarray, k0: int, count: int) -> None:
        """Rows 0..count-1 of the working buffers are communication points k0..k0+count-1."""
        lo = max(self.first, k0)
        lo += (-lo) % self.every
        if lo >= k0 + count:
            return
        sel = np.arange(lo - k0, count, self.every)
        self.rows.append(rec[sel].copy())
        self.brows.append(brec[sel].copy())
        self.index.append(sel + k0)

    def result(self, ncol: int, nbool: int):
        """(times, real rows, boolean rows, kept) of everything added."""
        idx = np.concatenate(self.index) if self.index else np.zeros(0, dtype=int)
        rec = np.concatenate(self.rows) if self.rows else np.zeros((0, max(ncol, 1)))
        brec = (np.concatenate(self.brows) if self.brows
                else np.zeros((0, max(nbool, 1)), dtype=np.int32))
        t = self.t0 + self.step * idx
        kept = {"t_start": float(t[0]) if t.size else self.t0,
                "t_end": float(t[-1]) if t.size else self.t0, "run_start": self.t0,
                "record_every": self.every, "keep": self.keep, "rows": int(t.size),
                "complete": self.first == 0 and self.every == 1}
        return t, rec, brec, kept


def _addr(fn) -> int:
    """Address of a ctypes function pointer."""
    return ctypes.cast(fn, ctypes.c_void_p).value


def _u32(vrs) -> np.ndarray:
    return np.ascontiguousarray(vrs, dtype=np.uint32)


class Master:
    """Fixed-step master of a system of FMUs.

    fmus: the FMUs; connections: pairs ("src.output", "dst.input") of Real variables;
    algorithm: "gauss-seidel" (each FMU sees the outputs of those before it in ``order`` at the
    end of the step) or "jacobi" (all FMUs see the outputs at the start of the step);
    record: outputs to record (default: every Real and Boolean output).
    """

    def __init__(self, fmus: list[FmuSpec], connections: list[tuple[str, str]],
                 algorithm: str = "gauss-seidel", order: list[str] | None = None,
                 record: list[str] | None = None, t0: float = 0.0):
        if algorithm not in ("gauss-seidel", "jacobi"):
            raise ParameterError("algorithm", algorithm, "'gauss-seidel' or 'jacobi'")
        self.algorithm = algorithm
        self.log: list = []
        self.t0 = float(t0)
        self.fmus = {}
        try:
            for spec in fmus:
                self.fmus[spec.name] = _Fmu(spec, self.log)
            self.order = list(order or self.fmus)
            self._setup(fmus, connections, record)
        except Exception:
            self.close()
            raise

    def _split(self, key: str):
        inst, _, var = key.partition(".")
        if inst not in self.fmus:
            raise ParameterError("connection", key, "'instance.variable' with instance in "
                                 + ", ".join(self.fmus))
        return self.fmus[inst], var

    def _setup(self, specs, connections, record):
        for spec in specs:
            f = self.fmus[spec.name]
            f.call("setupExperiment", startTime=self.t0)
            f.call("enterInitializationMode")
            f.set_start(spec.start)
        conns = [(self._split(a), self._split(b)) for a, b in connections]
        if record is None:
            record = [f"{f.name}.{v.name}" for f in self.fmus.values()
                      for v in f.md.modelVariables
                      if v.causality == "output" and v.type in ("Real", "Boolean")]
        # column layout: per FMU, the connected outputs (grouped by destination) first
        cols: list[str] = []
        self.read = {}
        self.feed = {name: [] for name in self.fmus}
        for f in self.fmus.values():
            start = len(cols)
            for dst in self.fmus.values():
                block = [(src_v, dst_v) for (s, src_v), (d, dst_v) in conns
                         if s is f and d is dst]
                if block:
                    self.feed[dst.name].append((f.name, len(cols), _u32(
                        [dst.vr(dv) for _, dv in block])))
                    cols += [f"{f.name}.{sv}" for sv, _ in block]
            own = [k for k in record if k.startswith(f.name + ".") and k not in cols
                   and f.vars[self._split(k)[1]].type == "Real"]
            cols += own
            self.read[f.name] = (start, _u32([f.vr(k.split(".", 1)[1])
                                              for k in cols[start:]]))
        self.cols = cols
        self.bools = [k for k in record if self._split(k)[0].vars[k.split(".", 1)[1]].type
                      == "Boolean"]
        self.bool_read = {}
        for f in self.fmus.values():
            ks = [k for k in self.bools if k.startswith(f.name + ".")]
            if ks:
                self.bool_read[f.name] = (self.bools.index(ks[0]),
                                          _u32([f.vr(k.split(".", 1)[1]) for k in ks]))
        self.units = {}
        for k in cols + self.bools:
            f, v = self._split(k)
            self.units[k] = f.vars[v].unit or ""
        for f in self.fmus.values():
            f.call("exitInitializationMode", t=self.t0)
        self._check_log("initialization")
        self.t = self.t0

    def _check_log(self, where: str) -> None:
        errs = [m for m in self.log if m[1] in ("error", "fatal")]
        if errs:
            raise CosimError(f"{where}: " + "; ".join(f"{n}: {msg}" for n, _, msg in errs))

    # -- the loop ---------------------------------------------------------------------------
    def run(self, t_end: float, step: float, reject=None, max_halvings: int = 4,
            progress=None, record_every: int = 1, keep: float | None = None) -> CosimResult:
        """Co-simulate from the current time to ``t_end`` with communication step ``step``.

        reject: None, or a function (previous row, new row, column names) -> bool; a rejected
        step (or one an FMU discards) is rolled back (fmi2SetFMUstate) and redone as two half
        steps, at most ``max_halvings`` deep. progress: an optional callable(k, n).
        record_every, keep: the result keeps every ``record_every``-th communication point of
        the trailing ``keep`` seconds (None: the whole run); the master works on a buffer of
        :attr:`Recorder.BLOCK` rows, so memory does not grow with ``t_end`` (``kept`` says
        what was kept).
        """
        step = check_positive("step", step, "s")
        n = int(round((t_end - self.t) / step))
        if n < 1 or abs(self.t + n * step - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ParameterError("t_end", t_end, f"the start time plus a positive multiple of "
                                 f"the step {step:g} s")
        ncol = len(self.cols)
        keeper = Recorder(n, step, self.t, record_every, keep)
        nb = min(n, Recorder.BLOCK)  # rows kb..kb+nb of the run live in the working buffer
        rec = np.zeros((nb + 1, max(ncol, 1)))
        brec = np.zeros((nb + 1, max(len(self.bools), 1)), dtype=np.int32)
        kb = 0
        self._read_all(rec, brec, 0)
        rollback = reject is not None
        self.rejected = 0
        t_start, t0 = time.perf_counter(), self.t
        fmus = [self.fmus[name] for name in self.order]
        plan = self._plan(fmus, rec)
        rowb = rec.strides[0]
        rec0 = rec.ctypes.data  # numpy builds a ctypes helper per access: read it once
        bplan = self._bool_plan(brec)
        browb = brec.strides[0]
        every = max(1, n // 100)
        # the loop allocates only short-lived floats and tuples: the cyclic collector's
        # automatic generation-0 passes (~5 % of a step) run instead every 8192 steps, which
        # bounds whatever cyclic garbage an FMU may leave (rollback runs keep the default)
        gc_was_on = gc.isenabled()
        if not rollback:
            gc.disable()
        loop = None if rollback else c_loop()
        sig = DeferredSignals().start()  # Ctrl-C, SIGTERM: between steps, not inside FMUs
        try:
            if loop is not None:
                kb = self._run_c(loop, plan, bplan, keeper, rec, brec, n, nb, t0, step,
                                 progress, every, sig)
            for k in range(n if loop is None else 0):
                sig.check()  # a noted Ctrl-C/SIGTERM, between two steps
                t = t0 + k * step
                j = k - kb
                if j == nb:  # working buffer full: hand it to the recorder, start again
                    keeper.add(rec, brec, kb, nb)
                    rec[0] = rec[nb]
                    brec[0] = brec[nb]
                    kb, j = k, 0
                if not rollback and k & 8191 == 8191:
                    gc.collect(1)
                if rollback:
                    self._step_checked(t, step, j, rec, brec, reject, max_halvings)
                else:
                    base = rec0 + j * rowb
                    for f, comp, feeds, start, nread, rvr in plan:
                        for offb, nv, vr in feeds:
                            st = f.set_real(comp, vr, nv, base + offb)
                            if st:
                                self._check(f, "fmi2SetReal", st, t)
                        st = f.do_step(comp, t, step, 1)
                        if st:
                            self._check(f, "fmi2DoStep", st, t)
                        st = f.get_real(comp, rvr, nread, base + rowb + 8 * start)
                        if st:
                            self._check(f, "fmi2GetReal", st, t + step)
                    bbase = bplan[0] + (j + 1) * browb
                    for f, get_bool, comp, vr, nv, off in bplan[1]:
                        st = get_bool(comp, vr, nv, bbase + off)
                        if st:
                            self._check(f, "fmi2GetBoolean", st, t + step)
                if progress is not None and k % every == 0:
                    progress(k, n)
            sig.check()
        finally:
            sig.stop()
            if gc_was_on:
                gc.enable()
        self.t = t0 + n * step
        wall = time.perf_counter() - t_start
        keeper.add(rec, brec, kb, n - kb + 1)
        tt, rec, brec, kept = keeper.result(ncol, len(self.bools))
        data = {c: rec[:, i].copy() for i, c in enumerate(self.cols)}
        data.update({c: brec[:, i].astype(float) for i, c in enumerate(self.bools)})
        return CosimResult(t=tt, data=data, units=dict(self.units), steps=n,
                           rejected=self.rejected, wall_time=wall, algorithm=self.algorithm,
                           step=step, kept=kept)

    def _run_c(self, loop, plan, bplan, keeper, rec, brec, n, nb, t0, step, progress,
               every, sig) -> int:
        """The plain loop in C (master_loop.c), in chunks between the Python loop's events
        (working buffer full, garbage collection, progress); a status other than fmi2OK ends
        the chunk and the rest of that step runs here, as in the Python loop. Returns the
        first communication point in the working buffer."""
        units, feeds = [], []
        for f, comp, fds, start, nread, rvr in plan:
            units += [comp, _addr(f.set_real), _addr(f.do_step), _addr(f.get_real), len(feeds),
                      len(fds), 8 * start, nread, rvr]
            for offb, nv, vr in fds:
                feeds.append((offb, nv, vr))
        bools = [x for f, get_bool, comp, vr, nv, off in bplan[1]
                 for x in (comp, _addr(get_bool), vr, nv, off)]
        units_a = np.array(units, dtype=np.int64)
        feeds_a = np.array([x for fd in feeds for x in fd] or [0], dtype=np.int64)
        bools_a = np.array(bools or [0], dtype=np.int64)
        where = np.zeros(5, dtype=np.int64)
        args = (units_a.ctypes.data, len(plan), feeds_a.ctypes.data, bools_a.ctypes.data,
                len(bplan[1]))
        rowb, browb = rec.strides[0], brec.strides[0]
        rec0, brec0, w = rec.ctypes.data, brec.ctypes.data, where.ctypes.data
        k = kb = 0
        while k < n:
            if sig.pending is not None:
                sig.check()
            if k - kb == nb:  # working buffer full: hand it to the recorder, start again
                keeper.add(rec, brec, kb, nb)
                rec[0] = rec[nb]
                brec[0] = brec[nb]
                kb = k
            if k & 8191 == 8191:
                gc.collect(1)
            nxt_gc = k | 8191 if k & 8191 != 8191 else k + 8192
            end = min(n, kb + nb, nxt_gc)
            if progress is not None:
                end = min(end, -(-k // every) * every + 1)
            if loop(*args, t0, step, k, end, k - kb, rec0, rowb, brec0, browb, w):
                kk, i, call, st, fi = (int(x) for x in where)
                t = t0 + kk * step
                f = plan[i][0] if call < 3 else bplan[1][i][0]
                self._check(f, _CALLS[call], st, t + step if call >= 2 else t)
                self._rest_of_step(plan, bplan, t, step, rec0 + (kk - kb) * rowb, rowb,
                                   brec0 + (kk - kb + 1) * browb, i, call, fi)
                end = kk + 1
            if progress is not None and (end - 1) % every == 0:
                progress(end - 1, n)
            k = end
        return kb

    def _rest_of_step(self, plan, bplan, t, step, base, rowb, bbase, i, call, fi) -> None:
        """The calls of a step after call ``call`` (0 setReal of feed ``fi``, 1 doStep,
        2 getReal, 3 getBoolean) of FMU (or Boolean entry) ``i``, as in the Python loop (row j
        at ``base``, ``rowb`` bytes a row; Boolean row j + 1 at ``bbase``)."""
        for u, (f, comp, feeds, start, nread, rvr) in enumerate(plan):
            if call == 3 or u < i:
                continue
            for g, (offb, nv, vr) in enumerate(feeds):
                if u == i and (call > 0 or g <= fi):
                    continue
                st = f.set_real(comp, vr, nv, base + offb)
                if st:
                    self._check(f, "fmi2SetReal", st, t)
            if not (u == i and call >= 1):
                st = f.do_step(comp, t, step, 1)
                if st:
                    self._check(f, "fmi2DoStep", st, t)
            if not (u == i and call >= 2):
                st = f.get_real(comp, rvr, nread, base + rowb + 8 * start)
                if st:
                    self._check(f, "fmi2GetReal", st, t + step)
        for b, (f, get_bool, comp, vr, nv, off) in enumerate(bplan[1]):
            if call == 3 and b <= i:
                continue
            st = get_bool(comp, vr, nv, bbase + off)
            if st:
                self._check(f, "fmi2GetBoolean", st, t + step)

    def _plan(self, fmus, rec):
        """Per FMU: (fmu, component, feeds, read start, n read, read vrs pointer).

        A feed is (byte offset from the start of row k, count, input vrs pointer): Gauss-Seidel
        reads the outputs of an FMU earlier in the order from row k+1 (already at t + h).
        """
        pos = {f.name: i for i, f in enumerate(fmus)}
        rowb = rec.strides[0]
        plan = []
        self._keep = []
        for f in fmus:
            feeds = []
            for src, off, vr in self.feed[f.name]:
                self._keep.append(vr)
                new = self.algorithm == "gauss-seidel" and pos[src] < pos[f.name]
                feeds.append((8 * off + (rowb if new else 0), len(vr), vr.ctypes.data))
            start, rvr = self.read[f.name]
            self._keep.append(rvr)
            plan.append((f, f.comp, feeds, start, len(rvr), rvr.ctypes.data))
        return plan

    def _read_all(self, rec, brec, k) -> None:
        base = rec.ctypes.data + k * rec.strides[0]
        for f in self.fmus.values():
            start, rvr = self.read[f.name]
            if len(rvr):
                st = f.get_real(f.comp, rvr.ctypes.data, len(rvr), base + 8 * start)
                self._check(f, "fmi2GetReal", st, self.t)
        if self.bools:
            self._read_bools(brec, k)

    def _bool_plan(self, brec):
        """(base address, [(fmu, fmi2GetBoolean, component, vrs pointer, count, offset)])."""
        items = []
        for name, (start, vr) in self.bool_read.items():
            f = self.fmus[name]
            if len(vr):
                items.append((f, f.get_bool, f.comp, vr.ctypes.data, len(vr), 4 * start))
        return brec.ctypes.data, items

    def _read_bools(self, brec, k) -> None:
        base = brec.ctypes.data + k * brec.strides[0]
        for name, (start, vr) in self.bool_read.items():
            f = self.fmus[name]
            st = f.get_bool(f.comp, vr.ctypes.data, len(vr), base + 4 * start)
            self._check(f, "fmi2GetBoolean", st, self.t)

    def _check(self, f, call: str, st: int, t: float) -> None:
        """fmi2OK: nothing; fmi2Warning: logged; anything else: CosimError."""
        if st == 0:
            return
        if st == 1:
            LOG.warning("%s", f.failure(call, st, t))
            return
        raise CosimError(f.failure(call, st, t))

    # -- rollback -----------------------------------------------------------------------------
    def get_states(self) -> dict:
        return {name: f.call("getFMUstate", t=self.t) for name, f in self.fmus.items()}

    def set_states(self, states: dict) -> None:
        for name, s in states.items():
            self.fmus[name].call("setFMUstate", s, t=self.t)

    def free_states(self, states: dict) -> None:
        for name, s in states.items():
            self.fmus[name].call("freeFMUstate", s, t=self.t)

    def _step_checked(self, t, h, k, rec, brec, reject, depth):
        """One macro step with rollback: redo as two halves when rejected or discarded."""
        states = self.get_states()
        try:
            ok = self._substeps(t, h, 1, rec, brec, k)
            if ok and reject(rec[k], rec[k + 1], self.cols):
                ok = False
            level = 0
            while not ok:
                level += 1
                self.rejected += 1
                if level > depth:
                    raise CosimError(f"step at t = {t:.9g} s rejected after {depth} halvings")
                self.set_states(states)
                ok = self._substeps(t, h, 2 ** level, rec, brec, k)
                if ok and level < depth and reject(rec[k], rec[k + 1], self.cols):
                    ok = False
        finally:
            self.free_states(states)

    def _substeps(self, t, h, m, rec, brec, k) -> bool:
        """m equal substeps from row k to row k+1 (intermediate values in row k+1)."""
        row = rec[k].copy()
        hs = h / m
        fmus = [self.fmus[name] for name in self.order]
        pos = {f.name: i for i, f in enumerate(fmus)}
        for j in range(m):
            new = row.copy()
            for f in fmus:
                for src, off, vr in self.feed[f.name]:
                    use_new = self.algorithm == "gauss-seidel" and pos[src] < pos[f.name]
                    vals = np.ascontiguousarray((new if use_new else row)[off:off + len(vr)])
                    st = f.set_real(f.comp, vr.ctypes.data, len(vr), vals.ctypes.data)
                    self._check(f, "fmi2SetReal", st, t + j * hs)
                st = f.do_step(f.comp, t + j * hs, hs, 1)
                if st == 2:
                    return False
                self._check(f, "fmi2DoStep", st, t + j * hs)
                start, rvr = self.read[f.name]
                out = np.zeros(len(rvr))
                st = f.get_real(f.comp, rvr.ctypes.data, len(rvr), out.ctypes.data)
                self._check(f, "fmi2GetReal", st, t + (j + 1) * hs)
                new[start:start + len(rvr)] = out
            row = new
        rec[k + 1] = row
        if self.bools:
            self._read_bools(brec, k + 1)
        return True

    def close(self) -> None:
        for f in self.fmus.values():
            try:
                f.slave.terminate()
            except Exception:  # noqa: BLE001 - free even if terminate fails
                pass
            try:
                f.slave.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        self.fmus = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
