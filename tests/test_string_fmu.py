"""DrillString.fmu: fmpy validate, model structure, the core bit for bit, complete state
(rollback in memory and serialised), bad parameters refused with their name, no numba inside,
libcosim runs it."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.validation import validate_fmu
from test_fmu_build import built_fmus

from fmu_drill.cosim.string_system import string_values
from fmu_drill.numerics.string_kernel import DrillStringModel
from fmu_drill.physics.string import load_string_preset

H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _open(path, start=None, name="ds", init=True):
    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log: list = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: log.append(
        (st, msg.decode())))
    cb.allocateMemory = defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory
    f._keep = cb
    f.instantiate(callbacks=cb, loggingOn=True)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in (start or {}).items():
        if isinstance(v, bool):
            f.setBoolean([vr[k]], [v])
        elif isinstance(v, int):
            f.setInteger([vr[k]], [v])
        else:
            f.setReal([vr[k]], [v])
    if init:
        f.exitInitializationMode()
    return f, vr, md, log


def _close(*fs):
    for f in fs:
        f.terminate()
        f.freeInstance()


OUTS = ("torque_top", "omega_bottom", "phi_top", "phi_bottom", "twist", "energy",
        "force_bottom", "hook_load", "velocity_top", "z_top", "z_bottom")
INS = ("omega_top", "torque_bottom", "velocity_bottom", "velocity_hook")


def _inputs(k):
    """Square waves on every input (torsion: top speed, bit torque; axial: bit velocity,
    hook velocity)."""
    return (6.283 + 0.4 * ((k // 53) % 2), 4000.0 + 1500.0 * ((k // 71) % 2),
            0.004 + 0.01 * ((k // 37) % 2), 0.004 + 0.002 * ((k // 89) % 2))


def _run(f, vr, k0, n):
    rows = []
    for k in range(k0, k0 + n):
        f.setReal([vr[i] for i in INS], list(_inputs(k)))
        f.doStep(k * H, H)
        rows.append(f.getReal([vr[o] for o in OUTS]))
    return rows


def test_fmpy_validate_and_structure(fmus):
    assert validate_fmu(str(fmus["DrillString"])) == []
    with zipfile.ZipFile(fmus["DrillString"]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        names = z.namelist()
    assert root.find("CoSimulation").get("canSerializeFMUstate") == "true"
    svs = root.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    deps = {svs[int(u.get("index")) - 1].get("name"): set(u.get("dependencies").split())
            for u in root.find("ModelStructure").find("Outputs")}
    feed = {str(index["omega_top"]), str(index["torque_bottom"])}
    assert deps["torque_top"] == feed and deps["omega_bottom"] == feed
    assert deps["phi_top"] == set()
    units = {sv.get("name"): sv.find("Real").get("unit") for sv in svs if sv.find("Real")
             is not None}
    assert units["torque_top"] == "N.m" and units["density_1"] == "kg/m3"
    assert any("_string_aot_ext" in n for n in names)  # the stepper compiled ahead of time
    assert not any("_coupled_aot_ext" in n for n in names)


@pytest.mark.parametrize("compiled,hook", [(True, 0), (False, 0), (True, 1), (False, 1)])
def test_fmu_equals_the_core_bit_for_bit(fmus, compiled, hook):
    """Torsional and axial outputs against DrillStringModel, hook load or hook velocity held
    (the waves started by the input steps cross the string and its section change)."""
    p = load_string_preset("well-3km")
    start = {**string_values(p.string), "omega_init": 6.283, "torque_init": 4000.0,
             "velocity_init": 0.004, "force_init": 45e3, "hook": hook,
             "compiled_kernel": compiled}
    f, vr, md, log = _open(fmus["DrillString"], start)
    assert ("compiled ahead of time" in log[0][1]) == compiled
    rows = _run(f, vr, 0, 1300)
    _close(f)
    m = DrillStringModel(p.string, dt=H, hook=("load", "velocity")[hook])
    m.set_steady(6.283, 4000.0, 0.004, 45e3)
    ref = []
    for k in range(1300):
        w, tb, vb, vh = _inputs(k)
        m.set_inputs(omega_top=w, torque_bottom=tb, velocity_bottom=vb,
                     velocity_hook=vh if hook else None)
        m.advance((k + 1) * H)
        o = m.outputs()
        ref.append([o["torque_top"], o["omega_bottom"], o["phi_top"], o["phi_bottom"],
                    o["twist"], m.energy()] + [o[k] for k in OUTS[6:]])
    assert rows == ref
    fb = np.array(ref)[:, 6]
    assert np.ptp(fb) > 1e3  # the bit's velocity steps load the bit: Z_a dv


def test_rollback_bit_for_bit_in_memory_and_serialized(fmus):
    f, vr, md, _ = _open(fmus["DrillString"], {"torque_init": 4000.0})
    _run(f, vr, 0, 700)  # the waves have crossed the string: every cell carries information
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    first = _run(f, vr, 700, 200)
    f.setFMUstate(state)
    assert _run(f, vr, 700, 200) == first
    g, vr2, _, _ = _open(fmus["DrillString"], {"torque_init": 4000.0}, "ds2")
    s2 = g.deSerializeFMUstate(blob)
    g.setFMUstate(s2)
    assert _run(g, vr2, 700, 200) == first
    f.freeFMUstate(state)
    g.freeFMUstate(s2)
    _close(f, g)
    # every cell of both invariants of both families (934 torsional, 574 axial cells)
    assert len(blob) > 2 * (934 + 574) * 8


@pytest.mark.parametrize("start, name", [
    ({"length_1": -5.0}, "length_1"),
    ({"id_2": 0.2}, "id_2"),
    ({"n_sections": 9}, "n_sections"),
    ({"young_modulus_2": 0.0}, "young_modulus_2"),
    ({"axial_damping_1": -1.0}, "axial_damping_1"),
    ({"hook": 1, "n_sections": 1, "length_1": 0.0}, "hook"),
    ({"od_1": 0.0}, "od_1"),
    ({"density_2": -1.0}, "density_2"),
    ({"dt": 0.0}, "dt"),
])
def test_bad_parameters_refused_with_their_name(fmus, start, name):
    """Refused at fmi2ExitInitializationMode (fmi2Error, the cause logged); a doStep after
    it is refused too; the instance can still be terminated and freed."""
    f, vr, md, log = _open(fmus["DrillString"], start, init=False)
    with pytest.raises(FMICallException) as e:
        f.exitInitializationMode()
    assert e.value.status == 3
    msgs = [m for st, m in log if st >= 2]
    assert msgs and name in msgs[0], log
    with pytest.raises(FMICallException):
        f.doStep(0.0, H)
    _close(f)


def test_zero_length_string_passes_through(fmus):
    """Torsion: the bit torque to the top, the top speed to the bit; axial (hook load held):
    the initial force (the weight on bit) to the bit whatever the bit's velocity."""
    f, vr, md, _ = _open(fmus["DrillString"], {"n_sections": 1, "length_1": 0.0,
                                                "torque_init": 3000.0, "force_init": 45e3})
    f.setReal([vr["omega_top"], vr["torque_bottom"], vr["velocity_bottom"]], [5.0, 2500.0,
                                                                               0.02])
    f.doStep(0.0, H)
    tt, wb, fb, vt = f.getReal([vr["torque_top"], vr["omega_bottom"], vr["force_bottom"],
                                vr["velocity_top"]])
    assert (tt, wb, fb, vt) == (2500.0, 5.0, 45e3, 0.02)
    _close(f)


