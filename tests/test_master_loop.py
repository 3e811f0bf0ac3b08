"""The master's step loop in C (master_loop.c) against its Python loop (FMU_DRILL_MASTER_C=0):
the same FMI calls in the same order, so the same record bit for bit, across working-buffer
wraps, with Booleans, record_every and progress calls; a warning in the middle of a step hands
the rest of that step to Python and the run goes on as in the Python loop."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from test_fmu_build import built_fmus
from test_master_coupling import noisy  # noqa: F401 - the fixture

from fmu_drill.cosim import master as master_mod
from fmu_drill.cosim.master import FmuSpec, Master, Recorder, c_loop
from fmu_drill.cosim.string_system import CONNECTIONS, ORDER, string_starts

H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


@pytest.fixture(autouse=True)
def needs_c_loop():
    if c_loop() is None:
        pytest.skip("no C compiler: the master runs its Python loop only")


def _record_of(run, monkeypatch, c: bool):
    monkeypatch.setenv(master_mod.LOOP_ENV, "1" if c else "0")
    monkeypatch.setattr(Recorder, "BLOCK", 37)  # many working-buffer wraps
    calls = []
    res = run(lambda k, n: calls.append((k, n)))
    return res, calls


def test_c_loop_equals_the_python_loop_bit_for_bit(fmus, monkeypatch):
    starts = string_starts("well-2km", "ztorque", step=H)
    starts["drillbit"]["perturbation"] = 1.0
    specs = [FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
             FmuSpec("drillstring", fmus["DrillString"], starts["drillstring"]),
             FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])]
    rec = ["topdrive.omega_top", "drillstring.torque_top", "drillbit.omega_bit",
           "drillbit.stuck", "drillbit.off_bottom", "drillbit.depth"]

    def run(progress):
        with Master(specs, CONNECTIONS, order=ORDER, record=rec) as m:
            return m.run(0.5, H, progress=progress, record_every=3, keep=0.4)

    (py, py_calls), (cc, c_calls) = (_record_of(run, monkeypatch, c) for c in (False, True))
    assert py.kept == cc.kept and py.kept["rows"] > 100
    assert c_calls == py_calls and len(c_calls) == 100
    np.testing.assert_array_equal(cc.t, py.t)
    for k in py.data:
        np.testing.assert_array_equal(cc[k], py[k], err_msg=k)


def test_a_warning_inside_the_c_loop_is_logged_and_the_run_goes_on(noisy, monkeypatch,  # noqa: F811
                                                                    caplog):
    def run(progress):
        with Master([FmuSpec("a", noisy, {"mode": 0}), FmuSpec("b", noisy, {"mode": 0})],
                    [("a.y", "b.u"), ("b.y", "a.u")], order=["a", "b"]) as m:
            return m.run(80 * H, H, progress=progress)

    with caplog.at_level(logging.WARNING, logger="fmu_drill.cosim.master"):
        (py, _), (cc, _) = (_record_of(run, monkeypatch, c) for c in (False, True))
    warned = [r.getMessage() for r in caplog.records if "fmi2DoStep returned warning" in
              r.getMessage()]
    assert len(warned) == 4  # a and b at their third step, in each loop
    for k in py.data:
        np.testing.assert_array_equal(cc[k], py[k], err_msg=k)
    np.testing.assert_array_equal(cc["b.y"][1:], cc["a.y"][1:] + 1.0)
