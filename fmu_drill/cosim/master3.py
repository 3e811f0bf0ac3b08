"""A fixed-step Gauss-Seidel master for FMI 3.0 co-simulation FMUs through fmpy's
``FMU3Slave`` (the FMI 3.0 twins of ``fmu-drill build --fmi 3``; docs/fmi.md, "FMI 3.0").

It runs what :class:`.master.Master` runs for FMI 2.0, with the same semantics, so that the
two can be compared value for value: every FMU is instantiated with logging on, enters
initialization mode at ``t0``, gets its start values there, and leaves it; the outputs are
read at ``t0``; then at each communication point each FMU in ``order`` gets its inputs (from
the FMUs before it in the order at t + h, from the others at t), does its step and has its
outputs read. No rollback, no C loop: it is plain Python over fmpy's calls (FMI 3.0 is not the
project's production path; the FMI 2.0 master is). A status above fmi3Warning is a
:class:`~.instance.CosimError` naming the FMU, the call, the time and the FMU's messages.
Ctrl-C and SIGTERM are taken between steps (:class:`~.interrupt.DeferredSignals`, as the FMI
2.0 master does): inside an FMU's Python slave a KeyboardInterrupt broke the instance.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from ..errors import ParameterError, reading
from .instance import LEVELS, STATUS, CosimError, FmuSpec
from .interrupt import DeferredSignals
from .record import Recorder

LOG = logging.getLogger(__package__ + ".master3")


class Fmi3Instance:
    """An instantiated FMI 3.0 co-simulation FMU (fmpy ``FMU3Slave``) and its variables."""

    def __init__(self, spec: FmuSpec, log: list):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        self.name = spec.name
        with reading(spec.path, "an FMI 3.0 FMU", broad=True):
            self.md = read_model_description(str(spec.path))
            if self.md.fmiVersion != "3.0" or self.md.coSimulation is None:
                raise ParameterError(spec.name, str(spec.path), "an FMI 3.0 co-simulation "
                                     f"FMU (fmiVersion {self.md.fmiVersion})")
            self.dir = extract(str(spec.path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log = log
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=spec.name)

        def logger(env, status, category, message):
            text = message.decode(errors="replace") if message else ""
            name = STATUS[status] if 0 <= status < 5 else str(status)
            self.log.append((spec.name, name, text))
            LOG.log(LEVELS[status] if 0 <= status < 5 else logging.ERROR, "%s (%s): %s",
                    spec.name, name, text)

        self.slave.instantiate(loggingOn=True, logMessage=logger)

    def vr(self, name: str) -> int:
        if name not in self.vars:
            raise ParameterError(f"{self.name}.{name}", name,
                                 f"a variable of {self.md.modelName}")
        return self.vars[name].valueReference

    def call(self, name: str, *args, t: float | None = None):
        """fmpy's ``FMU3Slave.<name>(*args)``; a status above warning raises CosimError."""
        from fmpy.fmi1 import FMICallException

        try:
            return getattr(self.slave, name)(*args)
        except FMICallException as exc:
            msgs = "; ".join(m for n, s, m in self.log[-8:] if n == self.name and s != "ok")
            when = "" if t is None else f" at t = {t:.9g} s"
            st = STATUS[exc.status] if 0 <= exc.status < 5 else exc.status
            raise CosimError(f"{self.name}: fmi3{name[0].upper()}{name[1:]} returned {st}"
                             f"{when}" + (f": {msgs}" if msgs else "")) from None

    def set_start(self, start: dict) -> None:
        setters = {"Float64": ("setFloat64", float), "Int32": ("setInt32", int),
                   "Boolean": ("setBoolean", bool), "UInt64": ("setUInt64", int)}
        for name, value in start.items():
            v = self.vars.get(name)
            if v is None or v.type not in setters:
                raise ParameterError(f"{self.name}.{name}", value,
                                     f"a Float64, Int32, Boolean or UInt64 variable of "
                                     f"{self.md.modelName}")
            fn, cast = setters[v.type]
            self.call(fn, [v.valueReference], [cast(value)])

    def close(self) -> None:
        """Terminate (refused by a broken instance: it is freed all the same), free, and
        remove the extracted folder; never raises for the FMU's status."""
        import shutil

        from fmpy.fmi1 import FMICallException

        try:
            self.slave.terminate()
        except FMICallException:
            pass  # (its messages are in the log; freeInstance is allowed in every state)
        finally:
            self.slave.freeInstance()
            shutil.rmtree(self.dir, ignore_errors=True)


