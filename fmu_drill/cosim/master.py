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

import numpy as np

from ..errors import ParameterError, check_positive
from .instance import (  # noqa: F401 (re-exported: the master's public names)
    LEVELS,
    LOG_KEEP,
    STATUS,
    CosimError,
    FmuInstance,
    FmuSpec,
)
from .interrupt import DeferredSignals
from .record import CosimResult, Recorder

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
                self.fmus[spec.name] = FmuInstance(spec, self.log)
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
                    self._step_plain(plan, bplan, rec0 + j * rowb, rowb,
                                     bplan[0] + (j + 1) * browb, t, step)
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

    def _step_plain(self, plan, bplan, base: int, rowb: int, bbase: int, t: float,
                    step: float) -> None:
        """One communication step without rollback, through the raw FMI functions: inputs
        from the row at address ``base``, outputs into the next row, Booleans into the
        Boolean row at ``bbase``; every status checked."""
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
        for f, get_bool, comp, vr, nv, off in bplan[1]:
            st = get_bool(comp, vr, nv, bbase + off)
            if st:
                self._check(f, "fmi2GetBoolean", st, t + step)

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
