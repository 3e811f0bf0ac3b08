"""The in-process drilling system: the lumped limit gives back today's top drive + DrillBit
system; rollback; the CLI of ``fmu-drill string`` and the presets list."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmu_drill.cli import main
from fmu_drill.numerics.drillbit_model import DrillBitModel, field_like_params
from fmu_drill.numerics.drilling_system import DrillingSystem, drilling_metrics
from fmu_drill.physics.string import DrillString, Section
from fmu_drill.physics.topdrive import TopDrive, TopDriveParams

H = 1e-3


def _todays_system(bit, tdp, n):
    """The two-body loop of today's master (Gauss-Seidel, top drive first)."""
    m = DrillBitModel(bit, perturbation=1.0)
    td = TopDrive(tdp, omega0=bit.Omega0)
    tau = m.output_values()[1]
    td.preload(tau)
    w = np.empty(n)
    for k in range(n):
        td.step(H, tau)
        m.set_inputs(td.omega)
        m.advance((k + 1) * H)
        o = m.output_values()
        tau = o[1]
        w[k] = o[0]
    return w


def test_zero_length_string_is_todays_system_bit_for_bit():
    bit = field_like_params()
    tdp = TopDriveParams(controller="stiff", omega_sp=bit.Omega0)
    ref = _todays_system(bit, tdp, 2000)
    s = DrillingSystem(DrillString(()), bit, tdp, step=H, perturbation=1.0)
    res = s.run(2.0)
    np.testing.assert_array_equal(res["omega_bit"][1:], ref)


def test_short_light_string_gives_todays_system_to_the_coupling_error():
    bit = field_like_params()
    tdp = TopDriveParams(controller="stiff", omega_sp=bit.Omega0)
    ref = _todays_system(bit, tdp, 5000)
    short = DrillString((Section(1.0, 0.127, 0.1086),))  # 1 m: 1e-6 of the field C's compliance
    s = DrillingSystem(short, bit, tdp, step=H, string_dt=1e-4, perturbation=1.0)
    w = s.run(5.0)["omega_bit"][1:]
    # one communication step of lag in the top torque (string state, not feedthrough):
    # measured 0.55 % of the oscillation over 5 s
    assert np.abs(w - ref).max() < 1e-2 * np.abs(ref - bit.Omega0).max()


def test_system_rollback_is_bit_for_bit():
    s = DrillingSystem.from_preset("well-2km", controller="ztorque")
    s.run(0.5)
    x = s.get_state()
    a = s.run(1.0)["omega_bit"]
    s.set_state(x)
    b = s.run(1.0)["omega_bit"]
    np.testing.assert_array_equal(a, b)


def test_well_3km_runs_and_reports_metrics():
    s = DrillingSystem.from_preset("well-3km", controller="softspeed")
    assert s.string.cells >= 100
    res = s.run(4.0)
    m = drilling_metrics(res, s.bit_params.a)
    assert m["rop"] > 0 and np.isfinite(m["ssi"]) and m["mse"] > 0


def test_cli_modes_json(capsys):
    assert main(["string", "modes", "--length", "3000", "--cells", "60", "--count", "3",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cells"] == 60
    np.testing.assert_allclose(out["frequencies_hz"], out["continuum_hz"], rtol=1e-10)
    assert out["frequencies_hz"][0] == pytest.approx(out["wave_speed"] / 12000.0)
    assert out["impedance"] == pytest.approx(296.5, abs=0.05)
    assert main(["string", "modes", "--preset", "well-3km", "--end-inertia", "21.4",
                 "--top", "free", "--count", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["frequencies_hz"]) == 2 and len(out["sections"]) == 2


@pytest.mark.parametrize("argv,name", [
    (["--length", "-5"], "length"), (["--length", "100", "--id", "0.2"], "id"),
    (["--length", "100", "--cells", "0"], "cells"), (["--preset", "nope"], "preset"),
    ([], "length")])
def test_cli_modes_bad_input_one_line_exit_2(capsys, argv, name):
    assert main(["string", "modes", *argv, "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith((f"fmu-drill: error: {name} = ",
                                                    f"fmu-drill: error: --{name}: "))


def test_presets_lists_the_strings_with_their_length(capsys):
    assert main(["presets", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    strings = {p["name"]: p["length"] for p in out["presets"] if p["kind"] == "string"}
    assert strings == {"well-2km": 2000.0, "well-3km": 3000.0, "well-5km": 5000.0}
