"""The in-process drilling system: the lumped limit gives back today's top drive + DrillBit
system; rollback; the fused compiled loop equals the step-by-step system bit for bit; the CLI
of ``fmu-drill string`` and the presets list."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fmu_drill.cli import main
from fmu_drill.jit import ENABLED as NUMBA
from fmu_drill.numerics.drillbit_model import DrillBitModel, field_like_params
from fmu_drill.numerics.drilling_system import RECORD, DrillingSystem, drilling_metrics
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
    # axially the string of zero length passes the held hook load: exactly W0 on the bit
    assert np.all(res["force_bottom"] == bit.W0)


def test_short_light_string_gives_todays_system_to_the_coupling_error():
    bit = field_like_params()
    tdp = TopDriveParams(controller="stiff", omega_sp=bit.Omega0)
    ref = _todays_system(bit, tdp, 5000)
    short = DrillString((Section(1.0, 0.127, 0.1086),))  # 1 m: 1e-6 of the field C's compliance
    s = DrillingSystem(short, bit, tdp, step=H, string_dt=1e-4, perturbation=1.0)
    w = s.run(5.0)["omega_bit"][1:]
    # one communication step of lag in the top torque (string state, not feedthrough):
    # measured 0.55 % of the oscillation over 5 s (docs/string.md)
    assert np.abs(w - ref).max() < 6e-3 * np.abs(ref - bit.Omega0).max()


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
    # f_1 = c/(4 L), c = sqrt(G/rho) of steel (79.3 GPa, 7850 kg/m^3)
    assert out["frequencies_hz"][0] == pytest.approx(math.sqrt(79.3e9 / 7850.0) / 12000.0,
                                                     rel=1e-12)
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


def test_a_preset_is_read_once_along_every_path(monkeypatch, capsys):
    """The in-process system, the three-FMU start values, the controller study (comparison
    and reflection) and the CLI read a preset named to them once and pass the object on
    (the three-FMU run itself: tests/test_string_fmu_system.py)."""
    import fmu_drill.physics.string as S
    from fmu_drill.cosim.string_system import string_starts
    from fmu_drill.studies.string_controllers import compare_controllers, reflection_study

    loads: list = []
    real = S.load_string_preset
    monkeypatch.setattr(S, "load_string_preset", lambda name: loads.append(name) or real(name))
    counts = []
    for run in (lambda: DrillingSystem.from_preset("well-2km", "stiff"),
                lambda: string_starts("well-2km", "ztorque"),
                lambda: compare_controllers("well-2km", rpms=(60, 80), t_end=0.02),
                lambda: reflection_study("well-2km", freqs=[0.2], dt=0.01),
                lambda: main(["string", "run", "--preset", "well-2km", "--t-end", "0.02",
                              "--json"])):
        loads.clear()
        run()
        counts.append(len(loads))
    capsys.readouterr()
    assert counts == [1] * 5


def test_presets_lists_the_strings_with_their_length(capsys):
    assert main(["presets", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    strings = {p["name"]: p["length"] for p in out["presets"] if p["kind"] == "string"}
    assert strings == {"well-2km": 2000.0, "well-3km": 3000.0, "well-5km": 5000.0,
                       "well-j-2500": 2500.0, "well-3d-3000": 3000.0, "well-h-3000": 3000.0,
                       "well-3km-motor": 3000.0}


# -- one call of the loop for a run against one call per step --------------------------------
numba_only = pytest.mark.skipif(not NUMBA, reason="compiled loop (plain Python: too slow here)")


def _pair(string=None, controller="softspeed", **kw):
    """Two identical systems (the same parameters: from_preset once, then copied)."""
    a = DrillingSystem.from_preset("well-3km", controller=controller)
    string = a.string.string if string is None else string
    kw.setdefault("h_bit", a.bit.h)
    mk = lambda: DrillingSystem(string, a.bit_params, a.td_params, step=a.h, **kw)  # noqa: E731
    return mk(), mk()


def _assert_same_state(a, b):
    sa, sb = a.get_state(), b.get_state()
    assert sa[0] == sb[0] or np.array_equal(sa[0], sb[0], equal_nan=True)  # top drive
    np.testing.assert_array_equal(sa[1], sb[1])  # every cell, scalar state, inputs
    assert sa[3:6] == sb[3:6]  # top torque, time, step count
    if sa[6] is None or sb[6] is None:  # the axial string: every cell, state, inputs
        assert sa[6] is None and sb[6] is None
    else:
        np.testing.assert_array_equal(sa[6], sb[6])
    ia, ib = sa[2][0].arrays, sb[2][0].arrays  # the bit: every buffer of its integrator
    for k in ("HT", "HY", "HFM", "HFP", "EV", "S", "FS", "P"):
        np.testing.assert_array_equal(ia[k], ib[k], err_msg=k)
    assert len(ia["ev_chunks"]) == len(ib["ev_chunks"])
    for x, y in zip(ia["ev_chunks"], ib["ev_chunks"], strict=True):
        np.testing.assert_array_equal(x, y)
    assert sa[2][1:] == sb[2][1:]


def _assert_same_record(ra, rb):
    np.testing.assert_array_equal(ra.t, rb.t)
    for c in RECORD:
        np.testing.assert_array_equal(ra[c], rb[c], err_msg=c)


@numba_only
@pytest.mark.parametrize("controller", ["stiff", "softspeed", "ztorque"])
def test_fused_loop_equals_the_step_path_bit_for_bit(controller):
    """well-3km (934 torsional and 574 axial cells, two sections, damped), 6 s from a perturbed
    bit: every recorded sample and the whole final state (every cell of both families, the top
    drive, every buffer of the bit) are equal."""
    a, b = _pair(controller=controller, perturbation=0.3)
    assert a.string.cells >= 100
    ra, rb = a.run(6.0, fused=True), b.run(6.0, fused=False)
    _assert_same_record(ra, rb)
    _assert_same_state(a, b)
    assert np.ptp(ra["omega_bit"]) > 0.1 and np.ptp(ra["force_bottom"]) > 1e3  # it moves


@numba_only
def test_fused_loop_resumes_bit_for_bit_when_the_bit_kernel_stops():
    """An event buffer of 4 rows: the bit kernel stops for a flush on every second event (the
    fused loop returns, the bit's driver flushes, the loop resumes mid-step); stick-slip
    (stiff PI, 12 s) gives many events."""
    a, b = _pair(controller="stiff")
    for s in (a, b):
        st = s.bit.get_state()
        st[0].arrays["EV"] = np.zeros((4, st[0].arrays["EV"].shape[1]))
        s.bit.set_state(st)
    ra, rb = a.run(12.0, fused=True), b.run(12.0, fused=False)
    _assert_same_record(ra, rb)
    _assert_same_state(a, b)
    arrays = a.bit.get_state()[0].arrays  # flushed events: kept chunks + dropped ones
    assert sum(len(c) for c in arrays["ev_chunks"]) + arrays["scalars"][3] > 10


@numba_only
def test_fused_and_step_paths_mix_and_decimate():
    """step_once, fused runs with record_every and rollback interleave: the same as the step
    path throughout; a record every 7th step is every 7th sample of the full record."""
    a, b = _pair(controller="ztorque")
    for _ in range(3):
        a.step_once()
        b.step_once()
    ra = a.run(a.t + 1.4, record_every=7, fused=True)
    rb = b.run(b.t + 1.4, fused=False)
    np.testing.assert_array_equal(ra.t, rb.t[::7])
    for c in RECORD:
        np.testing.assert_array_equal(ra[c], rb[c][::7], err_msg=c)
    x = a.get_state()
    r1 = a.run(a.t + 0.5)
    a.set_state(x)
    r2 = a.run(a.t + 0.5)
    _assert_same_record(r1, r2)
    b.run(b.t + 0.5, fused=False)
    _assert_same_state(a, b)


@numba_only
@pytest.mark.parametrize("end_inertia,damping,sub", [(0.0, 0.05, 1), (40.0, 0.3, 4),
                                                     (0.0, 0.0, 2)])
def test_fused_ring_buffers_on_odd_strings(end_inertia, damping, sub):
    """Four sections, two of them one cell long, end inertia or not, damped or not, and
    several string steps per communication step (string_dt = h/sub)."""
    dt = H / sub
    c = 3178.35
    secs = (Section(61 * c * dt, 0.127, 0.1086, damping=damping, axial_damping=damping),
            Section(1.0 * c * dt, 0.1397, 0.0826, damping=damping),
            Section(17 * c * dt, 0.168, 0.0714, damping=damping, axial_damping=damping),
            Section(1.0 * c * dt, 0.2, 0.07, damping=damping))
    string = DrillString(secs, end_inertia=end_inertia)
    a, b = _pair(string, controller="softspeed", string_dt=dt)
    assert list(a.string.cells_per_section) == [61, 1, 17, 1]
    ra, rb = a.run(2.0, fused=True), b.run(2.0, fused=False)
    _assert_same_record(ra, rb)
    _assert_same_state(a, b)


def test_zero_length_string_and_partial_string_steps_run_in_the_one_loop():
    """The one coupling serves every string: a string of zero length (passthrough) and a
    string step that does not divide the communication step (2.5 CFL-1 steps and one of
    CFL 0.5 per step) give the same results in one call of the loop and step by step; the
    zero-length one is today's two-body system."""
    bit = field_like_params()
    tdp = TopDriveParams(controller="stiff", omega_sp=bit.Omega0)
    a, b = (DrillingSystem(DrillString(()), bit, tdp, perturbation=1.0) for _ in range(2))
    ra, rb = a.run(0.5), b.run(0.5, fused=False)
    _assert_same_record(ra, rb)
    _assert_same_state(a, b)
    np.testing.assert_array_equal(ra["omega_bit"][1:], _todays_system(bit, tdp, 500))
    a, b = _pair(string_dt=0.4 * H, perturbation=0.3)
    ra, rb = a.run(1.5), b.run(1.5, fused=False)  # the bit's waves reach the top
    _assert_same_record(ra, rb)
    _assert_same_state(a, b)
    assert np.ptp(ra["torque_top"]) > 1.0


def test_run_window_keeps_the_trailing_samples_of_one_run_in_bounded_memory():
    """string run / run_window: chunks on the decimation grid give the samples of one run bit
    for bit, and only the trailing window is kept (rows independent of t_end)."""
    from fmu_drill.numerics.drilling_system import DrillingSystem, run_window

    full = DrillingSystem.from_preset("well-3km", "stiff").run(3.0, record_every=3)
    part = run_window(DrillingSystem.from_preset("well-3km", "stiff"), 3.0, record_every=3,
                      keep=1.0, chunk=0.25)
    longer = run_window(DrillingSystem.from_preset("well-3km", "stiff"), 6.0, record_every=3,
                        keep=1.0, chunk=0.25)
    assert part.t[0] == pytest.approx(2.0, abs=3e-3) and part.t[-1] == pytest.approx(3.0)
    idx = np.searchsorted(full.t, part.t - 1e-12)
    for key in full.data:
        assert np.array_equal(full[key][idx], part[key]), key
    assert abs(longer.t.size - part.t.size) <= 1


def _spectral_peaks(x, h, count=3, lo=0.2, hi=12.0):
    """Frequencies [Hz] of the ``count`` highest peaks of the spectrum of x (Hann window,
    prominence at least 10 % of the highest), highest first."""
    from scipy.signal import find_peaks

    x = x - x.mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
    f = np.fft.rfftfreq(x.size, h)
    sel = (f > lo) & (f < hi)
    pk, _ = find_peaks(spec[sel], prominence=0.1 * spec[sel].max())
    top = pk[np.argsort(spec[sel][pk])[::-1][:count]]
    return f[sel][top]


def test_weight_on_bit_oscillates_with_the_axial_string():
    """well-3km, stiff PI, 60 rpm (no sticking), 60 s: with the axial string the force on the
    bit is no longer W0 but swings by tens of kN at the frequencies of the string + BHA on the
    rock: the closed-form modes of the axial string (hook load held: free top) with the lumped
    BHA mass M (4.6 t) and the cutting stiffness n a zeta eps (1.56e7 N/m) at the bottom are
    0.45, 1.34, 2.21, 2.98, 3.57, 4.29 Hz. The three highest spectral peaks of the force over
    the last 40 s measured 2.25, 2.95, 3.10 Hz (next 3.57): 1.7 %, 1.0 % and 4.1 % from the
    modes 2.21, 2.98 and 2.98 (at 100 rpm the dominant peak is 4.37 Hz, 1.9 % above 4.29),
    hence 5 %; the frequency resolution is 0.025 Hz. Without the axial string the bit keeps
    W0."""
    from fmu_drill.physics.string import continuum_frequencies

    s = DrillingSystem.from_preset("well-3km", controller="stiff", rpm=60.0)
    r = s.run(60.0)
    k = r.t.size // 3
    fb = r["force_bottom"][k:]
    b = s.bit_params
    kc = b.n * b.a * b.zeta * b.eps
    modes_hz = continuum_frequencies(s.string.string, 8, "free", b.M, "axial", kc)
    peaks = _spectral_peaks(fb, H)
    near = np.array([modes_hz[np.argmin(np.abs(modes_hz - f))] for f in peaks])
    print(f"force on the bit {fb.min():.0f}..{fb.max():.0f} N, peaks {np.round(peaks, 3)} Hz, "
          f"closed-form modes {np.round(modes_hz, 3)}")
    assert np.ptp(fb) > 1e4
    assert np.all(np.abs(peaks / near - 1) < 0.05), (peaks, near)
    assert near[0] == pytest.approx(2.212, abs=1e-3)  # the dominant one: the third mode
    off = DrillingSystem.from_preset("well-3km", controller="stiff", rpm=60.0, axial=False)
    ro = off.run(20.0)
    assert np.all(ro["force_bottom"] == b.W0) and np.all(np.isnan(ro["hook_load"]))
