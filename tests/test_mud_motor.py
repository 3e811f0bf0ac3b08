"""The mud motor (issue 18 items 1, 5): its step against the ODE, the speed-torque line and the
stall torque, the in-process system, the MudMotor FMU (validation, state, bad input) and the
four-FMU system (against the in-process run, its SSP file in libcosim and `cosim --ssp`), the
motor between the string and the bit's stick-slip, the CLI's warning."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_checks import run_cli
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu2_open import open_fmu2
from libcosim_rows import libcosim_rows
from test_fmu_build import built_fmus

from fmu_drill.cosim.ssp_schema import check_ssd
from fmu_drill.cosim.string_system import (
    MOTOR_RECORD,
    RECORD,
    make_string_master,
    string_starts,
    write_string_ssp,
)
from fmu_drill.errors import ParameterError
from fmu_drill.numerics.drilling_system import DrillingSystem
from fmu_drill.physics.coupled import STUCK_MODES
from fmu_drill.physics.mud_motor import M_H, M_P, M_TL, M_W, MotorParams, motor_step
from fmu_drill.physics.string import load_string_preset

H = 1e-3
M = MotorParams()


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _rk4(m: MotorParams, x, t_load, omega_s, h, n):
    """The motor's ODE (physics.mud_motor) by RK4 with n substeps, inputs held."""
    ch = m.motor_volume / m.bulk_modulus

    def f(y):
        tq = m.a * min(y[1], m.dp_max)
        return np.array([(tq - t_load) / m.rotor_inertia,
                         (m.flow_rate - m.b * (y[0] - omega_s) - m.leakage * y[1]) / ch])

    y, d = np.array(x, float), h / n
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + d / 2 * k1)
        k3 = f(y + d / 2 * k2)
        k4 = f(y + d * k3)
        y = y + d / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@pytest.mark.parametrize("x0, t_load", [((20.0, 1e6), 2259.0), ((5.0, 5e6), 9000.0),
                                        ((0.0, 0.0), 0.0)])
def test_one_step_is_the_exact_solution_on_each_side_of_the_limit(x0, t_load):
    """Below dp_max (a coupled oscillation at ~580 rad/s) and at it (constant torque): one
    step of 1 ms against RK4 with 20000 substeps."""
    mo = M.record(H, *x0, 0.0)
    motor_step(mo, 6.28, t_load)
    ref = _rk4(M, x0, t_load, 6.28, H, 20000)
    assert abs(mo[M_W] - ref[0]) <= 1e-11 * max(1.0, abs(ref[0]))
    assert abs(mo[M_P] - ref[1]) <= 1e-11 * abs(ref[1]) + 1e-6
    assert mo[M_TL] == t_load


def _settle(m: MotorParams, t_load: float, omega_s: float = 0.0, t: float = 5.0):
    mo = m.record(H, omega_s, 0.0, 0.0)
    for _ in range(int(t / H)):
        motor_step(mo, omega_s, t_load)
    return mo[M_W] - omega_s, mo[M_P]


@pytest.mark.parametrize("frac", [0.0, 0.3, 0.6, 0.95])
def test_the_speed_torque_line(frac):
    """Steady under a held load T: motor speed 2 pi (Q - c_l T / a) / V and dp = T / a (the
    closed form), from the free speed 2 pi Q / V at T = 0 down the line."""
    t_load = frac * M.stall_torque
    w, dp = _settle(M, t_load, omega_s=3.0)
    line = 2 * math.pi * (M.flow_rate - M.leakage * t_load / M.a) / M.displacement
    assert w == pytest.approx(line, rel=1e-9, abs=1e-9)
    assert dp == pytest.approx(t_load / M.a, rel=1e-9, abs=1e-3)
    assert M.speed(t_load) == pytest.approx(line, rel=1e-12)
    if frac == 0.0:
        assert w == pytest.approx(M.free_speed, rel=1e-9)


