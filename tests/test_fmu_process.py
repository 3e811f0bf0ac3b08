"""The DrillBit FMU in fresh host processes: it runs its ahead-of-time compiled kernel, no numba
JIT (numba and llvmlite are not even imported), and the host exits cleanly.

With numba JIT-compiled kernels inside the FMU the host aborted at exit (glibc "corrupted
double-linked list", status 134) in 9 to 19 of 60 fresh processes, the pythonfmu reference
workaround notwithstanding; without numba in none; with the kernel compiled ahead of time
(numba.pycc, a plain extension module) in 0 of 200 (docs/fmi.md). The abort was triggered most
reliably by a garbage collection after fmpy had unloaded the FMU's library (12 of 16 runs), so
each process here does exactly that. At a per-run abort rate of 0.15 the chance that 16 clean
runs hide it is 0.85**16 = 7 %; at the measured 0.3, 0.3 %.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor

import pytest
from test_fmu_build import built_fmus

RUNS = 16

_CHILD = textwrap.dedent("""
    import gc, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path, n_inst = sys.argv[1], int(sys.argv[2])
    md = read_model_description(path)
    d = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fs = []
    for i in range(n_inst):
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName=f"db{i}",
                      modelIdentifier=md.coSimulation.modelIdentifier)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.setReal([vr["perturbation"]], [1.0])
        f.exitInitializationMode()
        fs.append(f)
    for k in range(200):
        for f in fs:
            f.setReal([vr["omega_top"]], [6.283])
            f.doStep(k * 1e-3, 1e-3)      # fmpy raises on an error status
    w = fs[0].getReal([vr["omega_bit"]])[0]
    jit = sys.modules["_fmu_drill_rt_drillbit.jit"]
    aot = "_fmu_drill_rt_drillbit.numerics._coupled_aot_ext_rgd" in sys.modules
    print("aot", aot, "numba-in-fmu", jit.ENABLED, "numba-imported", "numba" in sys.modules,
          "llvmlite-imported", "llvmlite" in sys.modules, "w", w)
    for f in fs:
        f.terminate()
        f.freeInstance()          # fmi2FreeInstance, then fmpy unloads the library
    gc.collect()                  # collect the slave after the unload (the abort trigger)
""")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _run(args):
    path, n_inst = args
    p = subprocess.run([sys.executable, "-c", _CHILD, str(path), str(n_inst)],
                       capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr[-300:]


def test_drillbit_fmu_runs_aot_kernel_without_numba_and_every_fresh_host_exits_with_status_0(
        fmus):
    """16 fresh processes (every fourth with two instances): exit status 0 in all of them."""
    jobs = [(fmus["DrillBit"], 2 if k % 4 == 3 else 1) for k in range(RUNS)]
    with ThreadPoolExecutor(2) as ex:
        results = list(ex.map(_run, jobs))
    statuses = [rc for rc, _, _ in results]
    assert statuses == [0] * RUNS, [(rc, err) for rc, _, err in results if rc][:3]
    for _, out, _ in results:
        # the host has numba installed, yet the FMU neither JIT-compiles nor imports it (or
        # llvmlite): the compiled kernel is the plain extension module shipped in the FMU
        assert ("aot True numba-in-fmu False numba-imported False llvmlite-imported False"
                in out), out
        w = float(out.split()[-1])
        assert 0.0 <= w < 20.0, w      # a running drill bit [rad/s], not a diverged state


def test_host_exit_touches_no_freed_memory_under_valgrind(fmus, tmp_path):
    """The exit of a host that still has the FMU's pythonfmu library loaded: pythonfmu 0.7
    resets its Python state in a destructor function after exit() has run its C++ static
    destructors, a write into a freed block that corrupted the heap in some fresh hosts
    ("corrupted double-linked list", seen in a full suite run). The guard now resets that
    state first (fmi2_guard.c, release_core_state). Valgrind's memcheck finds the freed read
    in every run without the fix (1 error in finalizePythonInterpreter, DrillBit and
    DrillString), none with it; ld.so's own reports (strncmp in dl-load) are not ours."""
    import shutil

    vg = shutil.which("valgrind")
    if vg is None:
        if os.environ.get("CI") == "true":
            pytest.fail("valgrind is required under CI (.ci/run installs it)")
        pytest.skip("valgrind not installed")
    script = tmp_path / "child.py"
    script.write_text(_CHILD)
    env = dict(os.environ, PYTHONMALLOC="malloc")
    xml = tmp_path / "vg.xml"
    p = subprocess.run([vg, "--error-limit=no", "--num-callers=40", "--xml=yes",
                        f"--xml-file={xml}", sys.executable, str(script),
                        str(fmus["DrillBit"]), "2"], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "aot True" in p.stdout  # the child ran the FMU to the end
    errors = ET.parse(xml).getroot().findall("error")
    bad = []
    for e in errors:
        if (e.findtext("kind") or "").startswith("Leak_"):
            continue  # memory still held at exit (the host's Python), not a corruption
        objs = " ".join((f.findtext("obj") or "") + ":" + (f.findtext("fn") or "")
                        for f in e.iter("frame"))
        if "pythonfmu" in objs or "/binaries/linux64/" in objs:
            bad.append(f"{e.findtext('kind')}: {objs[:600]}")
    assert not bad, bad[:2]
