"""Any SSP system runs through `fmu-drill cosim --ssp`: the two-FMU drilling system gives the
built-in master's results, a discarded step is rolled back and halved, and every defect of the
file is one clear error before any FMU starts."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_fmu_build import built_fmus

from fmu_drill.cosim.master import CosimError
from fmu_drill.cosim.ssp import system_description, write_ssp, write_system
from fmu_drill.cosim.ssp_reader import read_ssp, run_ssp
from fmu_drill.cosim.system import cosimulate, drillbit_start, topdrive_start
from fmu_drill.errors import ParameterError

HERE = Path(__file__).parent


def _build(script: str, out: Path, state: bool = True) -> Path:
    flags = ["--handle-state", "--serialize-state"] if state else []
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(HERE / "fmus" / script),
                    "-d", str(out), *flags], check=True, capture_output=True)
    return next(out.glob("*.fmu"))


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    d = tmp_path_factory.mktemp("toy")
    out = {}
    for name, script, state in (("source", "fmu_drill_test_source.py", True),
                                ("discarder", "fmu_drill_test_discarder.py", True),
                                ("discarder_nostate", "fmu_drill_test_discarder.py", False)):
        (d / name).mkdir()
        out[name] = _build(script, d / name, state)
    return out


def test_drilling_system_from_ssp_equals_builtin_master(fmus, tmp_path):
    start = {"topdrive": topdrive_start("softspeed", 6.283), "drillbit": drillbit_start(None)}
    path = write_ssp(tmp_path / "sys.ssp", Path(fmus["DrillBit"]).parent, start, t_end=1.5)
    res, summary = run_ssp(path, step=1e-3, chunk=400)  # chunks do not meet the grid of 1.5 s
    ref, _ = cosimulate("softspeed", None, 1.5, 1e-3, fmus=Path(fmus["DrillBit"]).parent)
    assert summary["steps"] == 1500 and summary["rejected"] == 0
    for key in ("drillbit.omega_bit", "drillbit.torque_string", "topdrive.omega_top"):
        scale = np.max(np.abs(ref[key]))
        # the chunks restart the master's clock at t0 + k h: communication times differ from
        # the one-piece run by round-off only (1e-16 s), so the states agree to round-off
        assert np.max(np.abs(res[key] - ref[key])) <= 1e-12 * scale, key


def test_discarded_step_is_rolled_back_and_halved(toy, tmp_path):
    path = write_system(tmp_path / "toy.ssp", {"src": toy["source"], "int": toy["discarder"]},
                        [("src.y", "int.u")], t_end=0.5)
    res, summary = run_ssp(path, step=1e-3, chunk=128)
    # steps starting in [0.2005, 0.3005) s (0.201 ... 0.300) are discarded at h = 1e-3 and
    # accepted at h/2 = 5e-4 < h_max = 6e-4: one rejection per step there (100 steps)
    assert summary["rejected"] == 100
    t = res.t
    # Gauss-Seidel: the source steps first, so over each (sub)step [t, t + hs] the integrator
    # sees u = 1 + t + hs; x is the sum of those rectangles, and a rolled-back step must not
    # be counted twice (both FMUs restored)
    h = 1e-3
    ref = [0.0]
    for k in range(500):
        t0 = k * h
        if 0.2005 <= t0 < 0.3005:
            x = ref[-1] + (1.0 + t0 + h / 2) * h / 2 + (1.0 + t0 + h) * h / 2
        else:
            x = ref[-1] + (1.0 + t0 + h) * h
        ref.append(x)
    assert t[-1] == pytest.approx(0.5)
    assert np.max(np.abs(res["int.x"] - np.array(ref))) < 1e-12


def test_discard_without_state_saving_names_fmu_call_and_time(toy, tmp_path):
    path = write_system(tmp_path / "toy.ssp",
                        {"src": toy["source"], "int": toy["discarder_nostate"]},
                        [("src.y", "int.u")], t_end=0.5)
    with pytest.raises(CosimError, match=r"int: fmi2DoStep returned discard at t = 0\.201"):
        run_ssp(path, step=1e-3)


def _ssd_zip(tmp_path, text: str, fmus: dict | None = None) -> Path:
    p = tmp_path / "x.ssp"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("SystemStructure.ssd", text)
        for name, f in (fmus or {}).items():
            z.write(f, f"resources/{name}")
    return p


def _two(fmus) -> dict:
    return {"TopDrive.fmu": fmus["TopDrive"], "DrillBit.fmu": fmus["DrillBit"]}


BAD = [
    ("missing file", lambda tp, f: tp / "nope.ssp", r"an existing \.ssp"),
    ("a folder", lambda tp, f: tp, r"not a folder"),
    ("empty file", lambda tp, f: _write(tp / "e.ssd", b""), r"not well-formed XML"),
    ("truncated archive",
     lambda tp, f: _write(tp / "t.ssp", write_ssp(tp / "full.ssp", Path(f["DrillBit"]).parent)
                          .read_bytes()[:5000]), r"valid SSP"),
    ("bit-flipped archive", lambda tp, f: _flip(tp, f), r"valid SSP"),
    ("no ssd in archive", lambda tp, f: _zip_only(tp), r"no SystemStructure\.ssd"),
    ("missing FMU", lambda tp, f: _ssd_zip(tp, system_description({}, 1.0)),
     r"component topdrive.*FMU present"),
    ("unknown connector",
     lambda tp, f: _ssd_zip(tp, system_description(
         {}, 1.0, connections=[("topdrive.omega_top", "drillbit.nope")]), _two(f)),
     r"drillbit\.nope.*a variable of drillbit"),
    ("input as source",
     lambda tp, f: _ssd_zip(tp, system_description(
         {}, 1.0, connections=[("drillbit.omega_top", "topdrive.tau_string")]), _two(f)),
     r"an output of drillbit"),
    ("unknown parameter",
     lambda tp, f: _ssd_zip(tp, system_description({"drillbit": {"nope": 1.0}}, 1.0), _two(f)),
     r"drillbit\.nope"),
    ("wrong root", lambda tp, f: _ssd_zip(tp, "<a/>"), r"not ssd:SystemStructureDescription"),
]


def _write(p: Path, data: bytes) -> Path:
    p.write_bytes(data)
    return p


def _flip(tp, f) -> Path:
    data = bytearray(write_ssp(tp / "full.ssp", Path(f["DrillBit"]).parent).read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside a compressed member: its CRC no longer matches
    return _write(tp / "flip.ssp", bytes(data))


def _zip_only(tp) -> Path:
    p = tp / "z.ssp"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("readme.txt", "x")
    return p


@pytest.mark.parametrize("case,make,message", BAD, ids=[b[0] for b in BAD])
def test_bad_ssp_file_is_one_clear_error(fmus, tmp_path, case, make, message):
    path = make(tmp_path, fmus)
    with pytest.raises(ParameterError, match=message):
        read_ssp(path)


def test_cli_cosim_ssp_runs_a_file_and_refuses_a_bad_one(fmus, tmp_path):
    import json

    start = {"topdrive": topdrive_start("stiff", 6.283), "drillbit": drillbit_start(None)}
    path = write_ssp(tmp_path / "sys.ssp", Path(fmus["DrillBit"]).parent, start, t_end=0.25)
    cmd = [sys.executable, "-m", "fmu_drill", "cosim", "--ssp", str(path), "--json",
           "--record", "drillbit.omega_bit,topdrive.*", "--plot", str(tmp_path / "s.png")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 250 and out["t_end"] == 0.25  # the file's stopTime
    # the patterns' outputs, plus the connected ones (the master always reads those)
    assert set(out["final"]) == {"drillbit.omega_bit", "topdrive.omega_top",
                                 "topdrive.tau_motor", "topdrive.phi_top",
                                 "topdrive.block_velocity", "drillbit.torque_string"}
    assert (tmp_path / "s.png").stat().st_size > 10_000
    for bad, what in (([str(tmp_path / "none.ssp")], "--ssp"),
                      ([str(path), "--record", "nope.*"], "--record"),
                      ([str(path), "--t-end", "-1"], "t-end")):
        r = subprocess.run([sys.executable, "-m", "fmu_drill", "cosim", "--ssp", *bad],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and what in r.stderr


def test_ssp_run_keeps_a_trailing_decimated_window(toy, tmp_path):
    """Memory stays bounded: the result holds the last ``keep`` seconds, every K-th point,
    with the same values as the full record at those points."""
    path = write_system(tmp_path / "toy.ssp", {"src": toy["source"], "int": toy["discarder"]},
                        [("src.y", "int.u")], t_end=0.5)
    full, _ = run_ssp(path, step=1e-3, chunk=64, keep=None)
    part, summary = run_ssp(path, step=1e-3, chunk=64, keep=0.2, record_every=5)
    assert summary["kept"]["t_start"] == pytest.approx(0.3) and not summary["kept"]["complete"]
    assert np.allclose(np.diff(part.t), 5e-3)
    idx = np.searchsorted(full.t, part.t - 1e-12)
    assert np.array_equal(full["int.x"][idx], part["int.x"])
    assert full.t.size == 501 and part.t.size == 41