def cosimulate3(specs: list[FmuSpec], connections: list[tuple[str, str]], t_end: float,
                step: float, order: list[str] | None = None, record: list[str] | None = None,
                t0: float = 0.0) -> dict[str, np.ndarray]:
    """Run the FMI 3.0 FMUs ``specs`` coupled by ``connections`` ("inst.output",
    "inst.input") with Gauss-Seidel in ``order`` (default: the order of ``specs``) at the
    fixed step ``step`` up to ``t_end``; return {"time": ..., "inst.var": values at every
    communication point} for the connected outputs and ``record`` (scalar Float64 or
    Boolean outputs)."""
    n = round((t_end - t0) / step)
    if n < 1:
        raise ParameterError("t_end", t_end, f"at least one step of {step} s after {t0} s")
    t, data, _, _ = _run3(specs, connections, order, record, n, t0, step, Recorder(n, step, t0))
    return {**data, "time": t}


def _run3(specs, connections, order, record, n, t0, step, recorder, progress=None,
          on_setup=None):
    """Instantiate and initialise the FMUs at ``t0``, run ``n`` steps (:func:`_loop`), free
    them: (times, {key: values}, kept, wall time [s]). on_setup: what a CosimError while the
    FMUs are set up becomes (an exception made from it; None: it stays)."""
    log: list = []
    fmus: dict[str, Fmi3Instance] = {}
    try:
        try:
            for s in specs:
                fmus[s.name] = Fmi3Instance(s, log)
            for s in specs:
                f = fmus[s.name]
                f.call("enterInitializationMode", None, t0, None)
                f.set_start(s.start)
            for f in fmus.values():
                f.call("exitInitializationMode", t=t0)
        except CosimError as exc:
            if on_setup is None:
                raise
            raise on_setup(exc) from None
        w0 = time.perf_counter()
        with DeferredSignals() as sig:  # Ctrl-C, SIGTERM: between steps, never inside an FMU
            t, data, kept = _loop(fmus, connections, order or [s.name for s in specs],
                                  record or [], n, t0, step, recorder, progress, sig)
        return t, data, kept, time.perf_counter() - w0
    finally:
        for f in fmus.values():
            f.close()


def _loop(fmus, connections, order, record, n, t0, step, recorder, progress, sig):
    """The Gauss-Seidel steps; each communication point's values go to a working buffer of
    ``Recorder.BLOCK`` rows, handed block by block to ``recorder`` (what it keeps: memory
    bounded by its window whatever ``n``). Returns (times, {key: values}, kept)."""
    keys = list(dict.fromkeys([a for a, _ in connections] + list(record)))
    col = {k: i for i, k in enumerate(keys)}
    split = {k: k.split(".", 1) for k in keys}
    reads = {}  # per FMU: (getter, its value references, the keys, their columns)
    for name in fmus:
        mine = [(k, fmus[name].vr(v), fmus[name].vars[v].type) for k, (i, v) in split.items()
                if i == name]
        reads[name] = [(get, [vr for _, vr, _ in sel], [k for k, _, _ in sel],
                        [col[k] for k, _, _ in sel])
                       for get, sel in (("getFloat64", [m for m in mine if m[2] != "Boolean"]),
                                        ("getBoolean", [m for m in mine if m[2] == "Boolean"]))
                       if sel]
    feeds = {name: [] for name in fmus}
    for a, b in connections:
        (ia, _), (ib, vb) = a.split(".", 1), b.split(".", 1)
        feeds[ib].append((a, fmus[ib].vr(vb), ia))
    pos = {name: i for i, name in enumerate(order)}
    buf = np.zeros((Recorder.BLOCK, max(1, len(keys))))
    nobool = np.zeros((Recorder.BLOCK, 1), dtype=np.int32)
    now = {}
    row = [0, 0]  # (row in buf, communication point of buf's row 0)

    def read(name):  # one call per FMU and type
        f = fmus[name]
        for get, vrs, ks, cols in reads[name]:
            vals = [float(v) for v in f.call(get, vrs, t=t0)]
            now.update(zip(ks, vals, strict=True))
            buf[row[0], cols] = vals

    def next_row():
        row[0] += 1
        if row[0] == Recorder.BLOCK:
            recorder.add(buf, nobool, row[1], row[0])
            row[1] += row[0]
            row[0] = 0

    for name in order:
        read(name)
    next_row()
    for k in range(n):
        t = t0 + k * step
        old = dict(now)
        for name in order:
            f = fmus[name]
            for src, vr, inst in feeds[name]:
                value = now[src] if pos[inst] < pos[name] else old[src]
                f.call("setFloat64", [vr], [value], t=t)
            f.call("doStep", t, step, True, t=t)
            read(name)
        next_row()
        if sig.pending is not None:  # a noted signal, between two steps
            sig.check()
        if progress is not None and ((k + 1) % 1000 == 0 or k + 1 == n):
            progress(k + 1, n)
    if row[0]:
        recorder.add(buf, nobool, row[1], row[0])
    t, rec, _, kept = recorder.result(len(keys), 0)
    return t, {k: rec[:, col[k]].copy() for k in keys}, kept


