"""Child host for tests/test_fmu_errors.py: runs bad-call scenarios on one FMU in this process.

Usage: python fmu_bad_calls.py FMU OTHER_FMU SCENARIO [SCENARIO ...]. Each scenario uses a fresh
instance: the bad call, a garbage collection (which turned pythonfmu's dangling pointers into a
segfault), a correct call that proves the instance still works (where one applies), then
fmi2Terminate and fmi2FreeInstance. One JSON line per scenario: the statuses and the log.
A crash of the host shows as a missing line and a non-zero exit status.
"""

import gc
import json
import os
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

H = 1e-3


class Host:
    def __init__(self, path):
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.vars = {v.name: v for v in self.md.modelVariables}

    def open(self, name="bad"):
        f = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        log = []

        def logger(env, inst, status, cat, msg):
            log.append((status, msg.decode(errors="replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        f._keep = cb
        f.instantiate(callbacks=cb, loggingOn=True)
        return f, log

    def vr(self, name):
        return self.vars[name].valueReference

    def first(self, causality, type_="Real"):
        return next(v for v in self.md.modelVariables
                    if v.causality == causality and v.type == type_)

    def other_type(self):
        return next(v for v in self.md.modelVariables if v.type != "Real")


def status(fn, *args):
    try:
        fn(*args)
        return 0
    except FMICallException as e:
        return e.status


def started(host, name="bad"):
    f, log = host.open(name)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, H)
    return f, log


def _before_start(host, scenario, res):
    """A call out of order before the run starts; the run can still start after it."""
    f, log = host.open()
    f.setupExperiment(startTime=0.0)
    if scenario == "doStep_before_init":
        res["bad"] = status(f.doStep, 0.0, H)
    elif scenario == "exit_without_enter":
        res["bad"] = status(f.exitInitializationMode)
    else:
        f.enterInitializationMode()
        if scenario == "enter_twice":
            res["bad"] = status(f.enterInitializationMode)
        elif scenario == "setup_in_init":
            res["bad"] = status(f.setupExperiment, None, 0.0)
        else:
            res["bad"] = status(f.doStep, 0.0, H)
        gc.collect()
        res["then"] = status(f.exitInitializationMode)  # the run can still start
    return f, log


def _foreign_blob(f, other, kind):
    """A serialized state that is not this instance's: empty, random, another FMU's or a
    truncated own blob."""
    if kind == "empty_blob":
        return b""
    if kind == "random_blob":
        return os.urandom(256)
    if kind == "other_fmu_blob":
        g, _ = started(other, "other")
        blob = bytes(g.serializeFMUstate(g.getFMUstate()))
        g.terminate()
        g.freeInstance()
        return blob
    blob = bytes(f.serializeFMUstate(f.getFMUstate()))  # truncated own blob
    return blob[:len(blob) // 2]


def _set_state(f, other, kind, res):
    if kind == "other_fmu_in_memory":
        g, _ = started(other, "other")
        s = g.getFMUstate()
        res["bad"] = status(f.setFMUstate, s)
        g.freeFMUstate(s)
        g.terminate()
        g.freeInstance()
        return
    s = f.deSerializeFMUstate(_foreign_blob(f, other, kind))
    res["bad"] = status(f.setFMUstate, s)
    f.freeFMUstate(s)


def _fixed_parameter(f, par, res):
    res["bad"] = status(f.setReal, [par.valueReference], [float(par.start) * 1.5])
    res["value_after"] = f.getReal([par.valueReference])[0]
    res["start"] = float(par.start)


def _after_terminate(f, call):
    f.terminate()
    return status(*call)


BEFORE_START = ("doStep_before_init", "exit_without_enter", "enter_twice", "doStep_in_init",
                "setup_in_init")


def run(host, other, scenario):
    res = {"scenario": scenario}
    if scenario in BEFORE_START:
        f, log = _before_start(host, scenario, res)
    else:
        inp, out, par = host.first("input"), host.first("output"), host.first("parameter")
        f, log = started(host)
        calls = {
            "getReal_unknown": lambda: status(f.getReal, [10**6]),
            "getReal_max_vr": lambda: status(f.getReal, [2**32 - 1]),
            "setReal_unknown": lambda: status(f.setReal, [10**6], [1.0]),
            "getReal_wrong_type": lambda: status(f.getReal, [host.other_type().valueReference]),
            "setReal_output": lambda: status(f.setReal, [out.valueReference], [1.0]),
            "doStep_after_terminate": lambda: _after_terminate(f, (f.doStep, H, H)),
            "setReal_after_terminate": lambda: _after_terminate(
                f, (f.setReal, [inp.valueReference], [float(inp.start or 0.0)])),
        }
        if scenario == "setReal_fixed_parameter":
            _fixed_parameter(f, par, res)
        elif scenario.startswith("setFMUstate_"):
            _set_state(f, other, scenario.split("_", 1)[1], res)
        else:
            res["bad"] = calls[scenario]()
        gc.collect()
        if scenario not in ("doStep_after_terminate", "setReal_after_terminate"):
            res["then"] = status(f.doStep, H, H)  # unchanged and usable: the next step works
    gc.collect()
    res["terminate"] = status(f.terminate)
    f.freeInstance()
    res["log"] = log
    return res


if __name__ == "__main__":
    host, other = Host(sys.argv[1]), Host(sys.argv[2])
    for sc in sys.argv[3:]:
        print(json.dumps(run(host, other, sc)), flush=True)