def test_the_stall_torque_torque_limit_and_leakage():
    """The stall torque: torque_max (the limit: a larger load decelerates the rotor at
    (torque_max - T) / J while the pressure rises past dp_max), or, with a large leakage,
    a Q / c_l (where the leakage takes the whole flow: motor speed 0)."""
    assert M.stall_torque == M.torque_max
    mo = M.record(H, 10.0, M.dp_max * 0.99, 0.0)
    load = 1.2 * M.torque_max
    for _ in range(200):  # into the limit
        motor_step(mo, 0.0, load)
    w0, p0 = mo[M_W], mo[M_P]
    n = 100
    for _ in range(n):
        motor_step(mo, 0.0, load)
    assert p0 > M.dp_max and mo[M_P] > p0  # the pressure spikes
    assert (mo[M_W] - w0) / (n * H) == pytest.approx((M.torque_max - load) / M.rotor_inertia,
                                                     rel=1e-9)
    leaky = M.with_(leakage=2e-8)  # a Q / c_l = 2083 N m < torque_max
    ts = leaky.a * leaky.flow_rate / leaky.leakage
    assert leaky.stall_torque == pytest.approx(ts) and ts < leaky.torque_max
    w, dp = _settle(leaky, ts, t=2.0)
    assert abs(w) < 1e-9 and dp == pytest.approx(ts / leaky.a, rel=1e-9)


def test_parameters_are_ranged_in_the_one_table():
    with pytest.raises(ParameterError, match="displacement"):
        MotorParams(displacement=0.0)
    with pytest.raises(ParameterError, match="flow_rate"):
        MotorParams(flow_rate=-0.01)
    with pytest.raises(ParameterError, match="torque_max"):  # an efficiency above 1
        MotorParams(torque_max=1e4)
    with pytest.raises(ParameterError, match="unknown key"):
        MotorParams.from_dict({"displacment": 0.01})
    assert 0.8 < M.efficiency < 0.85


def test_the_in_process_system_starts_steady_with_the_motor():
    """well-3km-motor: the bit turns at the surface speed plus the motor's at the bit's
    steady torque, the string carries that torque (the motor's reaction); 1 s stays steady."""
    s = DrillingSystem.from_preset("well-3km-motor")
    m = s.motor
    assert s.bit_params.Omega0 == pytest.approx(2 * math.pi + m.speed(s.bit_params.T0))
    r = s.run(1.0)
    assert np.ptp(r["omega_bit"]) < 1e-3 * s.bit_params.Omega0
    assert np.ptp(r["omega_top"]) < 1e-5
    assert r["motor_dp"][0] == pytest.approx(s.bit_params.T0 / m.a, rel=1e-3)
    assert r["omega_motor"][-1] == pytest.approx(m.speed(s.bit_params.T0), rel=1e-4)
    assert set(MOTOR_RECORD) == {"mudmotor.dp", "mudmotor.omega_motor"}


def test_the_motor_isolates_the_bit_from_the_strings_stick_slip():
    """well-3km at 40 rpm, 60 kN, the stiff PI, perturbed bit, 40 s: without the motor the
    bit sticks and slips (SSI at the bit 5.0, stuck 67 % of the time, the surface torque
    swinging 27 kN m); with it the bit turns smoothly (SSI at the bit 0.041, never stuck) at
    the surface speed plus the motor's, the surface torque swings 0.43 kN m."""
    out = {}
    for motor in (None, True):
        s = DrillingSystem.from_preset("well-3km-motor", "stiff", rpm=40.0, wob=60e3,
                                       perturbation=1.0, motor=motor)
        r = s.run(40.0, record_every=10)
        k = r.t.size // 2
        w = r["omega_bit"][k:]
        out[motor] = (np.ptp(w) / (2 * np.mean(w)), np.mean(np.isin(r["mode"][k:], STUCK_MODES)),
                      np.ptp(r["torque_top"][k:]), np.ptp(r["omega_top"][k:]))
    print("SSI at the bit, stick fraction, surface torque and speed ranges:", out)
    bare, motor = out[None], out[True]
    assert bare[0] > 2.0 and bare[1] > 0.3  # stick-slip
    assert motor[0] < 0.1 and motor[1] == 0.0  # the bit isolated
    assert motor[2] < 0.1 * bare[2] and motor[3] < 0.1 * bare[3]


