"""The well in the FMUs: the DrillString FMU with a survey and wall friction against the core
(compiled ahead of time and plain), the three-FMU J well and the off-bottom TopDrive +
DrillString against the in-process system, the SSP file in `cosim --ssp` and libcosim, the
FMU state with the face state (rollback bit for bit), bad well parameters refused by name,
the CLI's metrics and its bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import assert_one_line, run_cli
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from libcosim_rows import libcosim_rows
from test_fmu_build import built_fmus
from test_string_fmu import _close, _open

from fmu_drill.cosim.string_system import (
    as_system_result,
    make_string_master,
    string_starts,
    string_values,
    well_values,
    write_string_ssp,
)
from fmu_drill.numerics import string_friction as SF
from fmu_drill.numerics.drilling_system import (
    DrillingSystem,
    along_hole_weight,
    drilling_metrics,
    well_contact,
)
from fmu_drill.numerics.string_kernel import DrillStringModel
from fmu_drill.physics.string import load_string_preset

H = 1e-3
J = "well-j-2500"
COLS = [("omega_bit", "drillbit.omega_bit"), ("omega_top", "topdrive.omega_top"),
        ("torque_top", "drillstring.torque_top"), ("wob", "drillbit.wob"),
        ("rop", "drillbit.rop"), ("hook_load", "drillstring.hook_load")]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _dir(fmus):
    return fmus["DrillString"].parent


def _well_start(p, wob=45e3, off_bottom=False, **kw):
    """The J well's string at rest (held by the wall), the bit carrying ``wob``."""
    return {**string_values(p.string), **well_values(p, wob, off_bottom), "omega_init": 0.0,
            "torque_init": 0.0, "velocity_init": 0.0, "force_init": 0.0 if off_bottom else wob,
            "hook": 0, **kw}


