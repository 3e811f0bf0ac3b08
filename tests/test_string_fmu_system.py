"""The three-FMU drilling system TopDrive + DrillString + DrillBit: against the in-process run,
libcosim from the SSP file, the lumped limit (today's two-FMU system), convergence in the
communication step, the controllers' reflection at the top, the comparison's claim, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from libcosim_rows import libcosim_rows
from test_fmu_build import built_fmus

from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.string_system import (
    CONNECTIONS,
    ORDER,
    make_string_master,
    string_starts,
    write_string_ssp,
)
from fmu_drill.cosim.system import CONNECTIONS as CONNECTIONS_2
from fmu_drill.cosim.system import drillbit_start, topdrive_start
from fmu_drill.numerics.drilling_system import DrillingSystem, drilling_metrics
from fmu_drill.physics.string import load_string_preset
from fmu_drill.studies.string_controllers import measure_reflection, tuned_topdrive

H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _dir(fmus):
    return fmus["DrillString"].parent


def test_fmu_system_equals_the_in_process_system(fmus):
    """Same models, same Gauss-Seidel order: the three FMUs give the in-process run. (The
    recorded string-bottom speed differs by design: the master reads it before the bit's step,
    the in-process record after it, with the new bottom torque.)"""
    t_end = 4.0
    st = string_starts("well-3km", "ztorque", rpm=50.0)
    st["drillbit"]["perturbation"] = 0.3  # the bit starts off its steady state: axial waves
    s = DrillingSystem.from_preset("well-3km", controller="ztorque", rpm=50.0,
                                   perturbation=0.3)
    st["drillstring"]["torque_init"] = s.string.torque_bottom  # the perturbed bit's torque
    with make_string_master(st, _dir(fmus)) as m:
        r = m.run(t_end, H)
    ref = s.run(t_end)
    for col, var in [("omega_bit", "drillbit.omega_bit"), ("omega_top", "topdrive.omega_top"),
                     ("torque_top", "drillstring.torque_top"), ("wob", "drillbit.wob"),
                     ("rop", "drillbit.rop"), ("hook_load", "drillstring.hook_load")]:
        scale = np.max(np.abs(ref[col]))
        np.testing.assert_allclose(r[var], ref[col], rtol=0, atol=1e-10 * scale, err_msg=col)
    # the waves move the bit: torsionally (the set-point 50 rpm against the preset's 60, the
    # perturbed start) and axially (the weight on bit from the axial string)
    assert np.ptp(ref["omega_bit"]) > 5e-3 and np.ptp(ref["force_bottom"]) > 5e3
    print(f"three FMUs = in process: omega_bit swing {np.ptp(ref['omega_bit']):.4f} rad/s, "
          f"force on the bit {ref['force_bottom'].min():.0f}..{ref['force_bottom'].max():.0f} N")


def test_libcosim_runs_the_ssp_file_with_the_fmpy_masters_results(fmus, tmp_path):
    n = 400
    st = string_starts("well-2km", "softspeed")
    st["drillbit"]["perturbation"] = 1.0
    ssp = write_string_ssp(tmp_path / "string.ssp", st, _dir(fmus), t_end=n * H)
    names = [("drillbit", "omega_bit"), ("drillstring", "torque_top"),
             ("drillstring", "omega_bottom"), ("topdrive", "omega_top")]
    got = libcosim_rows(ssp, names, n, H)
    with make_string_master(st, _dir(fmus), algorithm="jacobi") as m:
        r = m.run(n * H, H)
    ref = np.column_stack([r[f"{i}.{v}"][1:] for i, v in names])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    assert np.ptp(ref[:, 0]) > 1e-2


def _two_and_three(fmus, h, t_end=2.0):
    d = _dir(fmus)
    db = drillbit_start("field")
    db["perturbation"] = 1.0
    td = topdrive_start("softspeed", db["Omega0"])
    rec = ["drillbit.omega_bit", "drillbit.torque_string", "topdrive.omega_top", "drillbit.rop",
           "drillbit.wob"]
    with Master([FmuSpec("topdrive", d / "TopDrive.fmu", td),
                 FmuSpec("drillbit", d / "DrillBit.fmu", db)], CONNECTIONS_2, record=rec) as m:
        r2 = m.run(t_end, h)
    # axially: the bit takes its weight from the string (hook load held), which a string of
    # zero length passes unchanged: W0
    ds = {"n_sections": 1, "length_1": 0.0, "omega_init": db["Omega0"],
          "torque_init": float(r2["drillbit.torque_string"][0]), "force_init": db["W0"],
          "velocity_init": float(r2["drillbit.rop"][0]), "hook": 0}
    with Master([FmuSpec("topdrive", d / "TopDrive.fmu", td),
                 FmuSpec("drillstring", d / "DrillString.fmu", ds),
                 FmuSpec("drillbit", d / "DrillBit.fmu", {**db, "wob_from_input": True})],
                CONNECTIONS, order=ORDER, record=rec + ["drillstring.force_bottom"]) as m:
        r3 = m.run(t_end, h)
    assert np.all(r3["drillstring.force_bottom"] == db["W0"])  # exactly the constant W0
    return r2, r3


def test_lumped_limit_gives_the_two_fmu_system_to_the_coupling_error(fmus):
    """A string of one section of zero length (no mass, rigid) between the top drive and the
    bit (which keeps its spring C and inertia I): today's two-FMU system, up to the one step by
    which the string's torque reaches the top drive later; first order in the step."""
    r2a, r3a = _two_and_three(fmus, 1e-3)
    r2b, r3b = _two_and_three(fmus, 5e-4)
    e_a = np.max(np.abs(r3a["drillbit.omega_bit"] - r2a["drillbit.omega_bit"]))
    e_b = np.max(np.abs(r3b["drillbit.omega_bit"] - r2b["drillbit.omega_bit"]))
    coupling = np.max(np.abs(r2a["drillbit.omega_bit"] - r2b["drillbit.omega_bit"][::2]))
    swing = np.ptp(r2a["drillbit.omega_bit"])
    print(f"lumped limit: |dw_bit| {e_a:.3e} (h = 1 ms), {e_b:.3e} (0.5 ms), order "
          f"{math.log2(e_a / e_b):.2f}; two-FMU coupling error h vs h/2 {coupling:.3e}; "
          f"swing {swing:.3f} rad/s")
    assert 0.9 < math.log2(e_a / e_b) < 1.1
    # docs/fmi.md: 7.6e-5 rad/s at 1 ms, 3.8e-5 at 0.5 ms, of a swing of 1.31 rad/s
    assert e_a < 1e-4 and e_b < 5e-5 and swing > 1.0
    # measured: 7.6e-5 against 9.9e-6 (the extra step of lag costs about 8x the two-FMU
    # system's own h-vs-h/2 difference; both are first order)
    assert e_a < 12 * coupling


