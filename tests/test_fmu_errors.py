"""Bad input to the FMUs: fmi2Discard with a log message naming the cause, never a crash;
the instance can still be terminated and freed. Repeated instances in one process work."""

from __future__ import annotations

import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from test_fmu_build import built_fmus


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _open(path, start=None):
    from fmpy.fmi2 import defaultCallbacks

    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []

    def logger(env, inst, status, cat, msg):
        log.append((status, msg.decode()))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory
    f._keep = cb
    f.instantiate(callbacks=cb, loggingOn=True)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in (start or {}).items():
        (f.setInteger if isinstance(v, int) else f.setReal)([vr[k]], [v])
    f.exitInitializationMode()
    return f, vr, log


def _discarded(f, t, h):
    with pytest.raises(FMICallException) as e:
        f.doStep(t, h)
    return e.value.status


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_discarded_and_named(fmus, value):
    f, vr, log = _open(fmus["DrillBit"])
    f.doStep(0.0, 1e-3)
    f.setReal([vr["omega_top"]], [value])
    assert _discarded(f, 1e-3, 1e-3) == 2  # fmi2Discard
    assert any(s == 3 and "omega_top" in m and "not finite" in m for s, m in log), log
    f.setReal([vr["omega_top"]], [6.283])  # the instance is still usable
    f.doStep(1e-3, 1e-3)
    f.terminate()
    f.freeInstance()


@pytest.mark.parametrize("name,value,word", [("a", -0.1, "parameter a"),
                                             ("C", 0.0, "parameter C"),
                                             ("n", 0, "parameter n"),
                                             ("h_internal", 5.0, "h_internal")])
def test_out_of_range_parameter_is_named(fmus, name, value, word):
    f, vr, log = _open(fmus["DrillBit"], {name: value})
    assert _discarded(f, 0.0, 1e-3) == 2
    assert any(s == 3 and word in m for s, m in log), log
    f.terminate()
    f.freeInstance()


def test_topdrive_bad_controller_setting_is_named(fmus):
    f, vr, log = _open(fmus["TopDrive"], {"Jc": 900.0})  # Jc must stay below J = 500
    assert _discarded(f, 0.0, 1e-3) == 2
    assert any("Jc" in m for _, m in log), log
    f.terminate()
    f.freeInstance()


@pytest.mark.parametrize("t,h,word", [(0.0, 0.0, "step size"), (0.0, -1e-3, "step size"),
                                      (0.0, math.nan, "step size"), (-1e-3, 1e-3, "backwards"),
                                      (5e-3, 1e-3, "gap")])
def test_bad_steps_are_discarded(fmus, t, h, word):
    f, vr, log = _open(fmus["DrillBit"])
    f.doStep(0.0, 1e-3)
    assert _discarded(f, t + 1e-3 if t >= 0 else t, h) == 2
    assert any(word in m for _, m in log), log
    f.doStep(1e-3, 1e-3)  # still at t = 1 ms and usable
    f.terminate()
    f.freeInstance()


def test_many_instances_in_one_process(fmus):
    """pythonfmu 0.7 over-releases the slave module's dict; the slave compensates."""
    for _ in range(6):
        for name in ("DrillBit", "TopDrive"):
            f, vr, log = _open(fmus[name])
            f.doStep(0.0, 1e-3)
            f.terminate()
            f.freeInstance()