def _inputs(k):
    """A start-up: the top at rest for 0.2 s, then turning at 8 rad/s (the string winds up
    against the wall, breaks off at about 0.98 s, sticks and slips); no bit torque; the bit's
    axial velocity stepping between 0 and 4 mm/s (on bottom)."""
    return (0.0 if k < 200 else 8.0, 0.0, 0.004 * ((k // 137) % 2), 0.0)


def _run(f, vr, k0, n, off_bottom=False):
    outs = ["torque_top", "omega_bottom", "phi_bottom", "force_bottom", "hook_load",
            "velocity_top", "friction_work"]
    ins = [vr[k] for k in ("omega_top", "torque_bottom", "velocity_bottom")]
    rows = []
    for k in range(k0, k0 + n):
        w, tb, vb, _ = _inputs(k)
        f.setReal(ins, [w, 0.0 if off_bottom else tb, 0.0 if off_bottom else vb])
        f.doStep(k * H, H)
        rows.append(f.getReal([vr[o] for o in outs]) + f.getBoolean([vr["bottom_stuck"]]))
    return rows


def test_fmpy_validate_the_rebuilt_fmus(fmus):
    for name in ("DrillString", "TopDrive", "DrillBit"):
        assert validate_fmu(str(fmus[name])) == [], name


@pytest.mark.parametrize("compiled", [True, False])
def test_drillstring_fmu_with_the_well_equals_the_core_bit_for_bit(fmus, compiled):
    """The J well's survey and wall friction as FMU parameters: the face loads computed at
    instantiation as the in-process system does (well_contact -> set_wall_friction), the
    face pass in the stepper compiled ahead of time (or plain), the face speeds exchanged
    after each step: every output equals DrillStringModel stepped by the host's JIT (bit for
    bit, but for the dissipated work: a reassociated sum, equal to round-off)."""
    p = load_string_preset(J)
    n = 1500 if compiled else 300
    f, vr, _, log = _open(fmus["DrillString"], {**_well_start(p), "compiled_kernel": compiled})
    assert ("compiled ahead of time" in log[0][1]) == compiled
    rows = _run(f, vr, 0, n)
    _close(f)
    m = DrillStringModel(p.string, dt=H, friction=True)
    well_contact(p, 45e3).apply(m)
    m.set_steady(0.0, 0.0, 0.0, 45e3)
    weight = along_hole_weight(p)  # the hook load of a deviated well: from its TVD
    ref = []
    for k in range(n):
        w, tb, vb, _ = _inputs(k)
        m.set_inputs(omega_top=w, torque_bottom=tb, velocity_bottom=vb)
        m.advance((k + 1) * H)
        o = m.outputs()
        tor = m.torsion
        stuck = tor.cell_state[SF.CS_W, tor.n - 1] == 0.0
        ref.append([o["torque_top"], o["omega_bottom"], o["phi_bottom"], o["force_bottom"],
                    weight - m.axial.output_values()[0], o["velocity_top"], m.friction_work,
                    stuck])
    got, r = np.array(rows, dtype=float), np.array(ref, dtype=float)
    assert np.array_equal(np.delete(got, 6, axis=1), np.delete(r, 6, axis=1))
    assert np.all(np.abs(got[:, 6] - r[:, 6]) <= 1e-13 * r[:, 6])
    assert r[-1, 6] > 0.0 and np.ptp(r[:, 3]) > 1e3  # friction works; the bit is loaded
    if compiled:  # the bottom face held by the wall, then sliding
        assert 0 < r[:, 7].sum() < n


def _both(fmus, preset, off_bottom=False, start="steady", t_end=3.0, perturbation=0.0):
    st = string_starts(preset, "softspeed", off_bottom=off_bottom, start=start)
    kw = {"perturbation": perturbation} if perturbation else {}
    s = DrillingSystem.from_preset(preset, controller="softspeed", off_bottom=off_bottom,
                                   start=start, **kw)
    if perturbation:
        st["drillbit"]["perturbation"] = perturbation
        st["drillstring"]["torque_init"] = s.string.torque_bottom
    with make_string_master(st, _dir(fmus)) as m:
        r = m.run(t_end, H)
        ds = m.fmus["drillstring"]
        work = float(ds.call("getReal", [ds.vr("friction_work")])[0])
    ref = s.run(t_end)
    return as_system_result(r), ref, work, s


@pytest.mark.parametrize("off_bottom, start", [(False, "steady"), (True, "steady"),
                                               (True, "rest")])
def test_fmus_of_the_j_well_equal_the_in_process_system(fmus, off_bottom, start):
    """Three FMUs on bottom (the bit perturbed: torsional and axial waves), TopDrive +
    DrillString off bottom (steady rotation, and a start-up from rest that sticks and slips):
    the in-process DrillingSystem.from_preset to 1e-10 of each column's scale, the
    dissipated work too."""
    r, ref, work, s = _both(fmus, J, off_bottom, start, 3.0, 0.0 if off_bottom else 0.3)
    diffs = {}
    for col in [c for c, _ in COLS] + ["mode"]:
        scale = max(np.max(np.abs(ref[col])), 1.0)
        np.testing.assert_allclose(r[col], ref[col], rtol=0, atol=1e-10 * scale, err_msg=col)
        diffs[col] = float(np.max(np.abs(r[col] - ref[col])) / scale)
    print(f"J well, off_bottom={off_bottom}, start={start}: largest difference / scale "
          + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items())
          + f"; friction work {work:.6g} J, in process {s.strings.friction_work:.6g} J")
    assert abs(work - s.strings.friction_work) <= 1e-10 * s.strings.friction_work
    assert work > 1e3
    if off_bottom:
        assert np.all(r["wob"] == 0.0) and np.ptp(r["hook_load"]) == 0.0
    if start == "rest":  # the start-up: the bit held by the wall, then turning
        mode = ref["mode"]
        assert np.ptp(ref["omega_bit"]) > 1.0 and 0 < np.mean(mode == mode.max()) < 1


def test_ssp_of_the_j_well_in_cosim_ssp_and_libcosim(fmus, tmp_path, capsys):
    """write_string_ssp of the J well (its survey and friction among the parameters) runs in
    `cosim --ssp` (= the fmpy master, Gauss-Seidel, bit for bit) and in libcosim (= the
    fmpy master, Jacobi, to 1e-12)."""
    n = 400
    st = string_starts(J, "softspeed")
    st["drillbit"]["perturbation"] = 1.0
    ssp = write_string_ssp(tmp_path / "j.ssp", st, _dir(fmus), t_end=n * H)
    rc, out, err = run_cli(["cosim", "--ssp", str(ssp), "--json", "--out",
                            str(tmp_path / "j.npz")], capsys)
    assert rc == 0, err
    got = np.load(tmp_path / "j.npz")
    with make_string_master(st, _dir(fmus)) as m:
        ref = m.run(n * H, H)
    for _, var in COLS:
        assert np.array_equal(got[var.replace(".", "__")], ref[var]), var
    assert np.ptp(ref["drillbit.omega_bit"]) > 1e-2
    names = [("drillbit", "omega_bit"), ("drillstring", "torque_top"),
             ("drillstring", "friction_work"), ("topdrive", "omega_top")]
    rows = libcosim_rows(ssp, names, n, H)
    with make_string_master(st, _dir(fmus), algorithm="jacobi",
                            record=[f"{i}.{v}" for i, v in names]) as m:
        rj = m.run(n * H, H)
    want = np.column_stack([rj[f"{i}.{v}"][1:] for i, v in names])
    np.testing.assert_allclose(rows, want, rtol=1e-12, atol=1e-12)
    assert want[-1, 2] > 1e3  # the wall friction is on in libcosim too


@pytest.mark.parametrize("off_bottom", [False, True])
def test_state_with_the_face_state_reruns_bit_for_bit(fmus, off_bottom):
    """fmi2GetFMUstate / SetFMUstate and (de)serialisation mid-run on the DrillString FMU of
    the J well with the wall friction on, on and off bottom: the rerun equals the first run
    bit for bit; the state holds every cell's face state (stuck flag, force, the other
    family's speed)."""
    p = load_string_preset(J)
    start = _well_start(p, 0.0 if off_bottom else 45e3, off_bottom)
    f, vr, _, _ = _open(fmus["DrillString"], start)
    _run(f, vr, 0, 700, off_bottom)
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    first = _run(f, vr, 700, 600, off_bottom)
    f.setFMUstate(state)
    assert _run(f, vr, 700, 600, off_bottom) == first
    g, vr2, _, _ = _open(fmus["DrillString"], start, "ds2")
    s2 = g.deSerializeFMUstate(blob)
    g.setFMUstate(s2)
    assert _run(g, vr2, 700, 600, off_bottom) == first
    f.freeFMUstate(state)
    g.freeFMUstate(s2)
    _close(f, g)
    stuck = [r[-1] for r in first]
    assert any(stuck) and not all(stuck)  # the bottom face sticks and slips after the save
    m = DrillStringModel(p.string, dt=H, friction=True)
    assert m.torsion.cell_state.shape[0] >= 3 and len(blob) > m.state_size * 8


def test_three_fmu_state_reruns_bit_for_bit(fmus):
    """The master's getFMUstate of every FMU mid-run (J well on bottom, the bit perturbed;
    and off bottom from rest), then a rerun from it: bit for bit."""
    for off in (False, True):
        st = string_starts(J, "softspeed", off_bottom=off, start="rest" if off else "steady")
        if not off:
            st["drillbit"]["perturbation"] = 0.5
        with make_string_master(st, _dir(fmus)) as m:
            m.run(0.8, H)
            saved = m.get_states()
            a = m.run(1.6, H)
            m.set_states(saved)
            m.t = 0.8
            b = m.run(1.6, H)
            m.free_states(saved)
        for k in a.data:
            assert np.array_equal(a[k], b[k]), (off, k)
        assert np.ptp(a["topdrive.omega_top"]) > 1e-4


@pytest.mark.parametrize("start, name", [
    ({"n_stations": 1}, "n_stations"),
    ({"n_stations": 51}, "n_stations"),
    ({"survey_inc_3": 181.0}, "survey_inc_3"),
    ({"survey_md_3": 1400.0}, "survey_md_3"),
    ({"survey_md_1": 5.0}, "survey_md_1"),
    ({"survey_md_4": 2400.0}, "survey_md_4"),
    ({"friction_static": -0.1}, "friction_static"),
    ({"friction_dynamic": 0.4}, "friction_dynamic"),
    ({"stribeck_speed": -1.0}, "stribeck_speed"),
    ({"lumped_length": -1.0}, "lumped_length"),
    ({"wall_wob": float("nan")}, "wall_wob"),
    ({"survey_azi_2": -1.0}, "survey_azi_2"),
])
def test_bad_well_parameters_refused_with_their_name(fmus, start, name):
    """Refused at fmi2ExitInitializationMode with fmi2Error (never fmi2Fatal), the message
    naming the parameter; a doStep after it is refused; the instance terminates and frees."""
    p = load_string_preset(J)
    f, vr, _, log = _open(fmus["DrillString"], {**_well_start(p), **start}, init=False)
    with pytest.raises(FMICallException) as e:
        f.exitInitializationMode()
    assert e.value.status == 3  # fmi2Error
    msgs = [m for st, m in log if st >= 2]
    assert msgs and name in msgs[0], log
    with pytest.raises(FMICallException):
        f.doStep(0.0, H)
    _close(f)


def test_cli_cosim_string_reports_the_surface_torque_and_hook_load(fmus, capsys):
    """JSON of `cosim --string` (on and off bottom) has surface_torque_mean/max and
    hook_load_mean over the second half, equal to the in-process run's metrics."""
    for extra, off in (([], False), (["--off-bottom", "--start", "rest"], True)):
        rc, out, err = run_cli(["cosim", "--string", J, "--t-end", "1.5", "--json", "--fmus",
                                str(_dir(fmus)), *extra], capsys)
        assert rc == 0, err
        d = json.loads(out)
        s = DrillingSystem.from_preset(J, controller="softspeed", off_bottom=off,
                                       start="rest" if off else "steady")
        want = drilling_metrics(s.run(1.5), s.bit_params.a)
        for k in ("surface_torque_mean", "surface_torque_max", "hook_load_mean",
                  "stick_fraction"):
            assert abs(d[k] - want[k]) <= 1e-10 * max(abs(want[k]), 1.0), (k, d[k], want[k])
        assert d["off_bottom"] is off and d["friction_work"] > 0
        assert abs(d["friction_work"] - s.strings.friction_work) <= 1e-9 * d["friction_work"]


@pytest.mark.parametrize("args, words", [
    (["--off-bottom"], ["--off-bottom", "--string"]),
    (["--start", "rest"], ["--start", "--string"]),
    (["--string", J, "--off-bottom", "--wob", "1e4"], ["--wob", "--off-bottom"]),
    (["--string", J, "--start", "sideways"], ["--start", "rest"]),
    (["--ssp", "SSP", "--off-bottom"], ["--off-bottom", "--ssp"]),
])
def test_cli_bad_well_options_one_line_exit_2(tmp_path, capsys, args, words):
    (tmp_path / "x.ssp").write_bytes(b"not read: the options are checked first")
    args = [str(tmp_path / "x.ssp") if a == "SSP" else a for a in args]
    png = tmp_path / "x.png"
    rc, _, err = run_cli(["cosim", *args, "--plot", str(png)], capsys)
    assert_one_line(rc, err, *words)
    assert not png.exists()


def test_survey_of_too_many_stations_is_refused_before_any_build(tmp_path, capsys):
    """A preset whose survey has more stations than the DrillString FMU takes: one line
    naming the survey and the limit, before any FMU is built or run."""
    import re

    from fmu_drill.physics.string import string_preset_path

    src = load_string_preset(J).well.trajectory.stations
    md = np.linspace(0.0, 2500.0, 60)
    inc = np.interp(md, src[:, 0], src[:, 1])
    survey = "survey = [" + ", ".join(f"[{float(a)!r}, {float(b)!r}, 0.0]" for a, b in
                                      zip(md, inc, strict=True)) + "]"
    text = re.sub(r"^survey = .*$", survey, string_preset_path(J).read_text(), flags=re.M)
    p = tmp_path / "many.toml"
    p.write_text(text)
    assert len(load_string_preset(str(p)).well.trajectory.stations) == 60
    rc, _, err = run_cli(["cosim", "--string", str(p), "--t-end", "1", "--plot",
                          str(tmp_path / "x.png")], capsys)
    assert_one_line(rc, err, "survey", "50")
    assert not (tmp_path / "x.png").exists()


def test_exchange_is_exported_by_the_compiled_stepper():
    """The DrillString FMU's extension exports exchange_lines (the combined slip between the
    families) besides the stepper; the face pass is compiled into advance."""
    from fmu_drill.cosim.build import aot_kernel
    from fmu_drill.numerics.string_aot import EXPORTS, EXT

    assert ("exchange", "exchange_lines", "void(f8[::1], i8[::1], f8[::1], i8[::1])") in EXPORTS
    path = aot_kernel(fmu="DrillString")
    assert path is not None
    import importlib.util

    spec = importlib.util.spec_from_file_location(EXT, path)
    ext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext)
    assert callable(ext.exchange) and callable(ext.advance)


def test_portable_and_avx2_builds_of_the_stepper_equal_the_jit_bit_for_bit():
    """The DrillString FMU ships the stepper twice, portable and for x86-64-v3 (AVX2: the
    face pass four faces at a time), and takes the AVX2 one where the CPU has it. On the J
    well with the wall friction in both families (stick and slip, the exchange), the host's
    JIT, both builds, and both lines stepped one by one or as one pair call give the same
    state bit for bit (no fused multiply-add, no reassociation but in the friction work's
    sum: the vector code is exact, and the work's vectorised order the same)."""
    import importlib.util
    import platform

    from fmu_drill.cosim.build import aot_kernel, variant_files
    from fmu_drill.numerics import string_aot as SA
    from fmu_drill.numerics import string_stepper as W
    from fmu_drill.numerics.drilling_system import DrillingSystem

    path = aot_kernel(fmu="DrillString")
    assert path is not None
    builds = [path, *variant_files(path)]
    if platform.machine().lower() in ("x86_64", "amd64"):
        assert [f.name.split(".")[0] for f in builds] == [SA.EXT, SA.EXT_AVX2]
    mods = []
    for f in builds:
        spec = importlib.util.spec_from_file_location(f.name.split(".")[0], f)
        mod = importlib.util.module_from_spec(spec)
        if f.name.startswith(SA.EXT_AVX2) and not SA.has_avx2():
            continue  # (this CPU cannot run the AVX2 build: the FMU takes the portable one)
        spec.loader.exec_module(mod)
        mods.append(mod)
    s = DrillingSystem.from_preset(load_string_preset("well-j-2500"), controller="stiff",
                                   rpm=30.0)
    s.run(2.0)  # a state with faces stuck and sliding
    tor, ax = s.strings.torsion, s.strings.axial
    rng = np.random.default_rng(5)
    inputs = rng.normal(1.0, 0.3, (400, 2))

    def run(step):
        F = [tor.F.copy(), tor.I.copy(), ax.F.copy(), ax.I.copy()]
        t = tor.t
        for k, (a, b) in enumerate(inputs):
            F[0][W.N_AB * tor.n + W.N_S + W.U_OMTOP] = 3.0 * a  # top speed [rad/s]
            F[2][W.N_AB * ax.n + W.N_S + W.U_OMBOT] = 0.004 * b  # the bit's axial speed [m/s]
            t += 1e-3 * (1 + k % 3)
            step(*F, t)
        return np.concatenate([F[0], F[2]])

    def jit(Ft, It, Fa, Ia, t):
        W.advance_to(Ft, It, t)
        W.advance_to(Fa, Ia, t)
        W.exchange_lines(Ft, It, Fa, Ia)

    ref = run(jit)
    assert np.any(ref != np.concatenate([tor.F, ax.F]))  # it moved
    for mod in mods:
        def pair(Ft, It, Fa, Ia, t, m=mod):
            m.pair(Ft, It, Fa, Ia, t, 2)

        def one_by_one(Ft, It, Fa, Ia, t, m=mod):
            m.advance(Ft, It, t)
            m.advance(Fa, Ia, t)
            m.exchange(Ft, It, Fa, Ia)

        assert np.array_equal(run(pair), ref), mod.__name__
        assert np.array_equal(run(one_by_one), ref), mod.__name__
    assert len(mods) == (2 if SA.has_avx2() else 1)


def test_pycc_honours_the_numpy_error_model_of_a_called_kernel(tmp_path):
    """face_pass is ``fmu_drill.jit.njit(numpy_errors=True)`` and reached from the exported
    ``advance``: numba.pycc compiles a called dispatcher with its own error model (a division
    by zero gives inf), while a default kernel raises ZeroDivisionError; so the compiled
    stepper of the FMU has the face pass's numpy error model, as the host's JIT."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        from numba.pycc import CC
        from fmu_drill.jit import njit

        @njit(numpy_errors=True)
        def div_np(a, b):
            return a / b

        @njit
        def div_py(a, b):
            return a / b

        def f_np(a, b):
            return div_np(a, b)

        def f_py(a, b):
            return div_py(a, b)

        cc = CC("errm_ext")
        cc.output_dir = "."
        cc.export("f_np", "f8(f8, f8)")(f_np)
        cc.export("f_py", "f8(f8, f8)")(f_py)
        cc.compile()
        import errm_ext
        print(errm_ext.f_np(1.0, 0.0))
        try:
            errm_ext.f_py(1.0, 0.0)
        except ZeroDivisionError:
            print("raised")
    """)
    (tmp_path / "errm.py").write_text(code)  # a file: the kernels cache on disk
    r = subprocess.run([sys.executable, "errm.py"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["inf", "raised"]


@pytest.mark.parametrize("change, words", [
    ({"survey_md_3": 1400.0}, ["survey_md_3", "strictly increasing"]),  # at initialization
    ({"survey_inc_3": 181.0}, ["survey_inc_3", "[0, 180] deg"]),  # before any FMU starts
    ({"friction_dynamic": 0.5}, ["friction_dynamic", "friction_static"]),
])
def test_bad_well_values_in_an_ssp_file_are_one_line_exit_2(fmus, tmp_path, capsys, change,
                                                             words):
    st = string_starts(J, "softspeed")
    st["drillstring"].update(change)
    ssp = write_string_ssp(tmp_path / "bad.ssp", st, _dir(fmus), t_end=0.1)
    rc, _, err = run_cli(["cosim", "--ssp", str(ssp), "--out", str(tmp_path / "o.npz")],
                         capsys)
    assert_one_line(rc, err, *words)
    assert not (tmp_path / "o.npz").exists()


@pytest.mark.parametrize("preset", ["well-3d-3000", "well-h-3000"])
@pytest.mark.parametrize("off_bottom, start", [(False, "steady"), (True, "rest")])
def test_fmus_of_the_3d_and_horizontal_wells_equal_the_in_process_system(fmus, preset,
                                                                          off_bottom, start):
    """The 3-D build-and-turn well (its survey from a csv, 10 stations) and the horizontal
    well (a 1260 m lateral): the same equality, 2 s."""
    r, ref, work, s = _both(fmus, preset, off_bottom, start, 2.0)
    for col in [c for c, _ in COLS] + ["mode"]:
        scale = max(np.max(np.abs(ref[col])), 1.0)
        np.testing.assert_allclose(r[col], ref[col], rtol=0, atol=1e-10 * scale, err_msg=col)
    assert abs(work - s.strings.friction_work) <= 1e-10 * s.strings.friction_work
    assert work > 0.0
