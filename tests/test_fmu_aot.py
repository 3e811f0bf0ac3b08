"""The DrillBit FMU's ahead-of-time compiled kernel (fmu_drill.numerics.coupled_aot).

The extension is numba.pycc's compilation of the njit source of ``coupled_kernel.advance``, so
the compiled path must reproduce the pure-Python path bit for bit: both evaluate the same IEEE
operations in the same order (numba compiles without fast-math, hence without FMA contraction
or reassociation). The fallback (parameter ``compiled_kernel`` false, or no extension in the
FMU because numba.pycc is unavailable at build time) must run and log the pure-Python kernel.
The abort-at-exit check in fresh processes is in tests/test_fmu_process.py.
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from test_fmu_build import built_fmus

from fmu_drill.cosim import build

H = 1e-3
STEPS = 3000  # 3 s: 1 s at 6.283 rad/s, then 1 rad/s (stick-slip: 12-17 events, 600 stuck)
OUTS = ("omega_bit", "torque_string", "torque_bit", "wob", "depth_of_cut", "rop", "depth",
        "t_n", "phi_bit", "phi_top")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _run(path, compiled: bool, friction: int, capsys, wob: bool = False) -> tuple[list, str]:
    """Outputs at every communication step and the FMU's log; ``wob``: the weight on bit from
    the input wob_in, changed at every step (as the axial string feeds it)."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), instanceName="db",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    capsys.readouterr()
    f.instantiate(loggingOn=True)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["perturbation"]], [1.0])
    f.setInteger([vr["friction"]], [friction])
    f.setBoolean([vr["compiled_kernel"]], [compiled])
    if wob:
        f.setBoolean([vr["wob_from_input"]], [True])
    f.exitInitializationMode()
    refs = [vr[k] for k in OUTS]
    rows = []
    for k in range(STEPS):
        f.setReal([vr["omega_top"]], [6.283 if k < 1000 else 1.0])
        if wob:
            f.setReal([vr["wob_in"]], [45e3 + 5e3 * ((k * 37) % 101) / 101.0])
        f.doStep(k * H, H)
        rows.append(f.getReal(refs) + f.getBoolean([vr["stuck"]]))
    f.terminate()
    f.freeInstance()
    return rows, capsys.readouterr().out


def _run_fresh(path) -> tuple[list, str]:
    """:func:`_run` (compiled kernel wanted, Filippov) in a fresh interpreter."""
    code = ("import json, sys, test_fmu_aot as T\n"
            "class C:\n"
            "    def readouterr(self):\n"
            "        return type('R', (), {'out': ''})()\n"
            f"rows, _ = T._run({str(path)!r}, True, 0, C())\n"
            "print('ROWS', json.dumps([[float(x).hex() for x in r] for r in rows]))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=Path(__file__).parent, timeout=120)
    assert p.returncode == 0, p.stderr[-500:]
    head, _, rows = p.stdout.partition("ROWS ")
    return json.loads(rows), head


@pytest.mark.parametrize("friction", [0, 1, 2])
def test_compiled_kernel_reproduces_the_pure_python_kernel_bit_for_bit(fmus, capsys, friction):
    """3 s of drilling with a stick-slip phase, each friction treatment: every output at every
    communication step is identical, and each run logs the kernel it used. The compiled run
    takes each step in one call (drillbit_model.step_row: inputs, kernel and outputs); the
    pure-Python one evaluates the same output expressions (output_row) in Python."""
    aot, log_aot = _run(fmus["DrillBit"], True, friction, capsys)
    py, log_py = _run(fmus["DrillBit"], False, friction, capsys)
    assert "coupled kernel: compiled ahead of time" in log_aot, log_aot
    assert "each step (inputs, kernel, outputs) in one call" in log_aot, log_aot
    assert "coupled kernel: pure Python (compiled_kernel = false)" in log_py, log_py
    assert sum(r[-1] for r in py) > 500  # the run does stick (the event machinery is used)
    bad = [(k, a, b) for k, (a, b) in enumerate(zip(aot, py, strict=True)) if a != b]
    assert not bad, bad[:2]


def test_compiled_weight_input_reproduces_the_pure_python_kernel_bit_for_bit(fmus, capsys):
    """A weight on bit that changes at every step (coupled_kernel.set_weight, compiled with
    the kernel): every output at every step identical to the pure-Python FMU."""
    aot, log_aot = _run(fmus["DrillBit"], True, 0, capsys, wob=True)
    py, _ = _run(fmus["DrillBit"], False, 0, capsys, wob=True)
    assert "coupled kernel: compiled ahead of time" in log_aot, log_aot
    bad = [(k, a, b) for k, (a, b) in enumerate(zip(aot, py, strict=True)) if a != b]
    assert not bad, bad[:2]
    ref, _ = _run(fmus["DrillBit"], True, 0, capsys)
    assert aot != ref  # the weight input did act


def test_without_numba_pycc_the_build_warns_and_the_fmu_runs_pure_python(tmp_path, monkeypatch,
                                                                       caplog, capsys, fmus):
    """A build host without numba.pycc (simulated: the compile step fails, empty cache) still
    builds DrillBit.fmu, logs a warning, ships no extension, and the FMU falls back."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(build, "_AOT_CHILD", "raise ImportError('No module named numba.pycc')")
    with caplog.at_level(logging.WARNING, logger=build.__name__):
        path = build.build_fmus(tmp_path / "out", names=("DrillBit",))["DrillBit"]
    assert "numba.pycc could not compile the coupled kernel" in caplog.text
    assert "No module named numba.pycc" in caplog.text
    with zipfile.ZipFile(path) as z:
        assert not [n for n in z.namelist() if "_coupled_aot_ext" in n]
    # a fresh process: in this one the first FMU's bundled runtime is already imported
    rows, log = _run_fresh(path)
    assert "coupled kernel: pure Python (ModuleNotFoundError" in log, log
    ref, log_ref = _run_fresh(fmus["DrillBit"])
    assert "coupled kernel: compiled ahead of time" in log_ref, log_ref
    assert rows == ref  # the same answers as the compiled kernel of the regular build
