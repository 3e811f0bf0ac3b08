"""Co-simulation used as a hostile user would (issue 15, item 9): SSP files whose meaning is
wrong (an input driven twice, a component feeding itself, values of the wrong type, beyond 32
bits or outside the FMU's range), zip bombs, options the chosen system would ignore, a speed
the bit model refuses, Ctrl-C in the middle of a run. Each: one line, exit 2 (130 for an
interruption), nothing left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from cli_checks import assert_one_line as _one_line
from cli_checks import run_cli as _cli
from test_fmu_build import built_fmus

import fmu_drill.cosim.ssp_reader as ssp_reader
from fmu_drill.cosim.ssp import CONNECTIONS, write_system
from fmu_drill.cosim.ssp_reader import read_ssp
from fmu_drill.errors import ParameterError


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _two(fmus) -> dict:
    return {"topdrive": fmus["TopDrive"], "drillbit": fmus["DrillBit"]}


@pytest.fixture(autouse=True)
def _private_tmp(tmp_path_factory, monkeypatch):
    """A temporary folder of this test's own, for this process and its children: the SSP
    reader's extraction folders are counted there, not among those of other tests that run
    at the same time (two workers, or two suites)."""
    d = tmp_path_factory.mktemp("tmpdir")
    monkeypatch.setenv("TMPDIR", str(d))
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


def _ssp_dirs() -> set:
    return {p.name for p in Path(tempfile.gettempdir()).glob("fmu-drill-ssp-*")}


# -- what the file means ---------------------------------------------------------------------
SEMANTICS = [
    ("input driven twice",
     dict(conns=[*CONNECTIONS, ("topdrive.phi_top", "drillbit.omega_top")]),
     "the only one driving drillbit.omega_top"),
    ("component feeding itself",
     dict(conns=[*CONNECTIONS, ("drillbit.omega_bit", "drillbit.wob_in")]),
     "between two components"),
    ("algebraic self-loop of the top drive",
     dict(conns=[("topdrive.omega_top", "topdrive.tau_string"),
                 ("topdrive.omega_top", "drillbit.omega_top")]), "feeds its own input"),
    ("Real 1.5 for an Integer", dict(start={"drillbit": {"n": 1.5}}),
     "drillbit.n = 1.5 is not allowed"),
    ("Boolean for a Real", dict(start={"drillbit": {"a": True}}), "a Real value"),
    ("Integer for a Boolean", dict(start={"drillbit": {"wob_from_input": 1}}),
     "a Boolean value"),
    ("huge integer", dict(start={"drillbit": {"n": 2 ** 32 + 4}}), "32-bit"),
    ("value above the FMU's max", dict(start={"drillbit": {"a": 5.0}}),
     "drillbit.a = 5.0 is not allowed: drillbit.a must be in [0.001, 1] m"),
    ("value below the FMU's min", dict(start={"topdrive": {"J": -1.0}}), "topdrive.J"),
    ("Integer out of range", dict(start={"drillbit": {"friction": 7}}), "[0, 2]"),
    ("NaN", dict(start={"drillbit": {"a": float("nan")}}), "a finite Real"),
    ("an output as parameter", dict(start={"drillbit": {"omega_bit": 1.0}}),
     "a parameter or input"),
]


@pytest.mark.parametrize("case, kw, message", SEMANTICS, ids=[c[0] for c in SEMANTICS])
def test_an_ssp_whose_meaning_is_wrong_is_refused_before_any_fmu_starts(
        case, kw, message, fmus, tmp_path, capsys):
    path = write_system(tmp_path / "x.ssp", _two(fmus), kw.get("conns", CONNECTIONS),
                        kw.get("start"), t_end=0.1, check=False)  # the huge integer: no xs:int
    before = _ssp_dirs()
    with pytest.raises(ParameterError) as exc:
        read_ssp(path)
    assert message in str(exc.value), str(exc.value)
    rc, so, se = _cli(["cosim", "--ssp", str(path)], capsys)
    _one_line(rc, se, message)
    assert so == "" and _ssp_dirs() == before  # the extraction removed


def test_the_fmus_declare_the_ranges_they_check(fmus):
    with zipfile.ZipFile(fmus["DrillBit"]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    decl = {sv.get("name"): sv[0].attrib for sv in root.iter("ScalarVariable")}
    assert (decl["a"]["min"], decl["a"]["max"]) == ("0.001", "1.0")
    assert (decl["n"]["min"], decl["n"]["max"]) == ("1", "32")
    assert "min" not in decl["omega_bit"]  # outputs are not bounded


def test_a_sound_system_still_runs_and_is_unpacked_once(fmus, tmp_path, capsys, monkeypatch):
    path = write_system(tmp_path / "ok.ssp", _two(fmus), CONNECTIONS,
                        {"drillbit": {"n": 4, "a": 0.108}}, t_end=0.05)
    calls = []
    real = ssp_reader._extract
    monkeypatch.setattr(ssp_reader, "_extract", lambda *a: (calls.append(a), real(*a)))
    before = _ssp_dirs()
    rc, so, se = _cli(["cosim", "--ssp", str(path), "--json"], capsys)
    assert rc == 0, se
    assert len(calls) == 1  # before: read to find stopTime, then read again to run
    assert _ssp_dirs() == before


# -- zip bombs -------------------------------------------------------------------------------
def _with_member(src: Path, dst: Path, name: str, size: int) -> Path:
    import shutil

    shutil.copy(src, dst)
    with zipfile.ZipFile(dst, "a", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        with z.open(name, "w") as f:
            block = bytes(1 << 20)
            for _ in range(size >> 20):
                f.write(block)
    return dst


def test_a_zip_bomb_is_refused_before_anything_is_unpacked(fmus, tmp_path, capsys,
                                                           monkeypatch):
    """The real case was 2 GB of zeros in a 3 MB file (refused in 4.3 s, 140 MB RSS); here
    64 MB of zeros against a limit of 8 MiB (FMU_DRILL_SSP_LIMIT), the same code path."""
    monkeypatch.setenv("FMU_DRILL_SSP_LIMIT", str(8 << 20))
    ok = write_system(tmp_path / "ok.ssp", _two(fmus), CONNECTIONS, t_end=0.1)
    bomb = _with_member(ok, tmp_path / "bomb.ssp", "resources/zeros.bin", 64 << 20)
    assert bomb.stat().st_size < 2 << 20
    written = []
    monkeypatch.setattr(ssp_reader, "_copy_member",
                        lambda *a: written.append(a[1].filename))
    before = _ssp_dirs()
    rc, so, se = _cli(["cosim", "--ssp", str(bomb)], capsys)
    _one_line(rc, se, "unpacks to 6", "FMU_DRILL_SSP_LIMIT")
    assert written == [] and _ssp_dirs() == before


def test_an_archive_that_lies_about_its_sizes_is_stopped(fmus, tmp_path, monkeypatch):
    """A member declaring 100 bytes that holds 4 MB: extraction stops at the declared size
    (and the CRC fails); nothing near 4 MB is written."""
    member = tmp_path / "lie.ssp"
    with zipfile.ZipFile(member, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", "<x/>")
        z.writestr("resources/big.bin", bytes(4 << 20))
    data = bytearray(member.read_bytes())
    info = zipfile.ZipFile(member).getinfo("resources/big.bin")
    # patch the uncompressed size in the local header (offset 22) and the central directory
    local = info.header_offset
    data[local + 22:local + 26] = (100).to_bytes(4, "little")
    cd = data.rfind(b"PK\x01\x02")  # the last central directory entry: big.bin
    data[cd + 24:cd + 28] = (100).to_bytes(4, "little")
    member.write_bytes(bytes(data))
    assert zipfile.ZipFile(member).getinfo("resources/big.bin").file_size == 100
    sizes = []
    real = ssp_reader._copy_member
    monkeypatch.setattr(ssp_reader, "_copy_member",
                        lambda z, i, t, b, p: sizes.append(real(z, i, t, b, p)) or sizes[-1])
    before = _ssp_dirs()
    with pytest.raises(ParameterError, match="valid SSP"):
        read_ssp(member)
    assert sum(sizes) < 1 << 20 and _ssp_dirs() == before


def test_a_zip_bomb_inside_an_fmu_is_refused(fmus, tmp_path, monkeypatch):
    monkeypatch.setenv("FMU_DRILL_SSP_LIMIT", str(16 << 20))
    fat = _with_member(Path(fmus["DrillBit"]), tmp_path / "DrillBit.fmu",
                       "resources/zeros.bin", 64 << 20)
    path = write_system(tmp_path / "x.ssp", {"topdrive": fmus["TopDrive"], "drillbit": fat},
                        CONNECTIONS, t_end=0.1)
    with pytest.raises(ParameterError, match="the FMU of component 'drillbit' unpacks to"):
        read_ssp(path)


# -- options the chosen system would ignore, a speed the bit model refuses ----------------------
def test_options_of_the_builtin_systems_are_refused_with_ssp(fmus, tmp_path, capsys):
    path = write_system(tmp_path / "ok.ssp", _two(fmus), CONNECTIONS, t_end=0.1)
    for opt, val in (("--controller", "stiff"), ("--algorithm", "jacobi"), ("--rpm", "60"),
                     ("--preset", "field"), ("--wob", "4e4"), ("--string", "well-3km"),
                     ("--fmus", str(Path(fmus["DrillBit"]).parent))):
        rc, so, se = _cli(["cosim", "--ssp", str(path), opt, val], capsys)
        _one_line(rc, se, f"{opt} = ", "not given with --ssp")
    rc, so, se = _cli(["cosim", "--t-end", "0.01", "--record", "drillbit.*"], capsys)
    _one_line(rc, se, "--record", "only with --ssp")


def test_the_rpm_range_shown_is_the_range_accepted(fmus, tmp_path, capsys):
    """well-3km at its 45 kN: below 1.0523 rpm the steady rate of penetration v0 falls below
    the bit model's 1e-6; the message gives [1.053, 400] and 1.053 runs."""
    d = str(Path(fmus["DrillBit"]).parent)
    rc, so, se = _cli(["cosim", "--string", "well-3km", "--rpm", "1", "--fmus", d], capsys)
    _one_line(rc, se, "--rpm = 1.0 is not allowed", "[1.053, 400] rpm", "well-3km")
    assert "v0" not in se
    rc, so, se = _cli(["cosim", "--string", "well-3km", "--rpm", "1", "--wob", "1e6",
                       "--fmus", d, "--t-end", "0.01", "--json"], capsys)
    assert rc == 0, se  # a heavier weight cuts deeper: 1 rpm is then accepted
    rc, so, se = _cli(["cosim", "--string", "well-3km", "--rpm", "1.053", "--fmus", d,
                       "--t-end", "0.01", "--json"], capsys)
    assert rc == 0, se
    rc, so, se = _cli(["cosim", "--string", "well-3km", "--wob", "1e3", "--fmus", d], capsys)
    _one_line(rc, se, "--wob = 1000.0", "full contact force")


