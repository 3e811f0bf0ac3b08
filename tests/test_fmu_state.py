"""FMU state of DrillBit and TopDrive through fmpy's low-level API: rollback bit for bit, in
memory and after serialise/deserialise into a fresh instance; bounded memory."""

from __future__ import annotations

import pytest
from fmu2_open import open_fmu2
from test_fmu_build import built_fmus

H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _open(path, name, start=None):
    return open_fmu2(path, name, start)


def _outs(md):
    return [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real" and not v.name.startswith("xdot")]


def _steps(f, vr, md, k0, n, omega=None):
    rows = []
    for k in range(k0, k0 + n):
        if omega is not None:
            f.setReal([vr["omega_top"]], [omega(k)])
        f.doStep(k * H, H)
        rows.append(f.getReal(_outs(md)))
    return rows


def _omega(k):
    return 6.283 + 0.5 * ((k // 37) % 2)  # a square wave: the history carries real information


def test_rollback_reproduces_steps_bit_for_bit_in_memory_and_serialized(fmus):
    f, vr, md = _open(fmus["DrillBit"], "db", {"perturbation": 1.0})
    _steps(f, vr, md, 0, 300, _omega)
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    first = _steps(f, vr, md, 300, 120, _omega)
    f.setFMUstate(state)
    again = _steps(f, vr, md, 300, 120, _omega)
    assert again == first  # exact equality of every output at every step
    # a fresh instance restored from the bytes continues identically
    g, vr2, md2 = _open(fmus["DrillBit"], "db2", {"perturbation": 1.0})
    s2 = g.deSerializeFMUstate(blob)
    g.setFMUstate(s2)
    assert _steps(g, vr2, md2, 300, 120, _omega) == first
    # and the restored state is not the fresh one: without it the run differs
    h, vr3, md3 = _open(fmus["DrillBit"], "db3", {"perturbation": 1.0})
    assert _steps(h, vr3, md3, 0, 120, _omega) != first
    for x, s in ((f, state), (g, s2)):
        x.freeFMUstate(s)
    for x in (f, g, h):
        x.terminate()
        x.freeInstance()


def test_topdrive_rollback_bit_for_bit(fmus):
    f, vr, md = _open(fmus["TopDrive"], "td", {})
    ins = [vr["tau_string"]]

    def run(k0, n):
        rows = []
        for k in range(k0, k0 + n):
            f.setReal(ins, [2000.0 + 300.0 * ((k // 50) % 2)])
            f.doStep(k * H, H)
            rows.append(f.getReal(_outs(md)))
        return rows

    run(0, 200)
    s = f.getFMUstate()
    blob = f.serializeFMUstate(s)
    a = run(200, 100)
    f.setFMUstate(s)
    assert run(200, 100) == a
    s2 = f.deSerializeFMUstate(blob)
    f.setFMUstate(s2)
    assert run(200, 100) == a
    f.freeFMUstate(s)
    f.freeFMUstate(s2)
    f.terminate()
    f.freeInstance()


def test_delay_history_memory_is_bounded(fmus):
    """Serialized state size after 2 s and after 8 s of drilling: the history is trimmed."""
    f, vr, md = _open(fmus["DrillBit"], "mem", {"perturbation": 1.0})
    _steps(f, vr, md, 0, 2000)
    s = f.getFMUstate()
    n2 = len(f.serializeFMUstate(s))
    f.freeFMUstate(s)
    _steps(f, vr, md, 2000, 6000)
    s = f.getFMUstate()
    n8 = len(f.serializeFMUstate(s))
    f.freeFMUstate(s)
    f.terminate()
    f.freeInstance()
    assert n8 < 1.5 * n2, (n2, n8)