def test_convergence_in_the_communication_step_is_first_order(fmus):
    """String cell step and bit step fixed (0.125 ms); communication steps 1, 0.5, 0.25,
    0.125 ms; order from successive differences (zero-order hold of the coupled inputs: 1)."""
    h0 = 1.25e-4
    st = string_starts("well-3km", "softspeed", step=h0)
    st["drillbit"]["perturbation"] = 0.1
    hs = (1e-3, 5e-4, 2.5e-4, h0)
    runs = []
    for h in hs:
        with make_string_master(st, _dir(fmus)) as m:
            runs.append(m.run(1.5, h))
    k = int(round(hs[0] / h0))
    orders = {}
    for var in ("drillbit.omega_bit", "drillstring.torque_top", "topdrive.omega_top"):
        x = [r[var][::int(round(hs[0] / h))] for r, h in zip(runs, hs, strict=True)]
        d = [np.max(np.abs(x[i] - x[i + 1])) for i in range(3)]
        orders[var] = [math.log2(d[i] / d[i + 1]) for i in range(2)]
    print("communication-step orders:", orders, "samples", len(runs[0].t), k)
    # measured before the axial string: finest pair 0.95 (bit speed), 0.99 (top torque), 0.99
    # (top speed); the coarser pair 0.95, 1.8 (the torque front from the bottom arrives at
    # 0.93 s), 1.1. With the axial string coupled (the weight on bit now a held input too):
    # finest pair 0.97, 0.92, 1.26 (top speed: its differences are 1e-6 rad/s, and the
    # in-process system gives 1.13, 1.24 for the two pairs), coarser 1.11, 1.80, 1.06
    for var, o in orders.items():
        assert 0.85 < o[-1] < 1.35 and min(o) > 0.85, (var, o)


