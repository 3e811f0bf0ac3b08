"""One FMU of a co-simulation, as the master drives it: :class:`FmuSpec` (what to load),
:class:`FmuInstance` (the instantiated fmpy ``FMU2Slave`` with its variables, its log callback
and the raw FMI entry points the master's loop calls) and :class:`CosimError`. The FMUs'
messages go to the master's logger, ``fmu_drill.cosim.master``. Used by :mod:`.master`.
"""

from __future__ import annotations

import ctypes
import logging
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from ..errors import ParameterError, reading

_DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                           ctypes.c_int)
_RW = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                       ctypes.c_void_p)
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
LEVELS = (logging.DEBUG, logging.WARNING, logging.INFO, logging.ERROR, logging.CRITICAL,
          logging.DEBUG)
LOG_KEEP = 1000  # FMU messages kept in Master.log (the newest)
LOG = logging.getLogger(__package__ + ".master")  # the FMUs' messages: the master's logger


class CosimError(RuntimeError):
    """An FMU call failed; the message names the FMU, the call, the time and the FMU's log."""


@dataclass
class FmuSpec:
    """One FMU of the system: instance ``name``, ``path`` of the .fmu, ``start`` values."""

    name: str
    path: str | Path
    start: dict = field(default_factory=dict)


class FmuInstance:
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
