"""DrillBit.fmu and TopDrive.fmu: build, fmpy validate, model description, self-contained bundle."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy.validation import validate_fmu

from fmu_drill.cosim.build import build_fmus

_CACHE: dict = {}


def built_fmus(tmp_path_factory) -> dict:
    """Build both FMUs once per session into a pytest tmp dir (shared by the FMU test files)."""
    if "fmus" not in _CACHE:
        _CACHE["fmus"] = build_fmus(tmp_path_factory.mktemp("fmus"))
    return _CACHE["fmus"]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


@pytest.mark.parametrize("name", ["DrillBit", "TopDrive"])
def test_fmpy_validate_reports_no_problems(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


@pytest.mark.parametrize("name", ["DrillBit", "TopDrive"])
def test_model_description_has_units_state_flags_and_structure(fmus, name):
    with zipfile.ZipFile(fmus[name]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == "true"
    assert cs.get("canSerializeFMUstate") == "true"
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    svs = root.find("ModelVariables").findall("ScalarVariable")
    outputs = [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"]
    for sv in svs:
        real = sv.find("Real")
        if real is not None and real.get("unit"):
            assert real.get("unit") in units
    ms = root.find("ModelStructure")
    listed = [int(u.get("index")) for u in ms.find("Outputs")]
    assert listed == outputs
    assert [int(u.get("index")) for u in ms.find("InitialUnknowns")] == outputs
    deps = {svs[int(u.get("index")) - 1].get("name"): u.get("dependencies")
            for u in ms.find("Outputs")}
    if name == "DrillBit":
        assert svs[[s.get("name") for s in svs].index("omega_bit")].find("Real").get(
            "unit") == "rad/s"
        assert deps["omega_bit"] == ""  # no direct feedthrough at a communication point
        probe = {svs[int(i) - 1].get("name") for i in deps["xdot_1"].split()}
        assert {"probe_dx_0", "probe_dxd_2", "probe_du", "omega_top"} <= probe
        names = {s.get("name") for s in svs}
        assert {f"J_A_{i}_{j}" for i in range(4) for j in range(4)} <= names
        assert {f"J_B_{i}_{j}" for i in range(4) for j in range(4)} <= names
        assert {f"J_Bu_{i}" for i in range(4)} <= names
    else:
        assert deps["omega_top"] == ""


def test_fmus_run_without_fmu_drill_numba_or_matplotlib_in_the_host(fmus):
    """The bundle is self-contained: the host has numpy, scipy and fmpy only."""
    code = textwrap.dedent(f"""
        import sys
        for name in ("fmu_drill", "numba", "matplotlib", "tqdm"):
            sys.modules[name] = None          # importing any of them fails
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmus['DrillBit'])!r}, stop_time=0.05, output_interval=1e-3,
                         output=["omega_bit", "torque_string", "t_n"])
        t = simulate_fmu({str(fmus['TopDrive'])!r}, stop_time=0.05, output_interval=1e-3,
                         output=["omega_top"])
        assert abs(r["omega_bit"][-1] - 6.283) < 1e-6, r["omega_bit"][-1]
        assert 0.2 < r["t_n"][-1] < 0.3, r["t_n"][-1]          # 2 pi / (n Omega0) = 0.25 s
        assert abs(t["omega_top"][-1] - 6.283) < 1e-2, t["omega_top"][-1]
        loaded = [m for m in sys.modules if m.startswith(("numba", "matplotlib"))
                  and sys.modules[m] is not None]
        assert not loaded, loaded
        print("OK")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().endswith("OK")
