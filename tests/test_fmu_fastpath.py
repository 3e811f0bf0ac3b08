"""The status guard's fast path (docs/fmi.md, "Where the time goes"): fmi2GetReal/GetInteger/
GetBoolean and fmi2SetReal of inputs served in C from the slave's value array.

* The fast path gives the same run as the Python path (``FMU_DRILL_FMI_FAST=0``) bit for bit:
  the three-FMU system with every output recorded (Booleans, lazily computed outputs such as
  the Jacobian and the string's energy included) and with rejected steps rolled back through
  FMU states; the guard's counters show which path served the calls.
* Refused calls still reach the slave and are refused with its message (fmi2Error), a bad
  input is reported at the next doStep (fmi2Discard) and the fast path resumes once it is
  corrected; terminate, reset and two instances of one library in one process.
"""

from __future__ import annotations

import ctypes
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from test_fmu_build import built_fmus

from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.string_system import CONNECTIONS, ORDER, RECORD, string_starts

H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _counts(slave, steps: bool = False) -> tuple[int, ...]:
    """(attached, fast gets, fast sets[, fast doSteps]) of an fmpy FMU2Slave's instance."""
    fn = slave.dll.fmu_drill_guard_fast_counts
    fn.restype, fn.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_void_p]
    out = (ctypes.c_longlong * 3)()
    ok = fn(slave.component, out)
    return (ok, out[0], out[1], out[2]) if steps else (ok, out[0], out[1])


def _system(fmus, fast: bool, monkeypatch, reject=None, record=None):
    monkeypatch.setenv("FMU_DRILL_FMI_FAST", "1" if fast else "0")
    starts = string_starts("well-2km", "stiff", step=H)
    starts["drillbit"]["perturbation"] = 1.0  # a transient with events, not steady drilling
    specs = [FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
             FmuSpec("drillstring", fmus["DrillString"], starts["drillstring"]),
             FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])]
    with Master(specs, CONNECTIONS, order=ORDER, record=record) as m:
        res = m.run(0.6, H, reject=reject)
        counts = {name: _counts(f.slave, True) for name, f in m.fmus.items()}
    return res, counts


def _every_25th():
    calls = [0]

    def reject(prev, new, cols):
        calls[0] += 1
        return calls[0] % 25 == 0

    return reject


@pytest.mark.parametrize("record, rollback", [(None, False), (None, True), (RECORD, False)])
def test_fast_path_equals_the_python_path_bit_for_bit(fmus, monkeypatch, record, rollback):
    """record None: every output (Booleans, the lazily computed Jacobian and energy, which
    send their fmi2GetReal to the slave); RECORD: the benchmark's, all served in C."""
    runs = [_system(fmus, fast, monkeypatch, _every_25th() if rollback else None, record)
            for fast in (False, True)]
    (slow, c_slow), (fast, c_fast) = runs
    assert slow.data.keys() == fast.data.keys()
    if record is None:
        assert any(k.startswith("drillbit.J_A") for k in fast.data)
        assert "drillbit.stuck" in fast.data and "drillstring.energy" in fast.data
    for k in slow.data:
        np.testing.assert_array_equal(fast[k], slow[k], err_msg=k)  # exact, NaN == NaN
    assert fast.rejected == slow.rejected == (24 if rollback else 0)
    n = fast.steps
    for name in c_fast:
        assert c_slow[name] == (0, 0, 0, 0)  # FMU_DRILL_FMI_FAST=0: every call in Python
        ok, gets, sets, steps = c_fast[name]
        assert ok == 1 and sets >= n and steps >= n, (name, c_fast[name])
        # a read that includes a lazily computed output goes to the slave as a whole
        assert gets >= n or (record is None and name != "topdrive"), (name, c_fast[name])


def _one(path, name="ds"):
    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return f, vr


