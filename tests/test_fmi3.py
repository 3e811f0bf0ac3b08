"""FMI 3.0 twins of the FMUs (`fmu-drill build --fmi 3`, issue 18 item 2): they validate, run
in fmpy (simulate_fmu and a three-FMU FMI 3.0 loop), give the FMI 2.0 FMUs' results, carry
the string's profiles as float64 arrays, save and restore their state, and refuse wrong calls
with fmi3Error (doStep) or a logged error, never fatal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from test_fmu_build import built_fmus

from fmu_drill.cosim.build3 import build_fmus3, fmu_file, write_fmi3_ssps
from fmu_drill.cosim.master3 import cosimulate3, fmi3_specs
from fmu_drill.cosim.ssp_schema import first_violation
from fmu_drill.cosim.string_system import (
    CONNECTIONS,
    ORDER,
    RECORD,
    make_string_master,
    string_starts,
)
from fmu_drill.cosim.system import CONNECTIONS as TWO
from fmu_drill.cosim.system import drillbit_start, make_master, topdrive_start
from fmu_drill.fmu.slave3 import PROFILE_POINTS, PROFILES

NAMES = ("TopDrive", "DrillBit", "DrillString")
_CACHE: dict = {}


def built3(tmp_path_factory) -> dict:
    if "fmus3" not in _CACHE:
        _CACHE["fmus3"] = build_fmus3(tmp_path_factory.mktemp("fmus3"))
    return _CACHE["fmus3"]


@pytest.fixture(scope="module")
def fmus2(tmp_path_factory):
    return built_fmus(tmp_path_factory)


@pytest.fixture(scope="module")
def fmus3(tmp_path_factory):
    return built3(tmp_path_factory)


def _dir(fmus):
    return next(iter(fmus.values())).parent


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problems(fmus3, name):
    assert fmus3[name].name == fmu_file(name)
    assert validate_fmu(str(fmus3[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_same_variables_as_the_fmi2_fmu(fmus2, fmus3, name):
    """Every FMI 2.0 variable, with its value reference, causality, unit, start and range;
    then time; DrillString adds profile_points and the profiles."""
    md2 = read_model_description(str(fmus2[name]))
    md3 = read_model_description(str(fmus3[name]))
    assert md3.fmiVersion == "3.0" and md3.coSimulation.modelIdentifier == name
    cs = md3.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    v2, v3 = md2.modelVariables, md3.modelVariables
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    for a, b in zip(v2, v3, strict=False):
        assert (a.name, a.valueReference, a.causality, a.unit) == (
            b.name, b.valueReference, b.causality, b.unit), a.name
        assert types[a.type] == b.type, a.name
        assert (a.min, a.max) == (b.min, b.max) or a.type == "Boolean", a.name
        if a.start is not None:
            assert str(a.start).lower() == str(b.start).lower(), a.name
    extra = [(v.name, v.causality) for v in v3[len(v2):]]
    want = [("time", "independent")]
    if name == "DrillString":
        want += [("profile_points", "structuralParameter")] + [(p, "output")
                                                                for p, _, _ in PROFILES]
    assert extra == want
    # the same direct dependencies (FMI 2.0: indices, FMI 3.0: value references)
    dep2 = {u.variable.name: sorted(d.name for d in u.dependencies)
            for u in md2.outputs}
    dep3 = {u.variable.name: sorted(d.name for d in u.dependencies)
            for u in md3.outputs}
    assert {k: v for k, v in dep3.items() if k in dep2} == dep2
    if name == "DrillString":
        with zipfile.ZipFile(fmus3[name]) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        arrays = [v for v in root.find("ModelVariables") if v.find("Dimension") is not None]
        assert {v.get("name") for v in arrays} == {p for p, _, _ in PROFILES}
        vr_points = str(len(v2) + 1)
        assert all(v.find("Dimension").get("valueReference") == vr_points for v in arrays)


def _three(fmus2, fmus3, starts, t_end):
    m = make_string_master(starts, _dir(fmus2))
    try:
        ref = m.run(t_end, 1e-3)
    finally:
        m.close()
    rec = [r for r in RECORD if "drillbit" in starts or not r.startswith("drillbit.")]
    conns = CONNECTIONS if "drillbit" in starts else CONNECTIONS[:2]
    order = [o for o in ORDER if o in starts]
    got = cosimulate3(fmi3_specs(starts, _dir(fmus3)), conns, t_end, 1e-3, order, rec)
    return ref, got, rec


@pytest.mark.parametrize("off_bottom", [False, True], ids=["on bottom", "off bottom"])
def test_three_fmu_fmi3_loop_equals_the_fmi2_system(fmus2, fmus3, off_bottom):
    """The J well (wall friction on every face), SoftSpeed, 1 s at 1 ms: the FMI 3.0 FMUs in
    fmpy's FMU3Slave give the FMI 2.0 system's outputs (measured: identical, bit for bit;
    asserted to 1e-12 of each column's scale)."""
    starts = string_starts("well-j-2500", "softspeed", off_bottom=off_bottom,
                           start="rest" if off_bottom else "steady")
    if not off_bottom:
        starts["drillbit"]["perturbation"] = 0.3
    ref, got, rec = _three(fmus2, fmus3, starts, 1.0)
    worst = 0.0
    for k in rec:
        a, b = np.asarray(ref[k], dtype=float), got[k]
        assert a.shape == b.shape == (1001,), k
        scale = max(np.max(np.abs(a)), 1e-30)
        d = float(np.max(np.abs(a - b))) / scale
        worst = max(worst, d)
        assert d <= 1e-12, (k, d)
    print(f"largest difference / scale: {worst:.3g}")
    moved = got["topdrive.omega_top" if off_bottom else "drillbit.omega_bit"]
    assert np.ptp(moved) > 0.1  # it moved (from rest; the bit perturbed)


def test_two_fmu_system_equals_fmi2(fmus2, fmus3):
    m = make_master("stiff", None, fmus=_dir(fmus2))
    try:
        ref = m.run(0.5, 1e-3)
    finally:
        m.close()
    starts = {"topdrive": topdrive_start("stiff", 6.283), "drillbit": drillbit_start(None)}
    keys = ["topdrive.omega_top", "drillbit.omega_bit", "drillbit.torque_string",
            "drillbit.rop", "drillbit.wob"]
    got = cosimulate3(fmi3_specs(starts, _dir(fmus3)), TWO, 0.5, 1e-3, record=keys)
    for k in keys:
        assert np.array_equal(np.asarray(ref[k]), got[k]), k


def test_simulate_fmu_runs_each_fmi3_fmu_as_its_fmi2_twin(fmus2, fmus3):
    """fmpy.simulate_fmu: the TopDrive with a torque input, the DrillString and the DrillBit
    alone: the same outputs as the FMI 2.0 FMUs."""
    t = np.linspace(0.0, 0.2, 21)
    inp = np.array(list(zip(t, 2000.0 + 5000.0 * (t > 0.05), strict=True)),
                   dtype=[("time", float), ("tau_string", float)])
    cases = {"TopDrive": ({"controller": 0}, inp, ["omega_top", "tau_motor"]),
             "DrillString": ({"omega_init": 6.0, "torque_init": 1500.0}, None,
                             ["torque_top", "omega_bottom", "hook_load"]),
             "DrillBit": ({"perturbation": 0.5}, None, ["omega_bit", "torque_string", "rop"])}
    for name, (start, signal, outs) in cases.items():
        kw = {"stop_time": 0.2, "output_interval": 1e-3, "start_values": start,
              "output": outs, "input": signal}
        r2 = simulate_fmu(str(fmus2[name]), **kw)
        r3 = simulate_fmu(str(fmus3[name]), **kw)
        assert r3.size == r2.size == 201, name
        for k in outs:
            assert np.array_equal(r2[k], r3[k]), (name, k)
        assert np.ptp(r3[outs[0]]) > 0.0, name  # it moved


class Slave3:
    """One FMI 3.0 FMU instance through fmpy, its log kept."""

    def __init__(self, path, name="x"):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list = []
        self.f = FMU3Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                           modelIdentifier=self.md.coSimulation.modelIdentifier,
                           instanceName=name)
        self.f.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg:
                           self.log.append((st, msg.decode())))

    def status(self, fn, *args):
        """(status, result) of one call; the log of this call only."""
        self.log.clear()
        try:
            return 0, getattr(self.f, fn)(*args)
        except FMICallException as exc:
            return exc.status, None

    def start(self, **values):
        self.f.enterInitializationMode(None, 0.0, None)
        for k, v in values.items():
            self.f.setFloat64([self.vr[k]], [v])
        self.f.exitInitializationMode()

    def close(self):
        self.f.terminate()
        self.f.freeInstance()


