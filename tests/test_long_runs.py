"""Long runs: what is kept does not grow with t_end, the measures on the kept window equal the
full-record measures, and inputs that would explode are refused with one line naming the
user's option (exit 2). Speed is the benchmark's business (benchmarks/bench_long.py)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from fmu_drill.cosim.master import Recorder
from fmu_drill.errors import ParameterError
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator
from fmu_drill.numerics.integrators import AxialIntegrator
from fmu_drill.numerics.measure import measure
from fmu_drill.numerics.metrics import coupled_metrics
from fmu_drill.physics.axial import AxialParams, MethodOptions
from fmu_drill.physics.coupled import load_preset

AXIAL = AxialParams(4.5, 10.0, 1.0)


def _held_bytes(integ) -> int:
    """Bytes of the record an integrator holds (flushed chunks, events, working buffers)."""
    return (sum(c.nbytes for c in integ._chunks) + sum(c.nbytes for c in integ._ev_chunks)
            + integ.OUT.nbytes + integ.EV.nbytes + integ.HT.nbytes + integ.HY.nbytes)


def _axial(t_end, **kw):
    integ = AxialIntegrator(AXIAL, **kw)
    integ.advance(t_end)
    return integ, integ.trajectory()


def test_axial_kept_record_does_not_grow_with_t_end():
    (i1, a), (i2, b) = _axial(1000.0, keep=100.0), _axial(10000.0, keep=100.0)
    for tr in (a, b):
        assert not tr.complete and tr.t[-1] - tr.t[0] >= 100.0
        assert tr.t[-1] - tr.t[0] < 100.0 + 0.02  # the window, to within a step
    assert abs(b.t.size - a.t.size) <= 0.01 * a.t.size
    assert b.y.nbytes <= 1.01 * a.y.nbytes and b.events.size <= 1.1 * a.events.size
    # what the integrator holds is the window plus at most one chunk, for either length
    assert _held_bytes(i2) <= 1.05 * _held_bytes(i1)
    assert i2.dropped_nodes > 9 * i1.dropped_nodes > 0
    assert b.window["dropped_nodes"] + b.window["nodes"] == i2.steps + 1


def test_axial_node_cap_and_decimation():
    _, tr = _axial(2000.0, keep=None, keep_nodes=5000)
    assert tr.t.size == 5000 and not tr.complete
    _, full = _axial(400.0)
    _, dec = _axial(400.0, record_stride=10)
    assert dec.window["record_every"] == 10 and dec.complete
    assert dec.t.size < 0.2 * full.t.size  # every 10th node plus the events
    assert full.complete and full.window["dropped_nodes"] == 0


def test_axial_measures_on_the_window_equal_the_full_ones():
    _, full = _axial(400.0)
    _, win = _axial(400.0, keep=250.0)  # the settled half [200, 400] lies inside
    assert full.complete and not win.complete and win.t[0] <= 150.0
    assert measure(win).to_dict() == measure(full).to_dict()


def test_axial_long_run_keeps_a_settled_window_and_says_so():
    integ, tr = _axial(20000.0, keep=1000.0)
    m = measure(tr)
    assert m.t_settle == pytest.approx(19000.0, abs=0.02)
    assert abs(m.period - 6.5904522262) < 1e-8 and m.cycles == 6
    assert tr.window["t_start"] <= 19000.0 and tr.window["t_end"] == pytest.approx(20000.0)
    inv = tr.invariant()
    assert np.isnan(inv[0]) and np.all(np.isfinite(inv[tr.t >= tr.t[0] + AXIAL.tau]))


def _coupled(t_end, keep):
    integ = CoupledIntegrator(load_preset("anti-resonance"), keep=keep)
    integ.advance(t_end)
    return integ, integ.trajectory()


def test_coupled_kept_record_does_not_grow_with_t_end():
    (i1, a), (i2, b) = _coupled(300.0, 50.0), _coupled(3000.0, 50.0)
    assert not a.complete and not b.complete
    assert abs(b.t.size - a.t.size) <= 0.02 * a.t.size
    assert b.y.nbytes + b.fm.nbytes <= 1.02 * (a.y.nbytes + a.fm.nbytes)
    assert _held_bytes(i2) <= 1.05 * _held_bytes(i1)


def test_coupled_metrics_on_the_window_equal_the_full_ones():
    _, full = _coupled(300.0, None)
    _, win = _coupled(300.0, 200.0)
    assert full.complete and not win.complete and win.t[0] <= 150.0
    assert coupled_metrics(win).to_dict() == coupled_metrics(full).to_dict()


def test_cosim_recorder_keeps_a_bounded_decimated_window():
    def run(n, every, keep, step=1e-3):
        r = Recorder(n, step, 0.0, every, keep)
        blk = 997
        rec = np.zeros((blk + 1, 2))
        brec = np.zeros((blk + 1, 1), dtype=np.int32)
        k = 0
        while k <= n:  # rows k..k+count-1 carry their own index
            count = min(blk, n + 1 - k)
            rec[:count, 0] = np.arange(k, k + count)
            r.add(rec, brec, k, count)
            k += count
        return r.result(2, 1)

    t, rec, _, kept = run(10_000, 1, None)
    assert kept["complete"] and t.size == 10_001 and np.array_equal(rec[:, 0], np.arange(10_001))
    t1, rec1, _, k1 = run(100_000, 10, 5.0)
    t2, rec2, _, k2 = run(1_000_000, 10, 5.0)
    assert t1.size == t2.size == 501 and rec2.nbytes == rec1.nbytes
    assert np.all(rec2[:, 0] % 10 == 0) and rec2[-1, 0] == 1_000_000
    assert k2["t_start"] == pytest.approx(995.0) and k2["t_end"] == pytest.approx(1000.0)
    assert not k2["complete"] and k2["record_every"] == 10
    with pytest.raises(ParameterError):
        Recorder(10, 1e-3, 0.0, 0)


def test_refusals_name_the_parameter_before_allocating():
    with pytest.raises(ParameterError) as e:
        AxialIntegrator(AxialParams(1e6, 10.0, 1.0))
    assert e.value.name == "tau" and "GB" in str(e.value)
    with pytest.raises(ParameterError) as e:
        AxialIntegrator(AXIAL, MethodOptions(h=1e-9))
    assert e.value.name == "h"


def fmu_drill(*args):
    return subprocess.run([sys.executable, "-m", "fmu_drill", *args], capture_output=True,
                          text=True, timeout=300)


AX = ["--lambda", "10", "--v0", "1"]


@pytest.mark.parametrize("args,name", [
    (["axial", "simulate", "--tau", "1e6", *AX], "tau"),
    (["analyze", "floquet", "--tau", "1e6", *AX], "tau"),
    (["analyze", "shooting", "--tau", "1e6", *AX], "tau"),
    (["analyze", "fdm", "--tau", "1e6", *AX, "--method", "smooth"], "tau"),
    (["axial", "simulate", "--tau", "4.5", *AX, "--method", "smooth", "--eps", "1e6"], "eps"),
    (["axial", "simulate", "--tau", "4.5", *AX, "--h", "1e-9"], "h"),
    (["coupled", "simulate", "--preset", "anti-resonance", "--h", "1e-9"], "h"),
])
def test_exploding_inputs_are_refused_in_one_line(args, name):
    r = fmu_drill(*args, "--json")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and r.stdout == ""
    assert lines[0].startswith(f"fmu-drill: error: {name} = "), lines[0]
    assert "m = " not in lines[0] and "MemoryError" not in lines[0]


def test_cli_reports_what_was_kept():
    r = fmu_drill("axial", "simulate", "--tau", "4.5", *AX, "--t-end", "3000", "--keep", "500",
                  "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    k = d["kept"]
    assert not k["complete"] and k["keep"] == 500 and k["record_every"] == 1
    assert k["t_start"] <= 2500 and k["t_end"] == pytest.approx(3000)
    assert d["t_settle"] == pytest.approx(2500, abs=0.02) and abs(d["period"] - 6.59045) < 1e-4
    r = fmu_drill("axial", "simulate", "--tau", "4.5", *AX, "--keep", "all", "--json")
    assert json.loads(r.stdout)["kept"]["complete"]
    for cmd in (["axial", "simulate"], ["coupled", "simulate"], ["cosim"]):
        h = fmu_drill(*cmd, "--help").stdout
        assert "--keep" in h and "--record-every" in h


def test_drillbit_fmu_refuses_a_tiny_internal_step(tmp_path_factory):
    """h_internal = 5e-8 s would need a delay history of many GB: the slave logs an error
    naming h_internal and its limit before allocating (the instance stays freeable)."""
    import resource

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE as Logger
    from test_fmu_build import built_fmus

    path = built_fmus(tmp_path_factory)["DrillBit"]
    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="tiny")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []
    cb = fmi2CallbackFunctions()
    cb.logger = Logger(lambda env, inst, status, cat, msg: log.append((status, msg.decode())))
    cb.allocateMemory = defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory
    f._keep = cb
    f.instantiate(callbacks=cb, loggingOn=True)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["h_internal"]], [5e-8])
    try:
        f.exitInitializationMode()
    except Exception:  # noqa: BLE001 - an error status is the expected answer
        pass
    with pytest.raises(Exception):  # noqa: B017 - fmpy raises on the error status
        f.doStep(0.0, 1e-3)
    errors = [m for s, m in log if s >= 3 and "h_internal" in m]
    assert errors and ">=" in errors[0] and "memory budget" in errors[0], log
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 200_000  # kB
    f.terminate()
    f.freeInstance()


@pytest.mark.parametrize("driver", ["axial", "coupled"])
def test_memory_guard_stops_a_run_whose_record_outgrows_the_limit(driver, monkeypatch):
    """A run that keeps everything stops with the driver's IntegrationError, naming the limit,
    once its buffers would pass FMU_DRILL_MEMORY_LIMIT (what a chattering run, with events far
    denser than the step, did to the whole machine before); a trailing window stays below it.
    """
    from fmu_drill.numerics import coupled_integrator as ci
    from fmu_drill.numerics import integrators as ai

    limit = (8 if driver == "axial" else 48) << 20  # > a window plus the working buffers
    monkeypatch.setenv("FMU_DRILL_MEMORY_LIMIT", str(limit))
    if driver == "axial":
        make, err, t_end = ((lambda keep: AxialIntegrator(AXIAL, keep=keep)),
                            ai.IntegrationError, 1e5)
    else:
        p = load_preset("anti-resonance")
        make, err, t_end = (lambda keep: CoupledIntegrator(p, keep=keep)), ci.IntegrationError, 3e3
    full = make(None)
    with pytest.raises(err, match="FMU_DRILL_MEMORY_LIMIT"):
        full.advance(t_end)
    assert full.held_bytes() <= limit  # stopped before passing it
    assert 0 < full.t < t_end
    windowed = make(20.0)
    windowed.advance(t_end)  # the same length with a window: bounded, no error
    assert windowed.held_bytes() <= limit