def _top_reflection_closed_form(controller: str, f_t: float, freqs) -> np.ndarray:
    """|R| = |(Zc - Z)/(Zc + Z)| at the top of well-3km, written out from docs/string.md
    (not through physics.string or TopDriveParams.gains): Z = J_p sqrt(G rho) of the 5 in pipe
    (127/108.6 mm, G 79.3 GPa, 7850 kg/m^3), drive J = 2000 kg m^2; stiff PI Kp = 50 Z,
    Ki = 5 J, Zc = Kp + Ki/s + J s; SoftSpeed Kp = 2 Z, Ki = (2 pi f_t)^2 J (Jc = 0);
    ZTorque on the stiff PI with k_zt = 0.5, f_hp = 0.05 Hz:
    Zc = (Kp + Ki/s + J s)/(1 + (Kp + Ki/s) k_zt HP(s)/Z), HP(s) = s/(s + 2 pi f_hp)."""
    z = math.pi * (0.127**4 - 0.1086**4) / 32 * math.sqrt(79.3e9 * 7850.0)
    j = 2000.0
    s = 2j * math.pi * np.asarray(freqs, dtype=float)
    if controller == "softspeed":
        zc = 2 * z + (2 * math.pi * f_t) ** 2 * j / s + j * s
    else:
        pi_ = 50 * z + 5 * j / s
        zc = pi_ + j * s
        if controller == "ztorque":
            zc = zc / (1 + pi_ * 0.5 * (s / (s + 2 * math.pi * 0.05)) / z)
    return np.abs((zc - z) / (zc + z))


# docs/string.md, "Reflection coefficient at the top": the run documented there (1 ms, 64 km of
# pipe, a Gaussian packet of 0.08 s, 40 s window). Largest ||R| measured - |R| closed form|
# over 0.02-3 Hz, measured 9.5e-5, 2.6e-4, 2.8e-3 (ZTorque at 3 Hz: its string-torque
# estimate lags one step); |R| at 0.2 Hz 0.965, 0.367, 0.308
REFLECTION_TOL = {"stiff": 1e-4, "softspeed": 3e-4, "ztorque": 3e-3}
REFLECTION_AT_0_2_HZ = {"stiff": 0.965, "softspeed": 0.367, "ztorque": 0.308}


@pytest.mark.parametrize("controller", ["stiff", "softspeed", "ztorque"])
def test_measured_reflection_at_the_top_matches_the_controller_impedance(controller):
    p = tuned_topdrive("well-3km", controller)
    pipe = load_string_preset("well-3km").string.sections[0]
    f = np.concatenate([[0.2, p.f_t], np.geomspace(0.02, 3.0, 40)])
    r = measure_reflection(p, pipe, f)  # the documented run: dt 1 ms, window 40 s
    assert r["tail"] < 1e-4  # the reflected packet has left the window: R is complete
    exact = _top_reflection_closed_form(controller, p.f_t, f)
    # the library's analytic R is this closed form (another transcription of the same law)
    np.testing.assert_allclose(np.abs(r["analytic"]), exact, rtol=1e-12)
    err = np.abs(np.abs(r["measured"]) - exact)
    print(f"{controller}: largest difference {err[2:].max():.2e} at "
          f"{f[2:][np.argmax(err[2:])]:.3f} Hz; |R(0.2 Hz)| = {abs(r['measured'][0]):.4f}")
    assert err.max() < REFLECTION_TOL[controller], (err.max(), f[np.argmax(err)])
    want = REFLECTION_AT_0_2_HZ[controller]
    assert abs(exact[0] - want) < 5e-4 and abs(abs(r["measured"][0]) - want) < 5e-4
    if controller == "softspeed":  # inertia cancelled at f_t: R = (k Z - Z)/(k Z + Z) = 1/3
        assert abs(exact[1] - 1 / 3) < 1e-12
        assert abs(abs(r["measured"][1]) - 1 / 3) < REFLECTION_TOL[controller]


