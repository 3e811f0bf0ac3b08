"""FMI 2.0 status semantics of the FMUs, never a host crash.

* Wrong calls (unknown value references, wrong types, a fixed parameter after initialization,
  calls in the wrong state, state blobs that are empty, random, truncated or of the other FMU):
  fmi2Error with a message naming the call and the cause or state; the call has no effect, the
  next correct call works, fmi2Terminate and fmi2FreeInstance succeed. Run in a child host
  process (tests/hosts/fmu_bad_calls.py) so that a crash fails the test instead of pytest.
* Bad input values and failed model steps: fmi2Discard with the cause logged; the instance
  continues after a corrected input. Repeated instances in one process work.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from test_fmu_build import built_fmus


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _open(path, start=None, exit_status=0):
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
    assert _status(f.exitInitializationMode) == exit_status, log
    return f, vr, log


def _discarded(f, t, h):
    with pytest.raises(FMICallException) as e:
        f.doStep(t, h)
    return e.value.status


def _status(fn, *args):
    try:
        fn(*args)
        return 0
    except FMICallException as e:
        return e.status


# scenario -> words the error message must contain (besides the FMU and instance name)
BAD_CALLS = {
    "getReal_unknown": ("fmi2GetReal", "unknown value reference 1000000"),
    "getReal_max_vr": ("fmi2GetReal", "unknown value reference 4294967295"),
    "setReal_unknown": ("fmi2SetReal", "unknown value reference 1000000"),
    "getReal_wrong_type": ("fmi2GetReal", "not Real"),
    "setReal_output": ("fmi2SetReal", "is an output"),
    "setReal_fixed_parameter": ("fmi2SetReal", "is fixed", "step mode"),
    "setReal_after_terminate": ("fmi2SetReal", "state terminated"),
    "setFMUstate_empty_blob": ("fmi2SetFMUstate", "0 bytes", "unchanged"),
    "setFMUstate_random_blob": ("fmi2SetFMUstate", "256 bytes", "unchanged"),
    "setFMUstate_truncated_blob": ("fmi2SetFMUstate", "unchanged"),
    "setFMUstate_other_fmu_blob": ("fmi2SetFMUstate", "a state of", "unchanged"),
    "setFMUstate_other_fmu_in_memory": ("fmi2SetFMUstate", "a state of", "unchanged"),
    "doStep_before_init": ("fmi2DoStep", "state instantiated"),
    "doStep_in_init": ("fmi2DoStep", "state initialization mode"),
    "doStep_after_terminate": ("fmi2DoStep", "state terminated"),
    "exit_without_enter": ("fmi2ExitInitializationMode", "state instantiated"),
    "enter_twice": ("fmi2EnterInitializationMode", "state initialization mode"),
    "setup_in_init": ("fmi2SetupExperiment", "state initialization mode"),
}
_HOST = Path(__file__).with_name("hosts") / "fmu_bad_calls.py"
_RUNS: dict = {}


def _bad_call_results(fmus, name):
    """All scenarios on FMU ``name`` in one child process: {scenario: result}."""
    if name not in _RUNS:
        other = "TopDrive" if name == "DrillBit" else "DrillBit"
        proc = subprocess.run([sys.executable, str(_HOST), str(fmus[name]), str(fmus[other]),
                               *BAD_CALLS], capture_output=True, text=True, timeout=600)
        res = {}
        for line in proc.stdout.splitlines():
            if line.startswith("{"):
                r = json.loads(line)
                res[r["scenario"]] = r
        _RUNS[name] = (proc, res)
    return _RUNS[name]


@pytest.mark.parametrize("scenario", list(BAD_CALLS))
@pytest.mark.parametrize("name", ["DrillBit", "TopDrive"])
def test_wrong_call_returns_error_and_the_instance_survives(fmus, name, scenario):
    proc, res = _bad_call_results(fmus, name)
    assert scenario in res, (f"the host died before or in {scenario} (exit status "
                             f"{proc.returncode}): {proc.stderr[-2000:]}")
    r = res[scenario]
    assert r["bad"] == 3, r  # fmi2Error
    errors = [m for s, m in r["log"] if s == 3]
    assert any(all(w in m for w in BAD_CALLS[scenario]) for m in errors), r["log"]
    assert all(m.startswith(f"{name} 'bad': ") for m in errors), errors
    assert not any(s == 4 for s, _ in r["log"]), r["log"]  # never fmi2Fatal
    if "then" in r:
        assert r["then"] == 0, r  # the refused call had no effect: the next call works
    assert r["terminate"] == 0, r
    if scenario == "setReal_fixed_parameter":
        assert r["value_after"] == r["start"]  # refused, not silently ignored


def test_bad_call_hosts_exit_cleanly(fmus):
    for name in ("DrillBit", "TopDrive"):
        proc, res = _bad_call_results(fmus, name)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert set(res) == set(BAD_CALLS)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_discarded_and_named(fmus, value):
    f, vr, log = _open(fmus["DrillBit"])
    f.doStep(0.0, 1e-3)
    f.setReal([vr["omega_top"]], [value])
    assert _discarded(f, 1e-3, 1e-3) == 2  # fmi2Discard
    assert any(s == 2 and "omega_top" in m and "not finite" in m for s, m in log), log
    f.setReal([vr["omega_top"]], [6.283])  # the instance is still usable
    f.doStep(1e-3, 1e-3)
    f.terminate()
    f.freeInstance()


@pytest.mark.parametrize("name,value,word", [("a", -0.1, "parameter a"),
                                             ("C", 0.0, "parameter C"),
                                             ("n", 0, "parameter n"),
                                             ("h_internal", 5.0, "h_internal")])
def test_out_of_range_parameter_is_named(fmus, name, value, word):
    """fmi2ExitInitializationMode refuses (fmi2Error) and stays in initialization mode: with
    the parameter corrected the run starts."""
    f, vr, log = _open(fmus["DrillBit"], {name: value}, exit_status=3)
    assert any(s == 3 and word in m and "fmi2ExitInitializationMode" in m for s, m in log), log
    assert _status(f.doStep, 0.0, 1e-3) == 3
    good = {"a": 0.108, "C": 940.0, "n": 4, "h_internal": 0.0}[name]
    (f.setInteger if isinstance(good, int) else f.setReal)([vr[name]], [good])
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)
    f.terminate()
    f.freeInstance()


def test_topdrive_bad_controller_setting_is_named(fmus):
    f, vr, log = _open(fmus["TopDrive"], {"Jc": 900.0}, exit_status=3)  # Jc < J = 500
    assert any(s == 3 and "Jc" in m for s, m in log), log
    f.terminate()
    f.freeInstance()


@pytest.mark.parametrize("t,h,word", [(0.0, 0.0, "step size"), (0.0, -1e-3, "step size"),
                                      (0.0, math.nan, "step size"), (-1e-3, 1e-3, "backwards"),
                                      (5e-3, 1e-3, "gap")])
def test_bad_steps_are_refused(fmus, t, h, word):
    """A doStep with a bad size or time is a wrong call: fmi2Error, nothing done."""
    f, vr, log = _open(fmus["DrillBit"])
    f.doStep(0.0, 1e-3)
    assert _discarded(f, t + 1e-3 if t >= 0 else t, h) == 3
    assert any(word in m for _, m in log), log
    f.doStep(1e-3, 1e-3)  # still at t = 1 ms and usable
    f.terminate()
    f.freeInstance()


def test_many_instances_in_one_process(fmus):
    """pythonfmu 0.7 over-releases the slave module's dict; the slave compensates."""
    for _ in range(12):
        for name in ("DrillBit", "TopDrive"):
            f, vr, log = _open(fmus[name])
            f.doStep(0.0, 1e-3)
            f.terminate()
            f.freeInstance()


_LIBCOSIM_CHILD = """
import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimSlave import CosimLocalSlave
ex = CosimExecution.from_step_size(step_size=1_000_000)
idx = ex.add_local_slave(CosimLocalSlave(fmu_path=sys.argv[1], instance_name="drillbit"))
vs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
man = CosimManipulator.create_override()
ex.add_manipulator(man)
print("first", ex.step(2))
man.slave_real_values(idx, [vs["a"]], [0.2])  # a fixed parameter, in step mode
print("second", ex.step(2))
print("time", ex.status().current_time)
"""


def test_libcosim_sees_the_error_of_a_wrong_call(fmus):
    """The independent importer: libcosim (FMI Library) gets fmi2Error from fmi2SetReal on a
    fixed parameter in step mode, logs the FMU's message and fails the step; no crash."""
    pytest.importorskip("libcosimpy")
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM_CHILD, str(fmus["DrillBit"])],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "first True" in proc.stdout and "second False" in proc.stdout, proc.stdout
    assert "time 2000000" in proc.stdout  # the failed step did not advance
    assert "parameter a is fixed" in proc.stdout + proc.stderr