def _raw(f):
    """Raw fmi2GetReal/SetReal/DoStep of an fmpy slave: the status instead of an exception."""
    rw = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                          ctypes.c_void_p)
    ds = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                          ctypes.c_int)
    addr = {k: ctypes.cast(getattr(f.dll, k), ctypes.c_void_p).value
            for k in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")}
    get, put, step = rw(addr["fmi2GetReal"]), rw(addr["fmi2SetReal"]), ds(addr["fmi2DoStep"])

    def get_real(vrs):
        v = np.ascontiguousarray(vrs, dtype=np.uint32)
        out = np.zeros(len(v))
        return get(f.component, v.ctypes.data, len(v), out.ctypes.data), out

    def set_real(vrs, vals):
        v = np.ascontiguousarray(vrs, dtype=np.uint32)
        x = np.ascontiguousarray(vals, dtype=float)
        return put(f.component, v.ctypes.data, len(v), x.ctypes.data)

    return get_real, set_real, lambda t: step(f.component, t, H, 1)


# the DrillString slave's module inside the FMU (its private bundle name, in this process)
_DS_MODULE = "_fmu_drill_rt_drillstring.fmu.drillstring_slave"


class _Texts(list):
    """The master's log callback appends (instance, status, text): keep the text."""

    def __init__(self, out):
        super().__init__()
        self.out = out

    def append(self, item):
        self.out.append(item[2])


def test_refused_calls_still_reach_the_slave_with_their_messages(fmus):
    m = Master([FmuSpec("ds", fmus["DrillString"])], [], record=[])  # in step mode
    f = m.fmus["ds"].slave
    vr = {k: v.valueReference for k, v in m.fmus["ds"].vars.items()}
    log = []
    m.fmus["ds"].log = _Texts(log)
    get, put, step = _raw(f)
    ins = [vr["omega_top"], vr["torque_bottom"]]
    assert _counts(f)[0] == 1
    assert put(ins, [6.0, 1000.0]) == 0 and step(0.0) == 0
    _, g0, s0 = _counts(f)

    def refused(status, text):
        assert status == 3, (status, log[-3:])
        assert any(text in m for m in log[-3:]), (text, log[-3:])

    st, out = get([len(vr) + 5])
    refused(st, f"unknown value reference {len(vr) + 5}")
    assert np.isnan(out[0])
    refused(put([vr["torque_top"]], [1.0]), "torque_top is an output and cannot be set")
    refused(put([vr["length_1"]], [100.0]), "parameter length_1 is fixed")
    refused(get([vr["n_sections"]])[0], "n_sections (value reference 0) is Integer, not Real")
    assert _counts(f)[1:] == (g0, s0)  # none of them served by the fast path
    # a bad input: accepted by setReal, reported by the next doStep, fast again once corrected
    for bad, why in ((float("nan"), "is not finite"), (5e3, "is out of range")):
        assert put(ins, [bad, 1000.0]) == 0
        assert step(H) == 2 and any(why in m for m in log[-2:]), log[-2:]
        assert put(ins, [6.0, 1000.0]) == 0  # the slave clears the refused input
        assert _counts(f)[2] == s0
    assert step(H) == 0
    assert put(ins, [6.0, 1000.0]) == 0 and _counts(f)[2] == s0 + 1
    # doStep: refused ones through the slave with its message, accepted ones in the fast path
    n_steps = _counts(f, True)[3]
    refused(step(0.5), "steps with a gap")
    assert _counts(f, True)[3] == n_steps
    assert step(2 * H) == 0 and _counts(f, True)[3] == n_steps + 1
    last = ctypes.c_double()
    status = f.dll.fmi2GetRealStatus
    status.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    assert status(f.component, 2, ctypes.byref(last)) == 0  # fmi2LastSuccessfulTime
    assert last.value == 2 * H + H
    # a model failure and an internal error inside a fast doStep: logged during the call
    mod = sys.modules[_DS_MODULE]
    orig = mod.DrillStringSlave._step
    try:
        mod.DrillStringSlave._step = lambda self, t_end: "the model failed here"
        log.clear()
        assert step(3 * H) == 2 and any("the model failed here" in x for x in log), log
        assert status(f.component, 2, ctypes.byref(last)) == 0 and last.value == 3 * H
    finally:
        mod.DrillStringSlave._step = orig
    assert step(3 * H) == 0
    st, (energy,) = get([vr["energy"]])  # computed when read: through the slave
    assert st == 0 and energy > 0.0
    f.terminate()
    refused(put(ins, [6.0, 1000.0]), "fmi2SetReal called in state terminated")
    st, (tt,) = get([vr["torque_top"]])
    assert st == 0 and np.isfinite(tt)
    # reset: a new slave object, attached again (its own counters)
    f.reset()
    assert _counts(f) == (1, 0, 0)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    assert put(ins, [6.0, 1000.0]) == 0 and step(0.0) == 0
    assert _counts(f)[2] == 1
    m.close()


def test_two_instances_of_one_library_keep_their_own_values(fmus):
    """Two instances from one extraction (one loaded library) and one alone: each attached to
    its own values, the pair's runs equal the lone runs bit for bit."""
    def run(f, vr, omega):
        get, put, step = _raw(f)
        rows = []
        for k in range(200):
            assert put([vr["omega_top"]], [omega + 0.3 * ((k // 20) % 2)]) == 0
            assert step(k * H) == 0
            rows.append(get([vr["omega_bit"], vr["torque_string"], vr["depth"]])[1])
        return np.array(rows)

    path = fmus["DrillBit"]
    md = read_model_description(str(path))
    d = extract(str(path))
    pair = []
    for name in ("a", "b"):
        f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        pair.append(f)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ra, rb = run(pair[0], vr, 5.0), run(pair[1], vr, 8.0)
    assert all(_counts(f)[0] == 1 for f in pair)
    for f in pair:
        f.terminate()
        f.freeInstance()
    for omega, got in ((5.0, ra), (8.0, rb)):
        f, vr1 = _one(path, "alone")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        np.testing.assert_array_equal(run(f, vr1, omega), got)
        f.terminate()
        f.freeInstance()
    assert not np.array_equal(ra, rb)