def run_system3(system, t_end: float | None = None, step: float = 1e-3,
                record: list[str] | None = None, progress=None, record_every: int = 1,
                keep: float | None = 100.0):
    """``cosim --ssp`` for an SSP system of FMI 3.0 FMUs (``read_ssp(path, fmi="any")``
    read it): (CosimResult, summary) as :func:`~.ssp_reader.run_ssp` gives them for FMI 2.0,
    with ``summary["fmi"] = "3.0"``. Gauss-Seidel in the file's order, no rollback (a step an
    FMU discards is an error naming it). record: output patterns (``record_list``);
    record_every, keep: every ``record_every``-th communication point of the trailing
    ``keep`` seconds (None: the whole run), so memory is bounded for any ``t_end``."""
    from .record import CosimResult
    from .ssp_reader import record_list, run_length

    t_end, n = run_length(system, t_end, step)
    rec = record_list(system, record)
    specs = [FmuSpec(c.name, c.path, c.start) for c in system.components]
    recorder = Recorder(n, step, system.start_time, record_every, keep)

    def refused(exc):  # an FMU refuses its start values while it is set up: bad input
        return ParameterError("--ssp", str(system.source), f"a system whose FMUs accept its "
                              f"values ({' '.join(str(exc).split())})")

    t, data, kept, wall = _run3(specs, system.connections, None, rec, n, system.start_time,
                                step, recorder, progress, on_setup=refused)
    units = {}
    for c in system.components:
        for v in c.md.modelVariables:
            u = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit",
                                                    None)
            units[f"{c.name}.{v.name}"] = u
    res = CosimResult(t=t, data=data, units={k: units.get(k) for k in data}, steps=n,
                      rejected=0, wall_time=wall, algorithm="gauss-seidel", step=step,
                      meta={"ssp": str(system.source), "fmi": "3.0"}, kept=kept)
    summary = {"system": system.name, "fmi": "3.0",
               "components": [c.name for c in system.components],
               "connections": len(system.connections), "t_end": t_end, "step": step,
               "steps": n, "rejected": 0, "rollback": False, "wall_time": wall,
               "real_time_factor": t_end / wall if wall > 0 else None,
               "kept": {k: kept[k] for k in ("t_start", "t_end", "record_every", "keep",
                                             "rows", "complete")},
               "final": {k: float(v[-1]) for k, v in data.items()}}
    return res, summary


def fmi3_specs(starts: dict[str, dict], fmus_dir: str | Path) -> list[FmuSpec]:
    """The FMU specs of a system's start values ({instance: {var: value}}, the instances
    "topdrive", "drillstring", "drillbit") with the FMI 3.0 FMUs of ``fmus_dir``."""
    from .build3 import fmu_file

    names = {"topdrive": "TopDrive", "drillstring": "DrillString", "drillbit": "DrillBit"}
    return [FmuSpec(inst, Path(fmus_dir) / fmu_file(names[inst]), dict(start))
            for inst, start in starts.items()]


def run_ssp3(path: str | Path, t_end: float | None = None, step: float = 1e-3,
             record: list[str] | None = None) -> dict[str, np.ndarray]:
    """Run an SSP system of FMI 3.0 co-simulation FMUs (the ``*_fmi3.ssp`` files of ``build
    --fmi 3``, or any): read and checked as ``cosim --ssp`` reads a file
    (:func:`~.ssp_reader.read_ssp` with ``fmi="3.0"``: schema, FMUs, parameters,
    connections, before any FMU starts), then :func:`cosimulate3` in the order of the file.
    t_end: default the file's stopTime. Keeps every communication point: an API for
    comparisons, not a command (its memory grows with the run)."""
    from .ssp_reader import read_ssp

    with read_ssp(path, fmi="3.0") as system:
        if t_end is None:
            if system.stop_time is None:
                raise ParameterError("t_end", None, "given (the SSP file has no stopTime)")
            t_end = system.stop_time - system.start_time
        specs = [FmuSpec(c.name, c.path, c.start) for c in system.components]
        return cosimulate3(specs, system.connections, system.start_time + t_end, step,
                           record=record, t0=system.start_time)


__all__ = ["Fmi3Instance", "cosimulate3", "fmi3_specs", "run_ssp3", "run_system3"]