def test_no_numba_inside_the_fmu_in_a_fresh_host(fmus, tmp_path):
    """A host that imports only fmpy: the FMU runs the compiled stepper, imports no numba or
    llvmlite, and the process exits cleanly."""
    code = textwrap.dedent(f"""
        import sys
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmus["DrillString"])!r}, stop_time=0.2, output_interval=1e-3,
                         output=["torque_top"])
        assert len(r) > 100
        bad = [m for m in ("numba", "llvmlite", "fmu_drill") if m in sys.modules]
        print("BAD", bad)
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "BAD []" in p.stdout


def test_libcosim_runs_the_drillstring_like_fmpy(fmus):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from fmu_drill.cosim.master import FmuSpec, Master

    ex = CosimExecution.from_step_size(step_size=1_000_000)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus["DrillString"]),
                                             instance_name="drillstring"))
    vs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    ex.real_initial_value(idx, vs["omega_top"], 7.0)
    ex.real_initial_value(idx, vs["torque_bottom"], 3000.0)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    got = []
    for _ in range(300):
        ex.step()
        got.append(obs.last_real_values(idx, [vs["torque_top"], vs["omega_bottom"]]))
    with Master([FmuSpec("drillstring", fmus["DrillString"], {"omega_top": 7.0,
                                                              "torque_bottom": 3000.0})], [],
                algorithm="jacobi", record=["drillstring.torque_top",
                                            "drillstring.omega_bottom"]) as m:
        r = m.run(0.3, 1e-3)
    ref = np.column_stack([r["drillstring.torque_top"][1:], r["drillstring.omega_bottom"][1:]])
    np.testing.assert_allclose(np.array(got), ref, rtol=1e-12, atol=0)
    # the speed step at the top (7 against 6.283 rad/s) is a torque wave Z (7 - 6.283)
    assert np.all(ref[:, 0] > 200.0) and np.ptp(ref[:, 0]) > 0.5


_SCENARIO = """
import numpy as np
from fmu_drill.numerics.string_kernel import StringModel
from fmu_drill.physics.string import DrillString, Section


def scenario(top, bottom, kind, kernel=None):
    s = DrillString((Section(300.0, 0.127, 0.1086, damping=0.3, axial_damping=0.2),
                     Section(120.0, 0.168, 0.0714, damping=0.1, axial_damping=0.1),
                     Section(50.0, 0.2, 0.07, damping=0.0)), end_inertia=25.0)
    m = StringModel(s, dt=s.travel_time_of(kind) / 40, top=top, bottom=bottom, kind=kind)
    if kernel is not None:
        m.use_kernel(kernel)
    m.set_steady(6.0, 3000.0)
    m.a[:] += 0.01 * np.random.default_rng(3).standard_normal(m.n)
    rng = np.random.default_rng(4)
    t, out = 0.0, []
    for _ in range(150):  # 1-3 steps of CFL 1, and in 30 % of the calls one of CFL < 1
        span = int(rng.integers(1, 4)) + (0.0 if rng.random() < 0.7 else rng.uniform(0.2, 0.9))
        m.set_inputs(omega_top=rng.normal(6.0, 0.3), torque_top=rng.normal(3000, 200),
                     torque_bottom=rng.normal(3000, 200), omega_bottom=rng.normal(6.0, 0.3))
        t += span * m.dt
        m.advance(t)
        out.append(m.output_values())
    return np.concatenate([m.get_state(), np.ravel(out)])
"""
CASES = [("velocity", "torque", "torsional"), ("torque", "torque", "torsional"),
         ("torque", "velocity", "axial"), ("velocity", "velocity", "axial")]


def test_the_stepper_is_one_definition_compiled_ahead_of_time_jit_or_plain(tmp_path):
    """string_stepper compiled ahead of time (the DrillString FMU's extension), by numba's
    JIT (the host) and run as plain Python (FMU_DRILL_NO_NUMBA=1: an FMU without the
    extension): equal bit for bit on a small string with damping, two section changes, an
    end inertia or an imposed bottom velocity, steps of CFL 1 and below, imposed top speed
    or torque, both wave families (the state and every output)."""
    import importlib.util

    from fmu_drill.cosim.build import aot_kernel
    from fmu_drill.numerics.string_aot import EXT

    path = aot_kernel(fmu="DrillString")
    assert path is not None
    spec = importlib.util.spec_from_file_location(EXT, path)
    ext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext)
    ns: dict = {}
    exec(_SCENARIO, ns)  # noqa: S102 - the scenario is this file's own code
    code = _SCENARIO + textwrap.dedent(f"""
        out = [scenario(*case) for case in {CASES!r}]
        np.save({str(tmp_path / "plain.npy")!r}, np.concatenate(out))
    """)
    env = dict(__import__("os").environ, FMU_DRILL_NO_NUMBA="1")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=300)
    plain = np.load(tmp_path / "plain.npy")
    jit = np.concatenate([ns["scenario"](*case) for case in CASES])
    aot = np.concatenate([ns["scenario"](*case, kernel=(ext.advance, ext.outputs, ext.logical))
                          for case in CASES])
    assert np.array_equal(jit, aot) and np.array_equal(jit, plain)
    assert np.ptp(jit) > 1.0  # it moves