def test_profiles_along_md(fmus3):
    """Steady rotation at 6 rad/s carrying 1500 N m at the bottom and moving down at 1 mm/s:
    the profiles are that steady state along md (omega 6 everywhere, the torque from the
    bottom torque up to the top torque); their size is profile_points; reading them every
    step changes nothing."""
    runs = []
    for read in (False, True):
        s = Slave3(fmus3["DrillString"])
        assert s.status("setUInt64", [s.vr["profile_points"]], [7])[0] == 0
        s.start(omega_init=6.0, torque_init=1500.0, velocity_init=1e-3, omega_top=6.0,
                torque_bottom=1500.0, velocity_bottom=1e-3)
        vrs = [s.vr[p] for p, _, _ in PROFILES]
        tops = [s.vr[k] for k in ("torque_top", "omega_bottom", "hook_load")]
        rows = []
        for k in range(50):
            s.f.doStep(k * 1e-3, 1e-3)
            if read:
                prof = np.array(s.f.getFloat64(vrs, 7 * len(vrs))).reshape(len(vrs), 7)
            rows.append(s.f.getFloat64(tops))
        prof = np.array(s.f.getFloat64(vrs, 7 * len(vrs))).reshape(len(vrs), 7)
        top = s.f.getFloat64(tops)
        assert s.status("setUInt64", [s.vr["profile_points"]], [9])[0] == 3
        assert "can be set only before" in s.log[0][1]
        s.close()
        runs.append(np.array(rows))
    assert np.array_equal(runs[0], runs[1])
    md, torque, omega, force, vel = prof
    assert md[0] == 0.0 and 2800.0 < md[-1] < 3000.0 and np.all(np.diff(md) > 0)
    assert np.allclose(omega, 6.0, rtol=1e-4)  # steady (the top cell: 2.5e-5 off)
    assert np.allclose(vel, 1e-3, rtol=1e-4)
    assert np.all(np.diff(torque) < 0)  # the drag torque grows upwards
    assert abs(torque[-1] - 1500.0) < 0.02 * (top[0] - 1500.0)  # within a cell of the bit
    assert abs(torque[0] - top[0]) < 0.02 * (top[0] - 1500.0)
    assert np.all(np.isfinite(force))