def test_an_absorbing_controller_lowers_stick_slip_severity_on_well_3km():
    """The comparison's claim at 60 rpm (in process, 30 s, metrics over the last 15 s)."""
    ssi = {}
    for c in ("stiff", "ztorque"):
        s = DrillingSystem.from_preset("well-3km", controller=c, rpm=60.0)
        ssi[c] = drilling_metrics(s.run(30.0), s.bit_params.a)["ssi"]
    print("SSI at 60 rpm:", ssi)
    assert ssi["ztorque"] < 0.8 * ssi["stiff"]


def _cli(*args, capsys=None):
    """Run the CLI in process; (status, stdout, stderr)."""
    from fmu_drill.cli import main

    capsys.readouterr()
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_cosim_string_json_and_plot(fmus, tmp_path, capsys, monkeypatch):
    """... and the preset is read once (checked, then passed on as the object)."""
    import fmu_drill.physics.string as S

    loads: list = []
    real = S.load_string_preset
    monkeypatch.setattr(S, "load_string_preset", lambda name: loads.append(name) or real(name))
    png = tmp_path / "s.png"
    rc, stdout, err = _cli("cosim", "--string", "well-2km", "--controller", "ztorque", "--rpm",
                           "80", "--t-end", "2", "--json", "--plot", str(png), "--fmus",
                           str(_dir(fmus)), capsys=capsys)
    assert rc == 0, err
    out = json.loads(stdout)
    for key in ("controller", "ssi", "stick_fraction", "rop", "mse", "steps", "wall_time",
                "first_mode_hz", "stick_slip_period"):
        assert key in out
    assert out["controller"] == "ztorque" and out["steps"] == 2000
    assert out["stick_slip_period"] is None and out["stick_fraction"] == 0.0
    assert 0.1 < out["first_mode_hz"] < 0.5 and png.stat().st_size > 10_000
    assert loads == ["well-2km"]


@pytest.mark.parametrize("args, name", [
    (["--string", "well-9km"], "string"),
    (["--string", "well-3km", "--rpm", "0"], "rpm"),
    (["--string", "well-3km", "--wob", "-1"], "wob"),
    (["--string", "well-3km", "--step", "0"], "step"),
    (["--rpm", "60"], "rpm"),
])
def test_cli_cosim_string_bad_input_is_one_line_and_status_2(tmp_path, capsys, args, name):
    png = tmp_path / "x.png"
    rc, _, err = _cli("cosim", *args, "--plot", str(png), capsys=capsys)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and (lines[0].startswith(f"fmu-drill: error: {name} ") or
                                lines[0].startswith(f"fmu-drill: error: --{name}:")), lines
    assert not png.exists()  # nothing written (and nothing run: checked before the FMUs)


def test_cli_ssp_naming_a_missing_variable_or_fmu_is_refused(fmus, tmp_path, capsys):
    from fmu_drill.cosim.ssp import write_system

    d = _dir(fmus)
    bad = [*CONNECTIONS[:3], ("drillbit.torque_string", "drillstring.torque_bot")]
    f1 = write_system(tmp_path / "bad_var.ssp", {"topdrive": d / "TopDrive.fmu",
                                                 "drillstring": d / "DrillString.fmu",
                                                 "drillbit": d / "DrillBit.fmu"}, bad)
    rc, _, err = _cli("cosim", "--ssp", str(f1), "--t-end", "1", "--out",
                      str(tmp_path / "o.npz"), capsys=capsys)
    assert rc == 2 and "torque_bot" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.npz").exists()
    ssd = tmp_path / "SystemStructure.ssd"
    import zipfile

    with zipfile.ZipFile(f1) as z:
        text = z.read("SystemStructure.ssd").decode()
    ssd.write_text(text)  # a bare .ssd: its resources/ folder (the FMUs) is missing
    rc, _, err = _cli("cosim", "--ssp", str(ssd), "--t-end", "1", capsys=capsys)
    assert rc == 2 and ".fmu" in err and len(err.strip().splitlines()) == 1, err