# -- the MudMotor FMU -------------------------------------------------------------------------
def _open(path, start=None, name="mm"):
    """The MudMotor FMU left in initialization mode (the caller leaves it)."""
    return open_fmu2(path, name, start, exit_init=False)[:2]


def _run(f, vr, k0, n):
    outs = [vr[k] for k in ("omega_rotor", "torque_stator", "dp", "omega_motor")]
    rows = []
    for k in range(k0, k0 + n):
        f.setReal([vr["omega_stator"], vr["torque_load"], vr["flow_rate"]],
                  [6.0 + 0.5 * ((k // 23) % 2), 2000.0 + 3000.0 * ((k // 41) % 2),
                   0.025 - 0.005 * ((k // 59) % 2)])
        f.doStep(k * H, H)
        rows.append(f.getReal(outs))
    return rows


def test_mudmotor_fmu_validates_and_declares_no_feedthrough(fmus):
    assert validate_fmu(str(fmus["MudMotor"])) == []
    md = read_model_description(str(fmus["MudMotor"]))
    outs = {u.variable.name: u.dependencies for u in md.outputs}
    assert set(outs) == {"omega_rotor", "torque_stator", "dp", "omega_motor"}
    assert all(d == [] for d in outs.values())


def test_fmu_state_restored_reruns_bit_for_bit(fmus):
    f, vr = _open(fmus["MudMotor"], {"omega_rotor_init": 18.0, "dp_init": 1.3e6})
    f.exitInitializationMode()
    _run(f, vr, 0, 150)
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    first = _run(f, vr, 150, 200)
    f.setFMUstate(state)
    assert _run(f, vr, 150, 200) == first
    g, vg = _open(fmus["MudMotor"], name="mm2")
    g.exitInitializationMode()
    g.setFMUstate(g.deSerializeFMUstate(blob))
    assert _run(g, vg, 150, 200) == first
    assert len({r[0] for r in first}) > 100  # the inputs move the state
    for x in (f, g):
        x.terminate()
        x.freeInstance()


def _status(fn, *args) -> int:
    from fmpy.fmi1 import FMICallException

    try:
        fn(*args)
        return 0
    except FMICallException as e:
        return e.status


def test_fmu_bad_parameters_and_inputs_are_errors_not_fatal(fmus):
    """A displacement of zero, an efficiency above 1: exitInitializationMode refused with
    fmi2Error (3; never fmi2Fatal); a flow below zero: that step discarded (2), the input
    corrected, the instance steps on."""
    for bad in ({"displacement": 0.0}, {"torque_max": 1e5}):
        f, vr = _open(fmus["MudMotor"], bad)
        assert _status(f.exitInitializationMode) == 3, bad
        f.terminate()
        f.freeInstance()
    f, vr = _open(fmus["MudMotor"])
    f.exitInitializationMode()
    st = _status(f.setReal, [vr["flow_rate"]], [-0.01])
    assert st in (0, 3)
    assert _status(f.doStep, 0.0, H) in (2, 3) if st == 0 else True
    f.setReal([vr["flow_rate"]], [0.02])  # corrected: the instance steps on
    assert _status(f.doStep, 0.0, H) == 0
    f.terminate()
    f.freeInstance()


# -- the four-FMU system ------------------------------------------------------------------------
def _motor_starts(rpm=50.0, perturbation=0.3):
    p = load_string_preset("well-3km-motor")
    st = string_starts(p, "ztorque", rpm=rpm, motor=p.motor)
    st["drillbit"]["perturbation"] = perturbation
    s = DrillingSystem.from_preset(p, controller="ztorque", rpm=rpm, perturbation=perturbation)
    st["drillstring"]["torque_init"] = s.string.torque_bottom  # the perturbed bit's torque
    return st, s


def test_four_fmus_equal_the_in_process_system(fmus):
    """Same models, same Gauss-Seidel order (TopDrive, DrillString, MudMotor, DrillBit):
    every compared column agrees to 2e-12 of its size over 2 s (measured 1.8e-13)."""
    st, s = _motor_starts()
    with make_string_master(st, fmus["DrillString"].parent) as m:
        r = m.run(2.0, H)
    ref = s.run(2.0)
    worst = 0.0
    for col, var in [("omega_bit", "drillbit.omega_bit"), ("omega_top", "topdrive.omega_top"),
                     ("torque_top", "drillstring.torque_top"), ("wob", "drillbit.wob"),
                     ("rop", "drillbit.rop"), ("torque_string", "drillbit.torque_string"),
                     ("motor_dp", "mudmotor.dp"), ("omega_motor", "mudmotor.omega_motor")]:
        scale = np.max(np.abs(ref[col]))
        err = np.max(np.abs(r[var] - ref[col])) / scale
        worst = max(worst, err)
        assert err <= 2e-12, col
    assert np.ptp(ref["omega_bit"]) > 0.1 and np.ptp(ref["motor_dp"]) > 1e5
    print(f"four FMUs = in process to {worst:.2g} of the size")


def test_the_ssp_file_is_valid_and_libcosim_runs_it(fmus, tmp_path):
    import zipfile

    n = 300
    st, _ = _motor_starts(60.0, 1.0)
    ssp = write_string_ssp(tmp_path / "motor.ssp", st, fmus["DrillString"].parent,
                           t_end=n * H)
    with zipfile.ZipFile(ssp) as z:
        check_ssd(z.read("SystemStructure.ssd").decode())
        assert "resources/MudMotor.fmu" in z.namelist()
    names = [("drillbit", "omega_bit"), ("mudmotor", "dp"), ("mudmotor", "omega_rotor"),
             ("drillstring", "torque_top")]
    got = libcosim_rows(ssp, names, n, H)
    with make_string_master(st, fmus["DrillString"].parent, algorithm="jacobi",
                            record=RECORD + ["mudmotor.omega_rotor"]) as m:
        r = m.run(n * H, H)
    ref = np.column_stack([r[f"{i}.{v}"][1:] for i, v in names])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    assert np.ptp(ref[:, 1]) > 1e4


def test_cosim_ssp_runs_the_four_fmu_file(fmus, tmp_path, capsys):
    st, _ = _motor_starts(60.0, 1.0)
    ssp = write_string_ssp(tmp_path / "motor.ssp", st, fmus["DrillString"].parent, t_end=0.2)
    rc, out, err = run_cli(["cosim", "--ssp", str(ssp), "--json"], capsys)
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["steps"] == 200
    with make_string_master(st, fmus["DrillString"].parent) as m:
        ref = m.run(0.2, H)
    assert summary["final"]["mudmotor.dp"] == pytest.approx(float(ref["mudmotor.dp"][-1]),
                                                            rel=1e-12)


def test_stall_warning_is_one_line_and_the_run_goes_on(tmp_path, capsys):
    from fmu_drill.physics.string import strings_dir

    text = (strings_dir() / "well-3km-motor.toml").read_text()
    p = tmp_path / "weak-motor.toml"
    p.write_text(text.replace("\ntorque_max = 7500.0", "\ntorque_max = 2000.0"))
    rc, out, err = run_cli(["string", "run", "--preset", str(p), "--t-end", "2", "--json"],
                           capsys)
    assert rc == 0
    assert err.count("\n") == 1 and err.startswith("fmu-drill: warning: ")
    assert "stall torque 2000 N m" in err and "below the bit's steady torque" in err
    r = json.loads(out)
    assert r["omega_bit_mean"] < 0.05 and r["stick_fraction"] > 0.9  # the bit stops
    assert r["motor_dp_max"] > 5 * 4.5e6  # the pressure spikes
    assert r["omega_motor_mean"] < 0  # the string turns on, the rotor held by the bit


def test_fmi3_four_fmu_ssp_runs_as_the_fmi2_one_bit_for_bit(fmus, tmp_path):
    """The FMI 3.0 twins (``build --fmi 3``) in the four-FMU SSP file (``write_fmi3_ssps``'s
    StringMotorSystem_fmi3.ssp) give the FMI 2.0 file's run bit for bit."""
    from fmu_drill.cosim.build3 import build_fmus3, write_motor_ssp
    from fmu_drill.cosim.master3 import run_ssp3
    from fmu_drill.cosim.ssp_reader import run_ssp
    from fmu_drill.cosim.string_system import MOTOR_FMUS, MOTOR_ORDER

    f3 = build_fmus3(tmp_path / "fmi3", MOTOR_FMUS)
    three = write_motor_ssp(tmp_path / "m3.ssp", {k: f3[n] for k, n in
                                                  zip(MOTOR_ORDER, MOTOR_FMUS, strict=True)})
    two = write_motor_ssp(tmp_path / "m2.ssp", {k: fmus[n] for k, n in
                                                zip(MOTOR_ORDER, MOTOR_FMUS, strict=True)})
    rec = RECORD + MOTOR_RECORD
    got = run_ssp3(three, 0.2, H, record=rec)
    ref, _ = run_ssp(two, 0.2, H, record=rec, keep=None)
    for k in rec:
        assert np.array_equal(np.asarray(ref[k]), got[k]), k
    assert got["mudmotor.dp"][0] > 1e6


def test_string_run_and_cosim_string_run_the_motor_alike(fmus, capsys):
    """`string run` (in process) and `cosim --string` (four FMUs) of well-3km-motor: the same
    metrics, the motor's among them, to 1e-9 (the FMUs' runs equal the in-process one to
    round-off)."""
    args = ["--t-end", "0.5", "--flow", "0.022", "--json"]
    rc, out, err = run_cli(["string", "run", "--preset", "well-3km-motor", *args], capsys)
    assert rc == 0, err
    a = json.loads(out)
    rc, out, err = run_cli(["cosim", "--string", "well-3km-motor", "--fmus",
                            str(fmus["DrillString"].parent), *args], capsys)
    assert rc == 0, err
    b = json.loads(out)
    assert a["motor"] == b["motor"] == "on" and a["flow_rate"] == 0.022
    for k in ("omega_bit_mean", "motor_dp_mean", "omega_motor_mean", "rop",
              "surface_torque_mean"):
        assert b[k] == pytest.approx(a[k], rel=1e-9), k
    m = load_string_preset("well-3km-motor").motor.with_(flow_rate=0.022)
    # steady: on the speed-torque line at the mean pressure's torque
    assert a["omega_motor_mean"] == pytest.approx(m.speed(m.a * a["motor_dp_mean"]), rel=1e-6)


def test_fmu_takes_a_changed_step_size_exactly(fmus):
    """The FMU's propagators follow the communication step: steps of 1, 0.5, 0.25 and 2 ms give
    the motor's own steps of those sizes (the same function, numba off) to round-off."""
    f, vr = _open(fmus["MudMotor"], {"omega_rotor_init": 18.0, "dp_init": 1.3e6,
                                     "torque_load": 2500.0, "omega_stator": 6.0})
    f.exitInitializationMode()
    mo = M.record(H, 18.0, 1.3e6, 2500.0, 6.0)
    t = 0.0
    for h in [1e-3] * 5 + [5e-4] * 4 + [2.5e-4] * 8 + [2e-3] * 3:
        f.doStep(t, h)
        t += h
        if h != mo[M_H]:  # a new step size, the state kept
            new = M.record(h, mo[M_W], mo[M_P], 0.0)
            new[M_W:] = mo[M_W:]
            mo = new
        motor_step(mo, 6.0, 2500.0)
        got = f.getReal([vr["omega_rotor"], vr["dp"]])
        assert got[0] == pytest.approx(mo[M_W], rel=1e-13)
        assert got[1] == pytest.approx(mo[M_P], rel=1e-13)
    f.terminate()
    f.freeInstance()


def test_the_string_figure_draws_the_motor_panel(tmp_path):
    """plot_string_system (string run --plot, cosim --string --plot): with a motor in the
    record a fifth panel (its differential pressure and speed), without one four; the panel
    shows the record's dp (its axis spans the recorded range)."""
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from fmu_drill.plotting import string as PS

    runs = {}
    for name in ("well-3km-motor", "well-3km"):
        s = DrillingSystem.from_preset(name)
        runs[name] = s.run(0.3)
        assert ("motor_dp" in runs[name].data) == (name == "well-3km-motor")
    axes = {}
    real_close = plt.close

    def keep(fig):  # the figure's panels, read before it is closed
        axes[len(axes)] = fig.axes
        real_close(fig)

    PS.plt.close = keep
    try:
        for k, res in enumerate(runs.values()):
            PS.plot_string_system(res, tmp_path / f"f{k}.png")
    finally:
        PS.plt.close = real_close
    shapes = [mpimg.imread(tmp_path / f"f{k}.png").shape[0] for k in range(2)]
    assert shapes == [round(11.5 * 110), round(9.5 * 110)]
    motor_axes, bare_axes = axes[0], axes[1]
    assert len(motor_axes) == 6 and len(bare_axes) == 4  # (5 panels + the speed's twin axis)
    assert motor_axes[4].get_ylabel() == "motor dp [MPa]"
    lo, hi = motor_axes[4].get_ylim()
    dp = runs["well-3km-motor"]["motor_dp"] / 1e6
    assert lo <= dp.min() and dp.max() <= hi and dp.max() > 0.5


def test_the_autodriller_holds_its_weight_with_the_motor(capsys):
    """string run --autodriller with a motor (in process): the weight settles at the
    set-point (within 0.5 % over 50-60 s), the bit's torque at its steady value for that
    weight, the motor on its speed-torque line at the torque its dp gives (1e-5); the stall
    warning is taken at the weight the autodriller holds (a flow whose stall torque lies
    between the bit's steady torques at 45 and 60 kN warns only with wob=60000)."""
    from fmu_drill.numerics.drilling_system import preset_system
    from fmu_drill.physics.autodriller import AutodrillerParams

    p = load_string_preset("well-3km-motor")
    m = p.motor
    s = DrillingSystem.from_preset(p, autodriller=AutodrillerParams("wob", 60000.0))
    r = s.run(60.0, record_every=10)
    k = r.t > 50.0
    t0 = preset_system(p, wob=60000.0)[2].T0
    assert np.mean(r["wob"][k]) == pytest.approx(60000.0, rel=5e-3)
    assert np.mean(r["torque_bit"][k]) == pytest.approx(t0, rel=5e-3)
    dp = np.mean(r["motor_dp"][k])
    assert np.mean(r["omega_motor"][k]) == pytest.approx(m.speed(m.a * dp), rel=1e-5)
    lo, hi = (preset_system(p, wob=w)[2].T0 for w in (45000.0, 60000.0))
    flow = 0.5 * (lo + hi) * m.leakage / m.a  # (below torque_max the stall torque is a Q/c_l)
    assert lo < m.with_(flow_rate=flow).stall_torque < hi
    base = ["string", "run", "--preset", "well-3km-motor", "--flow", f"{flow:.6g}",
            "--t-end", "0.2", "--json"]
    rc, out, err = run_cli(base, capsys)
    assert rc == 0 and "stall" not in err
    rc, out, err = run_cli(base + ["--autodriller", "wob=60000"], capsys)
    assert rc == 0 and err.count("\n") == 1 and "stall torque" in err, err
    assert json.loads(out)["autodriller"]["setpoint"] == 60000.0