def test_profile_points_range_and_default(fmus3):
    s = Slave3(fmus3["DrillString"])
    vr = s.vr["profile_points"]
    assert s.f.getUInt64([vr]) == [PROFILE_POINTS[3]]
    st, _ = s.status("setUInt64", [vr], [1])
    assert st == 3 and "profile_points = 1 is out of range" in s.log[0][1]
    assert s.f.getUInt64([vr]) == [PROFILE_POINTS[3]]
    s.start()
    got = s.f.getFloat64([s.vr["omega_profile"]], PROFILE_POINTS[3])
    assert len(got) == PROFILE_POINTS[3]
    s.close()


def test_wrong_calls_are_refused_never_fatal(fmus3):
    """Every wrong call returns fmi3Error with its message logged (the status guard,
    fmi3_guard.c, raises pythonfmu3's fmi3OK to the worst status the slave logged), a step
    with a bad input fmi3Discard; the instance keeps working."""
    s = Slave3(fmus3["TopDrive"])
    vr = s.vr
    assert s.status("doStep", 0.0, 1e-3)[0] == 3
    assert "called in state instantiated" in s.log[0][1]
    cases = [("setFloat64", [vr["omega_top"]], [1.0], "omega_top is an output"),
             ("getFloat64", [999], None, "unknown value reference 999"),
             ("getFloat64", [vr["controller"]], None, "is Int32, not Float64"),
             ("getBoolean", [vr["J"]], None, "is Float64, not Boolean")]
    for fn, vrs, vals, words in cases:
        st, _ = s.status(fn, vrs, *([vals] if vals is not None else []))
        assert st == 3 and s.log and s.log[0][0] == 3 and words in s.log[0][1], (fn, s.log)
    s.f.enterInitializationMode(None, 0.0, None)
    s.f.setFloat64([vr["J"]], [-1.0])
    assert s.status("exitInitializationMode")[0] == 3
    assert "parameter J = -1.0 is out of range" in s.log[0][1]
    assert s.status("doStep", 0.0, 1e-3)[0] == 3  # still in initialization mode
    s.f.setFloat64([vr["J"]], [500.0])
    assert s.status("exitInitializationMode")[0] == 0 and not s.log
    for args in ((-1.0, 1e-3), (0.0, float("nan")), (0.0, -1.0)):
        assert s.status("doStep", *args)[0] == 3, args
    s.f.setFloat64([vr["tau_string"]], [float("nan")])
    assert s.status("doStep", 0.0, 1e-3)[0] == 2 and "not finite" in s.log[0][1]
    s.f.setFloat64([vr["tau_string"]], [100.0])
    assert s.status("doStep", 0.0, 1e-3)[0] == 0
    assert s.f.getFloat64([vr["time"]]) == [1e-3]
    st, _ = s.status("setFMUState", s.f.deserializeFMUState(b"garbage" * 10))
    assert st == 3 and "not a serialised fmu-drill FMU state" in s.log[0][1]
    st, _ = s.status("setFloat64", [vr["J"]], [600.0])
    assert st == 3 and "parameter J is fixed" in s.log[0][1]
    assert s.status("doStep", 1e-3, 1e-3)[0] == 0  # unchanged, still running
    s.close()


