"""The distributed string: closed forms, the CFL-1 stepper's modes, travel time, reflection,
energy, state (MODEL.md section 8; docs/string.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from plain_python import plain_and_compiled

from fmu_drill.errors import ParameterError
from fmu_drill.jit import ENABLED as NUMBA
from fmu_drill.numerics.string_kernel import StringModel, modes
from fmu_drill.physics.string import (
    DrillString,
    Section,
    continuum_frequencies,
    controller_impedance,
    load_string_preset,
    reflection_coefficient,
    top_reflection,
    two_section_frequencies,
    uniform_frequencies,
    uniform_string,
)
from fmu_drill.physics.topdrive import TopDriveParams

PIPE = Section(2000.0, 0.127, 0.1086)
COLLARS = Section(500.0, 0.17145, 0.07144)


def test_5in_pipe_impedance_and_wave_speed():
    assert PIPE.Z == pytest.approx(296.5, abs=0.05)
    assert PIPE.c == pytest.approx(3178.35, abs=0.01)


def test_closed_forms_agree_with_the_transfer_matrix():
    s = uniform_string(1000.0, end_inertia=50.0)
    sec = s.sections[0]
    for top in ("clamped", "free"):
        np.testing.assert_allclose(uniform_frequencies(sec.c, 1000.0, sec.inertia, 50.0, 4, top),
                                   continuum_frequencies(s, 4, top), rtol=1e-13)  # 4e-16
    np.testing.assert_allclose(two_section_frequencies(PIPE, COLLARS, 4),
                               continuum_frequencies(DrillString((PIPE, COLLARS)), 4),
                               rtol=1e-13)
    # f_k = (2k - 1) c/(4 L)
    np.testing.assert_allclose(uniform_frequencies(sec.c, 1000.0, sec.inertia, 0.0, 3),
                               [(2 * k - 1) * sec.c / 4000.0 for k in (1, 2, 3)], rtol=1e-14)


def test_uniform_modes_exact_without_end_inertia():
    s = uniform_string(1000.0)
    ref = continuum_frequencies(s, 5)
    for cells in (10, 40, 100):
        # exact but for the eigensolver's round-off: measured 2e-14 at 100 cells
        np.testing.assert_allclose(modes(StringModel(s, cells=cells), 5), ref, rtol=5e-14)


@pytest.mark.parametrize("top", ["clamped", "free"])
def test_uniform_modes_with_end_inertia_converge_at_second_order(top):
    s = uniform_string(1000.0, end_inertia=50.0)
    ref = continuum_frequencies(s, 3, top)
    kind = "velocity" if top == "clamped" else "torque"
    err = [np.abs(modes(StringModel(s, cells=n, top=kind), 3) / ref - 1).max()
           for n in (16, 32, 64, 128)]
    order = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all((order > 1.9) & (order < 2.1)), order  # measured 2.00
    assert err[-1] < 1e-5  # max over three modes at 128 cells: 8.4e-6 clamped, 8.8e-6 free


def test_two_sections_exact_when_the_cells_fit_the_sections():
    s = DrillString((PIPE, COLLARS))  # same c, lengths 4:1: 500 cells fit both exactly
    m = StringModel(s, cells=500)
    np.testing.assert_allclose(m.represented_lengths, [2000.0, 500.0], rtol=1e-12)
    np.testing.assert_allclose(modes(m, 4), two_section_frequencies(PIPE, COLLARS, 4),
                               rtol=1e-13)  # measured 2.3e-15


def test_two_sections_rounded_to_cells_are_exact_for_the_represented_lengths():
    s = DrillString((PIPE, Section(170.0, 0.17145, 0.07144)))
    m = StringModel(s, cells=400)
    rep = m.represented_lengths
    assert np.all(np.abs(rep - [2000.0, 170.0]) <= 0.5 * PIPE.c * m.dt + 1e-9)
    rounded = DrillString(tuple(Section(L, x.od, x.id) for L, x in
                                zip(rep, s.sections, strict=True)))
    np.testing.assert_allclose(modes(m, 3), continuum_frequencies(rounded, 3), rtol=1e-13)


def _first_arrival(m: StringModel, steps: int = 400) -> tuple[float, float]:
    """(time, bottom velocity) when a unit velocity step at the top first moves the bottom."""
    m.set_inputs(omega_top=1.0, torque_bottom=0.0)
    t, wb = [], []
    for k in range(1, steps):
        m.advance(k * m.dt)
        t.append(m.t)
        wb.append(m.omega_bottom())
    i = int(np.argmax(np.abs(np.array(wb)) > 1e-12))
    return t[i], wb[i]


def test_travel_time_is_L_over_c():
    s = uniform_string(3000.0)
    first, wb = _first_arrival(StringModel(s, cells=300))  # a velocity step at the top
    assert first == pytest.approx(s.travel_time, rel=1e-12)
    assert wb == pytest.approx(2.0)  # free end


def test_reflection_at_a_section_change():
    s = DrillString((PIPE, COLLARS))
    m = StringModel(s, cells=500)  # 400 + 100 cells, dt = travel time / 500
    m.set_inputs(omega_top=1.0, torque_bottom=0.0)
    m.advance(20 * m.dt)  # a 20-cell pulse
    m.set_inputs(omega_top=0.0)
    m.advance(450 * m.dt)  # past the junction (cell 400), before the bottom echo returns
    pr = m.profile()
    tq = pr["torque"]
    incident = PIPE.Z * 1.0
    up = tq[:400][np.abs(tq[:400]) > 1e-9]
    down = tq[400:][np.abs(tq[400:]) > 1e-9]
    assert up.size == 20 and down.size == 20
    np.testing.assert_allclose(up, incident * reflection_coefficient(PIPE.Z, COLLARS.Z),
                               rtol=1e-12)
    np.testing.assert_allclose(down, incident * 2 * COLLARS.Z / (PIPE.Z + COLLARS.Z),
                               rtol=1e-12)


def _pulse_energy(jb, steps=4000, dt=5e-3):
    m = StringModel(DrillString((PIPE, COLLARS), jb), dt=dt)  # 126 + 31 cells
    m.a[:40] = 1.0
    e0 = m.energy()
    e = np.empty(steps)
    for k in range(steps):  # 20 s, 25 round trips
        m.advance((k + 1) * dt)
        e[k] = m.energy()
    return m, e / e0 - 1


def test_energy_is_kept_without_damping():
    """docs/string.md: without an end inertia the energy is kept to 1e-15 over 20 000 steps
    (measured 8.9e-16, four units in the last place of 1: the round-off of the cell sum, no
    drift); with J_B = 30 the one-step map has |z| = 1 to 5e-14 (measured 1.5e-14)."""
    _, rel = _pulse_energy(0.0, steps=20_000)  # 100 s, 125 round trips
    assert np.abs(rel).max() < 1e-15
    m, rel = _pulse_energy(30.0)
    # the trapezoidal end mass is lossless (|z| = 1) ...
    z = np.abs(np.linalg.eigvals(m.linear_map().toarray()))
    assert z.max() < 1 + 5e-14 and z.min() > 1 - 5e-14
    # ... the cell-sum energy swings while the wave is at the mass (by O(dt): 1.7 % at
    # dt = 5 ms, 0.6 % at 1 ms), without a trend over 25 round trips (measured 1e-5)
    assert np.abs(rel).max() < 0.02
    assert abs(rel[:1000].mean() - rel[-1000:].mean()) < 1e-4


def test_damping_decays_a_rigid_rotation_exactly():
    s = DrillString((PIPE.__class__(2000.0, 0.127, 0.1086, damping=0.5),), 0.0)
    m = StringModel(s, dt=1e-3, top="torque")  # both ends free
    m.a[:] = m.b[:] = 1.0  # omega = 1 rad/s, no torque
    m.set_inputs(torque_top=0.0, torque_bottom=0.0)
    m.advance(2.0)
    np.testing.assert_allclose(m.profile()["omega"], math.exp(-1.0), rtol=1e-12)


def test_state_round_trip_bit_for_bit():
    m = StringModel(DrillString((PIPE, COLLARS), 10.0), dt=1e-3)
    m.set_steady(6.0, 3000.0)
    m.set_inputs(omega_top=6.5, torque_bottom=2500.0)
    m.advance(0.5)
    x = m.get_state()
    b = m.to_bytes()
    m.advance(1.2345)
    y = m.output_values()
    m.set_state(x)
    m.advance(1.2345)
    assert m.output_values() == y
    m.from_bytes(b)
    m.advance(1.2345)
    assert m.output_values() == y
    with pytest.raises(ParameterError, match="state"):
        m.set_state(x[:-1])


def test_partial_steps_stay_stable_and_lossless_or_dissipative():
    m = StringModel(DrillString((PIPE, COLLARS)), dt=1e-3)
    m.a[:100] = 1.0
    e0 = m.energy()
    for k in range(4000):
        m.advance((k + 1) * 0.7e-3)  # CFL 0.7 steps mixed with full ones
    assert m.energy() <= e0 * (1 + 1e-12)
    assert m.t == pytest.approx(2.8)


def test_zero_length_string_passes_through():
    m = StringModel(DrillString(()), dt=1e-3)
    m.set_inputs(omega_top=5.0, torque_bottom=1234.0)
    m.advance(0.1)
    o = m.outputs()
    assert o["omega_bottom"] == 5.0 and o["torque_top"] == 1234.0
    assert o["phi_bottom"] == pytest.approx(0.5)


def test_plain_python_path_equals_the_compiled_path():
    """The stepper run as plain Python (FMU_DRILL_NO_NUMBA=1, inside an FMU without the
    compiled extension) and numba-compiled: bit for bit on well-3km, partial steps included
    (advances of 1.3 dt)."""
    code = ("from fmu_drill.numerics.string_kernel import StringModel\n"
            "from fmu_drill.physics.string import load_string_preset\n"
            "m = StringModel(load_string_preset('well-3km').string, dt=1e-3)\n"
            "m.set_steady(6.0, 3000.0); m.set_inputs(omega_top=6.5)\n"
            "[m.advance(k * 1.3e-3) for k in range(1, 300)]\n"
            "print(repr(m.output_values() + (float(m.get_state().sum()),)))\n")
    out = plain_and_compiled(code)
    assert len(out[0]) == 1 and out[0] == out[1]


@pytest.mark.skipif(not NUMBA, reason="the hook is compiled into the stepper")
def test_per_cell_source_hook_gets_every_cell_once_a_step_in_logical_order():
    """string_stepper.with_source: a hook that applies the damping of a damped string, with
    its factor per cell as a per-cell parameter, to the same string without damping gives
    the damped string's state bit for bit (the hook sees cell j's a and b after the
    transport, in the ring layout's runs); every cell is visited once a step (a per-cell
    counter in the per-cell state). The package's own hook (a no-op) switched on changes
    nothing."""
    import numba

    from fmu_drill.numerics import string_stepper as W

    @numba.njit(inline="always")
    def damping_as_source(x, y, j, CP, CS):
        w = (x + y) * CP[0, j]
        CS[0, j] += 1.0
        return x + w, y + w

    ns = W.with_source(damping_as_source)
    secs = (Section(300.0, 0.127, 0.1086, damping=0.3), Section(3.178, 0.15, 0.07, damping=0.3),
            Section(120.0, 0.168, 0.0714, damping=0.3))
    damped = StringModel(DrillString(secs, 25.0), dt=1e-3)
    assert list(damped.cells_per_section) == [94, 1, 38]
    plain = DrillString(tuple(replace(s, damping=0.0) for s in secs), 25.0)
    hooked = StringModel(plain, dt=1e-3, cell_terms=(1, 1))
    hooked.use_kernel((ns.advance_to, W.outputs, W.to_logical))
    hooked.set_source(True)
    hooked.cell_params[0] = 0.5 * (np.exp(-damped.k * 1.0 * damped.dt) - 1.0)
    noop = StringModel(DrillString(secs, 25.0), dt=1e-3)
    noop.set_source(True)
    for m in (damped, noop):
        m.set_steady(6.0, 3000.0)  # (with the damping's drag in the torque profile)
    hooked.set_state(np.concatenate([damped.get_state(), np.zeros(hooked.n)]))
    rng = np.random.default_rng(5)
    for k in range(1, 301):
        w, tb = rng.normal(6.0, 0.3), rng.normal(3000.0, 300.0)
        for m in (damped, hooked, noop):
            m.set_inputs(omega_top=w, torque_bottom=tb)
            m.advance(k * 1e-3)
    np.testing.assert_array_equal(hooked.get_state()[:-hooked.n], damped.get_state())
    np.testing.assert_array_equal(hooked.cell_state[0], 300.0)
    np.testing.assert_array_equal(noop.get_state(), damped.get_state())
    assert np.ptp(damped.profile()["omega"]) > 0.1


def test_controller_reflection_analytic():
    """docs/string.md, "Top-drive boundary impedance" (Z = 296.5, J = 2000): the impedances
    written out here from the controller laws (stiff PI Kp = 50 Z, Ki = 5 J; SoftSpeed
    Kp = k Z, Ki = (2 pi f_t)^2 J; ZTorque on the stiff PI), not through TopDriveParams.gains,
    and the values the docs state: stiff PI |R| = 0.965 at 0.2 Hz, SoftSpeed (k = 2,
    f_t = 0.2 Hz) R(f_t) = 1/3 exactly, ZTorque (k_zt = 1, f_hp = 0.01 Hz) |R| = 0.099,
    0.041, 0.057, 0.20, 0.40 at 0.05, 0.1, 0.2, 0.5, 1 Hz."""
    z, j = PIPE.Z, 2000.0
    f = np.array([0.05, 0.1, 0.2, 0.5, 1.0])
    s = 2j * math.pi * f
    law = {"stiff": 50 * z + 5 * j / s + j * s,
           "softspeed": 2 * z + (2 * math.pi * 0.2) ** 2 * j / s + j * s,
           "ztorque": (50 * z + 5 * j / s + j * s)
           / (1 + (50 * z + 5 * j / s) * (s / (s + 2 * math.pi * 0.01)) / z)}
    params = {"stiff": TopDriveParams(controller="stiff", J=j, Z=z),
              "softspeed": TopDriveParams(controller="softspeed", J=j, Z=z, k_soft=2.0,
                                          f_t=0.2),
              "ztorque": TopDriveParams(controller="ztorque", J=j, Z=z, k_zt=1.0, f_hp=0.01)}
    for name, zc in law.items():
        np.testing.assert_allclose(controller_impedance(params[name], s), zc, rtol=1e-13)
        np.testing.assert_allclose(top_reflection(params[name], f), (zc - z) / (zc + z),
                                   rtol=1e-13)
    r = {name: np.abs(top_reflection(p, f)) for name, p in params.items()}
    assert r["stiff"][2] == pytest.approx(0.965, abs=5e-4)
    assert complex(top_reflection(params["softspeed"], 0.2)) == pytest.approx(1 / 3, abs=1e-14)
    np.testing.assert_allclose(r["ztorque"], [0.099, 0.041, 0.057, 0.20, 0.40], atol=5e-3)
    np.testing.assert_allclose(r["ztorque"][:3], [0.099, 0.041, 0.057], atol=5e-4)


def test_presets_load_and_bad_values_name_the_parameter(tmp_path, monkeypatch):
    for name, length in (("well-2km", 2000.0), ("well-3km", 3000.0), ("well-5km", 5000.0)):
        p = load_string_preset(name)
        assert p.length == pytest.approx(length)
        assert p.string.sections[0].Z == pytest.approx(296.5, abs=0.05)
    src = load_string_preset.__globals__["strings_dir"]() / "well-3km.toml"
    d = tmp_path / "presets" / "strings"
    d.mkdir(parents=True)
    (d / "bad.toml").write_text(src.read_text().replace("id = 0.07144", "id = 0.5", 1))
    monkeypatch.setenv("FMU_DRILL_MODELS", str(tmp_path))
    with pytest.raises(ParameterError, match=r"^id = 0.5 .*\(< od\)"):
        load_string_preset("bad")
    with pytest.raises(ParameterError, match="preset"):
        load_string_preset("nope")


# -- the axial wave family (the same stepper with E, A, c_a, Z_a, k_a) -------------------------
def test_5in_pipe_axial_wave_speed_and_impedance():
    # c_a = sqrt(210e9/7850) = 5172.19 m/s (MODEL.md: "about 5050"); A = 3.405e-3 m^2,
    # Z_a = A sqrt(E rho) = 1.3824e5 N s/m; collars 6.75 in: 7.746e5 N s/m
    assert PIPE.c_axial == pytest.approx(5172.19, abs=0.01)
    assert PIPE.area == pytest.approx(3.4046e-3, rel=1e-4)
    assert PIPE.Z_axial == pytest.approx(1.3824e5, rel=1e-4)
    assert PIPE.wave("axial").inertia == pytest.approx(PIPE.mass, rel=1e-12)
    assert COLLARS.Z_axial == pytest.approx(7.746e5, rel=1e-3)


AX_M = 5000.0  # kg at the bottom of 1000 m of 5 in pipe (rho A L = 26 726 kg)


def test_axial_closed_forms_agree_with_the_transfer_matrix():
    s = uniform_string(1000.0, end_inertia=AX_M)
    ln = s.lines("axial")[0]
    for top in ("clamped", "free"):  # beta tan beta = rho A L/M_B (clamped top)
        np.testing.assert_allclose(
            uniform_frequencies(ln.c, 1000.0, ln.inertia, AX_M, 4, top),
            continuum_frequencies(s, 4, top, kind="axial"), rtol=1e-13)
    np.testing.assert_allclose(two_section_frequencies(PIPE, COLLARS, 4, kind="axial"),
                               continuum_frequencies(DrillString((PIPE, COLLARS)), 4,
                                                     kind="axial"), rtol=1e-13)


def test_axial_modes_exact_without_end_mass():
    """f_k = (2k - 1) c_a/(4 L) for any cell count (CFL 1): clamped top and free bottom, and
    the hook-load-held top (free) over a bottom held by an imposed velocity (clamped)."""
    s = uniform_string(1000.0)
    ref = [(2 * k - 1) * PIPE.c_axial / 4000.0 for k in range(1, 6)]
    for cells in (10, 40, 100):
        dt = 1000.0 / PIPE.c_axial / cells
        np.testing.assert_allclose(modes(StringModel(s, dt=dt, kind="axial"), 5), ref,
                                   rtol=5e-14)  # measured 2e-14 at 100 cells
        m = StringModel(s, dt=dt, kind="axial", top="force", bottom="velocity")
        np.testing.assert_allclose(modes(m, 5), ref, rtol=5e-14)


@pytest.mark.parametrize("top", ["clamped", "free"])
def test_axial_modes_with_end_mass_converge_at_second_order(top):
    s = uniform_string(1000.0, end_inertia=AX_M)
    ln = s.lines("axial")[0]
    ref = uniform_frequencies(ln.c, 1000.0, ln.inertia, AX_M, 3, top)
    kind = "velocity" if top == "clamped" else "force"
    ns = (16, 32, 64, 128)
    err = [np.abs(modes(StringModel(s, dt=ln.travel_time / n, kind="axial", top=kind), 3)
                  / ref - 1).max() for n in ns]
    order = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    print(f"axial, end mass, top {top}: errors {err}, orders {order}")
    assert np.all((order > 1.9) & (order < 2.1)), order  # measured 2.00 (as torsion)
    assert err[-1] < 2e-5  # 1.60e-5 clamped, 1.84e-5 free (docs/string.md)


def test_axial_two_sections_exact_when_the_cells_fit():
    """Pipe + collars (lengths 4:1, the same c_a: 500 cells fit): clamped top, free bottom
    against the transfer matrix; hook load held over an imposed bottom velocity against the
    same string upside down (free top over a clamped bottom is the mirrored problem)."""
    s = DrillString((PIPE, COLLARS))
    dt = s.travel_time_of("axial") / 500
    m = StringModel(s, dt=dt, kind="axial")
    assert list(m.cells_per_section) == [400, 100]
    np.testing.assert_allclose(modes(m, 4), continuum_frequencies(s, 4, kind="axial"),
                               rtol=1e-13)  # measured 2.9e-15
    hook = StringModel(s, dt=dt, kind="axial", top="force", bottom="velocity")
    mirrored = DrillString((COLLARS, PIPE))
    np.testing.assert_allclose(modes(hook, 4), continuum_frequencies(mirrored, 4, kind="axial"),
                               rtol=1e-13)


def test_axial_travel_time_is_L_over_c_axial():
    s = uniform_string(3000.0)
    m = StringModel(s, dt=3000.0 / PIPE.c_axial / 300, kind="axial")
    first, vb = _first_arrival(m)  # a velocity step at the hook
    assert first == pytest.approx(3000.0 / PIPE.c_axial, rel=1e-12)  # 0.580 s
    assert s.travel_time_of("axial") == pytest.approx(3000.0 / 5172.19, rel=1e-6)
    assert vb == pytest.approx(2.0)  # a free end doubles the velocity


def test_axial_reflection_at_a_section_change():
    """A force pulse down the pipe meets the collars: reflected (Z2 - Z1)/(Z2 + Z1) = 0.697
    and transmitted 2 Z2/(Z1 + Z2) = 1.697 of the axial impedances (1.38e5 -> 7.75e5 N s/m)."""
    s = DrillString((PIPE, COLLARS))
    m = StringModel(s, dt=s.travel_time_of("axial") / 500, kind="axial", bottom="velocity")
    m.set_inputs(omega_top=0.01, omega_bottom=0.0)  # the hook lowered at 1 cm/s
    m.advance(20 * m.dt)  # a 20-cell pulse
    m.set_inputs(omega_top=0.0)
    m.advance(450 * m.dt)
    f = m.profile()["torque"]  # the family's force [N]
    up = f[:400][np.abs(f[:400]) > 1e-9]
    down = f[400:][np.abs(f[400:]) > 1e-9]
    assert up.size == 20 and down.size == 20
    z1, z2 = PIPE.Z_axial, COLLARS.Z_axial
    incident = z1 * 0.01
    np.testing.assert_allclose(up, incident * reflection_coefficient(z1, z2), rtol=1e-12)
    np.testing.assert_allclose(down, incident * 2 * z2 / (z1 + z2), rtol=1e-12)
    assert reflection_coefficient(z1, z2) == pytest.approx(0.697, abs=1e-3)


def test_axial_energy_is_kept_without_damping():
    """Hook load held (free top) over the bit held still (imposed bottom velocity 0): a pulse
    bounces for 20 s; the wave energy sum Z dt (a^2 + b^2)/4 is kept to round-off."""
    s = DrillString((PIPE, COLLARS))
    m = StringModel(s, dt=5e-3, kind="axial", top="force", bottom="velocity")
    m.set_inputs(torque_top=0.0, omega_bottom=0.0)
    m.a[:30] = 0.01
    e0 = m.energy()
    rel = []
    for k in range(4000):
        m.advance((k + 1) * m.dt)
        rel.append(m.energy() / e0 - 1)
    assert np.abs(rel).max() < 2e-15  # measured 1.8e-15 (8 units in the last place)
    z = np.abs(np.linalg.eigvals(m.linear_map().toarray()))
    assert z.max() < 1 + 5e-14  # measured 1.2e-14


def test_axial_damping_decays_a_rigid_motion_exactly():
    s = DrillString((Section(2000.0, 0.127, 0.1086, axial_damping=0.5),))
    m = StringModel(s, dt=1e-3, kind="axial", top="force")  # both ends free
    m.a[:] = m.b[:] = 1.0
    m.set_inputs(torque_top=0.0, torque_bottom=0.0)
    m.advance(2.0)
    np.testing.assert_allclose(m.profile()["omega"], math.exp(-1.0), rtol=1e-12)


def test_drill_string_model_state_and_hook_load():
    """Both families in one state (bit for bit through bytes); the hook load is the buoyed
    weight minus the held top force (the weight on bit in steady drilling, plus the drag)."""
    from fmu_drill.numerics.string_kernel import DrillStringModel
    from fmu_drill.physics.string import GRAVITY

    s = DrillString((PIPE, COLLARS), mud_density=1200.0)
    m = DrillStringModel(s, dt=1e-3)
    m.set_steady(6.0, 3000.0, 0.005, 45e3)
    out = m.outputs()
    w = (7850.0 - 1200.0) * GRAVITY * (PIPE.area * 2000.0 + COLLARS.area * 500.0)
    assert out["force_bottom"] == pytest.approx(45e3, rel=1e-14)  # Z (a - v): round-off
    assert out["hook_load"] == pytest.approx(w - 45e3, rel=1e-12)
    m.set_inputs(omega_top=6.5, torque_bottom=2500.0, velocity_bottom=0.01)
    m.advance(0.3)
    x = m.to_bytes()
    m.advance(0.8)
    a = m.get_state()
    m.from_bytes(x)
    m.advance(0.8)
    assert np.array_equal(a, m.get_state())
    assert m.state_size == 2 * sum(m.cells) + 16
    assert out["velocity_top"] == pytest.approx(0.005, rel=1e-12)