def test_an_ssp_run_shows_its_progress_but_not_with_json(fmus, tmp_path, capsys):
    """cosim --ssp: a bar of communication steps on stderr (tqdm, as cosim --string), none
    with --json (stderr empty, stdout one JSON object)."""
    import json

    path = write_system(tmp_path / "ok.ssp", _two(fmus), CONNECTIONS, t_end=3.0)
    rc, out, err = _cli(["cosim", "--ssp", str(path)], capsys)
    assert rc == 0, err
    assert "3000/3000" in err and "step" in err, err[-500:]
    rc, out, err = _cli(["cosim", "--ssp", str(path), "--json"], capsys)
    assert rc == 0 and err == "" and json.loads(out)["steps"] == 3000


# -- Ctrl-C ------------------------------------------------------------------------------------
def _interrupt(args, cwd, after: float):
    proc = subprocess.Popen([sys.executable, "-m", "fmu_drill", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(after)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out, err


@pytest.mark.parametrize("which", ["string", "ssp"])
def test_ctrl_c_during_a_cosimulation_is_an_interruption(which, fmus, tmp_path):
    """Before: the KeyboardInterrupt landed inside an FMU's ctypes callback, the FMU's step
    failed and the run was reported as a numerical failure (exit 2; --ssp: exit 1)."""
    d = Path(fmus["DrillBit"]).parent
    work = tmp_path / "work"
    work.mkdir()
    if which == "string":
        args = ["cosim", "--string", "well-3km", "--fmus", str(d), "--t-end", "600"]
    else:
        path = write_system(tmp_path / "ok.ssp", _two(fmus), CONNECTIONS, t_end=2e4)
        args = ["cosim", "--ssp", str(path)]
    before = _ssp_dirs()
    rc, out, err = _interrupt([*args, "--json", "--out", "run.npz"], work, after=8.0)
    assert rc == 130 and err == "fmu-drill: interrupted\n" and out == "", err[-2000:]
    assert list(work.iterdir()) == []  # no partial --out
    assert _ssp_dirs() == before


def test_sigterm_during_a_cosimulation(fmus, tmp_path):
    d = Path(fmus["DrillBit"]).parent
    proc = subprocess.Popen([sys.executable, "-m", "fmu_drill", "cosim", "--fmus", str(d),
                             "--t-end", "5000", "--json", "--out", "run.npz"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)
    assert proc.poll() is None
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and err == "fmu-drill: terminated\n", err[-2000:]
    assert list(tmp_path.iterdir()) == []