_UNIMPLEMENTED = r"""
import ctypes, sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
path = sys.argv[1]
md = read_model_description(path)
log = []
f = FMU3Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="TopDrive",
              instanceName="u")
f.instantiate(loggingOn=True, logMessage=lambda e, s, c, m: log.append((s, m.decode())))
f.enterInitializationMode(None, 0.0, None)
f.exitInitializationMode()
calls = [("getFloat32", ([1],)), ("setInt8", ([1], [1])), ("getUInt32", ([1],)),
         ("getBinary", ([1],)), ("getClock", ([1],)),
         ("getDirectionalDerivative", ([16], [14], [1.0]))]
for name, args in calls:
    log.clear()
    try:
        getattr(f, name)(*args)
        print(name, 0)
    except FMICallException as exc:
        print(name, exc.status, log[-1][1] if log else "")
lib = ctypes.CDLL(f.dll._name)  # the same library, without fmpy's argtypes
for raw in ("fmi3GetNumberOfContinuousStates", "fmi3EnterEventMode", "fmi3SetTime"):
    fn = getattr(lib, raw)
    fn.restype = ctypes.c_int
    print(raw, fn(ctypes.c_void_p(f.component), ctypes.c_double(0.0)))
f.doStep(0.0, 1e-3)
print("time", f.getFloat64([md.modelVariables[-1].valueReference])[0])
f.terminate()
f.freeInstance()
"""


def test_unimplemented_functions_are_refused_not_a_crash(fmus3):
    """pythonfmu3 throws a C++ exception out of 34 functions (std::terminate: the host
    aborts); through the guard each returns fmi3Error with a message, and the instance keeps
    working (run in a fresh process: a regression would kill it)."""
    r = subprocess.run([sys.executable, "-c", _UNIMPLEMENTED, str(fmus3["TopDrive"])],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = dict(ln.split(" ", 1) for ln in r.stdout.strip().splitlines())
    for name in ("getFloat32", "setInt8", "getUInt32", "getBinary", "getClock",
                 "getDirectionalDerivative"):
        assert lines[name].startswith("3 "), (name, lines[name])
        assert "refused: this FMU" in lines[name], lines[name]
    for raw in ("fmi3GetNumberOfContinuousStates", "fmi3EnterEventMode", "fmi3SetTime"):
        assert lines[raw] == "3", (raw, lines[raw])
    assert float(lines["time"]) == 1e-3


@pytest.mark.parametrize("name", ["DrillBit", "DrillString"])
def test_state_save_restore_in_memory_and_serialised(fmus3, name):
    """Saved mid-run, restored (in memory, and serialised into a fresh instance): the next
    200 steps again, bit for bit."""
    s = Slave3(fmus3[name], "a")
    outs = [v.valueReference for v in s.md.modelVariables if v.causality == "output"
            and v.type == "Float64" and not v.dimensions]
    inputs = {"DrillBit": {}, "DrillString": {"omega_top": 6.5, "torque_bottom": 1800.0}}
    s.start(**({"perturbation": 0.5} if name == "DrillBit" else
               {"omega_init": 6.0, "torque_init": 1500.0}), **inputs[name])

    def run(inst, k0, n):
        rows = []
        for k in range(k0, k0 + n):
            inst.doStep(k * 1e-3, 1e-3)
            rows.append(inst.getFloat64(outs))
        return np.array(rows)

    run(s.f, 0, 100)
    state = s.f.getFMUState()
    blob = s.f.serializeFMUState(state)
    first = run(s.f, 100, 200)
    s.f.setFMUState(state)
    again = run(s.f, 100, 200)
    assert np.array_equal(first, again)
    t = Slave3(fmus3[name], "b")
    t.start(**inputs[name])
    t.f.setFMUState(t.f.deserializeFMUState(blob))
    assert not [m for st, m in t.log if st >= 2], t.log
    fresh = run(t.f, 100, 200)
    assert np.array_equal(first, fresh)
    assert np.ptp(first[:, 0]) > 0.0
    s.f.freeFMUState(state)
    s.close()
    t.close()


def test_the_fmi3_ssp_files_are_schema_valid_and_name_the_fmi3_fmus(fmus3, tmp_path):
    files = write_fmi3_ssps(tmp_path, _dir(fmus3))
    assert set(files) == {"DrillingSystem", "StringDrillingSystem", "StringOffBottomSystem",
                          "StringMotorSystem"}
    for name, path in files.items():
        with zipfile.ZipFile(path) as z:
            ssd = z.read("SystemStructure.ssd")
            members = set(z.namelist())
        assert first_violation(ssd) is None, name
        fmus = {n for n in members if n.endswith(".fmu")}
        assert fmus and all(n.endswith("_fmi3.fmu") for n in fmus), (name, fmus)
        for n in fmus:
            assert f'source="{n}"'.encode() in ssd


def test_cli_build_fmi3_and_refuses_another_version(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "build", "--fmi", "3", "--out",
                        str(out)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [fmu_file(n) for n in (*NAMES, "MudMotor")] + [
            "DrillingSystem_fmi3.ssp", "StringDrillingSystem_fmi3.ssp",
            "StringOffBottomSystem_fmi3.ssp", "StringMotorSystem_fmi3.ssp"])
    for v in ("1", "4", "2.0", "three"):
        r = subprocess.run([sys.executable, "-m", "fmu_drill", "build", "--fmi", v, "--out",
                            str(tmp_path / "no")], capture_output=True, text=True, timeout=300)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "--fmi" in r.stderr and "Traceback" not in r.stderr
        assert not (tmp_path / "no").exists()


_HOST = r"""
import sys
from fmu_drill.cosim.master3 import cosimulate3, fmi3_specs
from fmu_drill.cosim.string_system import CONNECTIONS, ORDER, RECORD, string_starts
r = cosimulate3(fmi3_specs(string_starts("well-3km", "softspeed"), sys.argv[1]), CONNECTIONS,
                0.05, 1e-3, ORDER, RECORD)
print(r["drillbit.omega_bit"][-1])
"""


def test_fresh_hosts_exit_cleanly(fmus3):
    """pythonfmu3 keeps its Python state as pythonfmu 0.7 did (reset in a library destructor,
    which with pythonfmu 0.7 ran after exit's static destructors: heap corruption at exit in
    some hosts); the guard resets it first. Eight fresh host processes running the three FMI
    3.0 FMUs all exit with status 0 and the same answer. (Without the guard: 16 of 16 exited
    cleanly too in this session's check; the reset is kept for the same code pattern.)"""
    env = {**os.environ, "FMU_DRILL_NO_NUMBA": "1"}
    outs = set()
    for _ in range(8):
        r = subprocess.run([sys.executable, "-c", _HOST, str(_dir(fmus3))], env=env,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, (r.returncode, r.stderr[-1500:])
        outs.add(r.stdout.strip())
    assert len(outs) == 1, outs


def test_fmi3_ssp_runs_as_the_fmi2_ssp(fmus2, fmus3, tmp_path):
    """The three-FMU SSP file with the FMI 3.0 FMUs (run_ssp3: read and checked as cosim
    --ssp reads a file) gives the FMI 2.0 SSP file's run (run_ssp) bit for bit; so does
    ``cosim --ssp`` on it (run_system3: its summary's final values, every 5th point of the
    last 0.1 s kept); run_ssp, which takes FMI 2.0 only, refuses it pointing to both; a value
    out of an FMI 3.0 FMU's range is refused before any FMU starts."""
    from fmu_drill.cosim.master3 import run_ssp3
    from fmu_drill.cosim.ssp import system_description
    from fmu_drill.cosim.ssp_reader import read_ssp, run_ssp
    from fmu_drill.cosim.string_system import write_string_ssp
    from fmu_drill.errors import ParameterError

    files = write_fmi3_ssps(tmp_path, _dir(fmus3))
    for path in files.values():  # every file's values and connections fit its FMUs
        read_ssp(path, fmi="3.0").close()
    starts = string_starts("well-3km", "softspeed")
    two = write_string_ssp(tmp_path / "fmi2.ssp", starts, _dir(fmus2))
    got = run_ssp3(files["StringDrillingSystem"], 0.3, 1e-3, record=RECORD)
    ref, _ = run_ssp(two, 0.3, 1e-3, record=RECORD, keep=None)
    for k in RECORD:
        assert np.array_equal(np.asarray(ref[k]), got[k]), k
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "cosim", "--ssp",
                        str(files["StringDrillingSystem"]), "--t-end", "0.3", "--json",
                        "--keep", "0.1", "--record-every", "5", "--out",
                        str(tmp_path / "run3.npz")], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["fmi"] == "3.0" and summary["steps"] == 300
    for k in RECORD:
        assert summary["final"][k] == float(ref[k][-1]), k
    kept = summary["kept"]
    assert kept["rows"] == 21 and kept["t_start"] == pytest.approx(0.2)
    assert not kept["complete"]
    saved = np.load(tmp_path / "run3.npz")
    for k in RECORD:  # the kept points are the FMI 2.0 run's every 5th of the last 0.1 s
        assert np.array_equal(saved[k.replace(".", "__")], np.asarray(ref[k])[200::5]), k
    with pytest.raises(ParameterError, match=r"run_ssp3 or cosim --ssp"):
        run_ssp(files["DrillingSystem"], 0.01)
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("SystemStructure.ssd", system_description(
            {"topdrive": {"J": -5.0}}, 1.0, {"topdrive": fmu_file("TopDrive"),
                                             "drillbit": fmu_file("DrillBit")}))
        for n in ("TopDrive", "DrillBit"):
            z.write(fmus3[n], f"resources/{fmu_file(n)}")
    with pytest.raises(ParameterError, match=r"topdrive\.J = -5\.0.*min/max"):
        read_ssp(bad, fmi="3.0")


def test_each_fmi3_script_is_rendered_with_its_own_names(fmus3):
    """The FMI 3.0 scripts: the FMI 3.0 template with the FMI 2.0 template's loader, module
    and bundle names of their own (not the FMI 2.0 FMU's: both run in one host)."""
    from fmu_drill.cosim.build import SLAVES
    from fmu_drill.cosim.build3 import closures3, render_script3

    seen = set()
    for name, path in fmus3.items():
        with zipfile.ZipFile(path) as z:
            module = z.read("resources/slavemodule.txt").decode()
            script = z.read(f"resources/{module}.py").decode()
            names = set(z.namelist())
        assert module == f"fmu_drill_{name.lower()}_slave3"
        assert script == render_script3(name) and "__fmu_" not in script
        runtime = f"_fmu_drill_rt3_{name.lower()}"
        assert f'_RUNTIME = "{runtime}"' in script and SLAVES[name].runtime(name) not in script
        assert f"\nclass {name}(Fmi3Slave):" in script
        bundled = {n.removeprefix("resources/") for n in names
                   if n.startswith("resources/fmu_drill/") and n.endswith(".py")}
        assert bundled == set(closures3((name,))[name].relative())
        assert "fmu_drill/fmu/slave3.py" in bundled
        assert "resources/pythonfmu/fmi2slave.py" in names
        assert f"binaries/x86_64-linux/{name}_pythonfmu3.so" in names  # the guard in front
        seen.add((module, runtime))
    assert len(seen) == len(SLAVES)


def test_cosim_ssp_refuses_a_system_of_two_fmi_versions(fmus2, fmus3, tmp_path, capsys):
    """An SSP file whose FMUs are FMI 2.0 and FMI 3.0: one line naming the second FMU and the
    first's version, exit 2, before any FMU starts; a --record pattern that matches no
    output of an FMI 3.0 system likewise."""
    from cli_checks import assert_one_line, run_cli

    from fmu_drill.cosim.ssp import system_description

    mixed = tmp_path / "mixed.ssp"
    with zipfile.ZipFile(mixed, "w") as z:
        z.writestr("SystemStructure.ssd", system_description(
            {"topdrive": {}}, 1.0, {"topdrive": fmus2["TopDrive"].name,
                                    "drillbit": fmu_file("DrillBit")}))
        z.write(fmus2["TopDrive"], f"resources/{fmus2['TopDrive'].name}")
        z.write(fmus3["DrillBit"], f"resources/{fmu_file('DrillBit')}")
    rc, out, err = run_cli(["cosim", "--ssp", str(mixed), "--t-end", "0.01"], capsys)
    assert_one_line(rc, err, "component drillbit", "FMI 2.0 co-simulation FMU",
                    "as topdrive is")
    files = write_fmi3_ssps(tmp_path, _dir(fmus3))
    rc, out, err = run_cli(["cosim", "--ssp", str(files["DrillingSystem"]), "--t-end",
                            "0.01", "--record", "nosuch.*"], capsys)
    assert_one_line(rc, err, "--record", "nosuch.*")


@pytest.mark.parametrize("sig,rc,msg", [("INT", 130, "fmu-drill: interrupted\n"),
                                        ("TERM", 143, "fmu-drill: terminated\n")])
def test_a_signal_during_an_fmi3_ssp_run_is_taken_between_steps(fmus3, tmp_path, sig, rc,
                                                                  msg):
    """cosim --ssp of an FMI 3.0 file: Ctrl-C or SIGTERM is taken between two steps (never
    inside an FMU's Python slave, where it broke the instance and ended in a traceback):
    one line, exit 130 or 143, no partial --out, and nothing left in the temporary folder
    (the SSP archive's and the FMUs' extractions removed)."""
    import signal
    import time

    files = write_fmi3_ssps(tmp_path, _dir(fmus3))
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "fmu_drill", "cosim", "--ssp",
                             str(files["StringDrillingSystem"]), "--t-end", "1000", "--json",
                             "--out", "run.npz"], cwd=work,
                            env={**os.environ, "TMPDIR": str(tmp)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(8.0)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(getattr(signal, f"SIG{sig}"))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == rc and err == msg and out == "", err[-2000:]
    assert list(work.iterdir()) == []
    assert list(tmp.iterdir()) == []
