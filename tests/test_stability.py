"""Linear stability of steady drilling (issue 17): the sections' transfer matrices against the
closed forms of MODEL.md section 10, the lumped special case against the paper's
characteristic equation, the roots (Newton) and the certified count (argument principle)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.numerics.linear_string import (
    bottom_impedance,
    controller_polynomials,
    top_vector,
)
from fmu_drill.numerics.stability import LinearDrilling, linear_from_preset
from fmu_drill.numerics.stability_roots import search_roots, unstable_count
from fmu_drill.physics.coupled import characteristic, characteristic_roots, load_preset
from fmu_drill.physics.string import (
    DrillString,
    Section,
    continuum_frequencies,
    controller_impedance,
    load_string_preset,
)
from fmu_drill.physics.topdrive import CONTROLLERS, TopDriveParams

PIPE = Section(2800.0, 0.127, 0.1086, damping=0.05, axial_damping=0.05)
COLLARS = Section(170.0, 0.17145, 0.07144, damping=0.05, axial_damping=0.05)
S_POINTS = np.array([0.3 + 2j, 1.0 + 50j, 40.0 + 3j, 0.01j, 5e-3 + 700j, 80.0 + 1200j])


def _uniform(line, M, kc, t_n, hook):
    return LinearDrilling(axial=(line,), torsion=(), M=M, I=1.0, C=1.0, end_inertia=0.0,
                          k_c=kc, k_t=0.0, rho=0.0, t_n=t_n, hook=hook, family="axial")


@pytest.mark.parametrize("hook", ["velocity", "load"])
def test_uniform_section_closed_form(hook):
    """One section: the impedance at the bottom is Z sqrt(1 + k/s) coth(gamma L) (top held)
    or tanh (hook load held), and the roots of the entire function are the roots of MODEL.md
    10's Delta(s) = M s^2 + Z s sqrt(1 + k/s) coth(gamma L) + zeta eps a n (1 - exp(-s t_N))."""
    ln = PIPE.wave("axial")
    q = np.sqrt(S_POINTS * (S_POINTS + ln.damping))
    x = q * ln.travel_time
    th = np.tanh(x)
    ref = ln.Z * q / S_POINTS * (1 / th if hook == "velocity" else th)
    np.testing.assert_allclose(bottom_impedance(S_POINTS, (ln,), hook), ref, rtol=1e-12)
    M, kc, t_n = 4600.0, 1.5552e7, 0.25
    lin = _uniform(ln, M, kc, t_n, hook)
    rs = lin.roots(10.0)
    assert rs.certified, rs.reason
    assert rs.roots.size > 10
    for s in rs.roots[:12]:
        q = s * np.sqrt(1 + ln.damping / s)  # gamma = q/c (q coth(q tau) is even in q)
        g = ln.Z * q
        xs = ln.travel_time * q
        coth = 1 / np.tanh(xs) if hook == "velocity" else np.tanh(xs)
        terms = [M * s * s, g * coth, kc * (1 - np.exp(-s * t_n))]
        # relative to the largest term: the closed form vanishes at the entire form's roots
        assert abs(sum(terms)) < 1e-9 * max(abs(t) for t in terms)


def test_multi_section_undamped_equals_continuum_frequencies():
    """Two undamped sections, no cutting: the roots are i w_k of the end-mass string
    (physics.string.continuum_frequencies, both families), and the count cannot be
    certified (the roots lie on the contour)."""
    sec = (replace(PIPE, damping=0.0, axial_damping=0.0),
           replace(COLLARS, damping=0.0, axial_damping=0.0))
    st = DrillString(sec)
    M = 4600.0
    lin = LinearDrilling(axial=st.lines("axial"), torsion=st.lines("torsional"), M=M, I=21.4,
                         C=1e13, end_inertia=0.0, k_c=0.0, k_t=0.0, rho=0.0, t_n=0.25,
                         hook="velocity", top="velocity", family="axial")
    ref = continuum_frequencies(st, 6, "clamped", end_inertia=M, kind="axial")
    roots, steps = search_roots(lin, -0.5, 1.0, 2 * math.pi * ref[-1] * 1.01, 0.05)
    f = np.sort(roots.imag[roots.imag > 1e-6]) / (2 * math.pi)
    np.testing.assert_allclose(f[:6], ref, rtol=1e-10)
    np.testing.assert_allclose(roots.real, 0.0, atol=1e-9)
    assert np.all(steps < 1e-10)
    rs = lin.roots(ref[2])
    assert not rs.certified and "contour" in rs.reason
    # torsion: the bit's inertia rigidly on the string (C huge), top speed held
    lt = replace(lin, family="torsional", k_t=0.0)
    ref_t = continuum_frequencies(st, 5, "clamped", end_inertia=21.4, kind="torsional")
    roots, _ = search_roots(lt, -0.5, 1.0, 2 * math.pi * ref_t[-1] * 1.01, 0.05)
    f = np.sort(roots.imag[roots.imag > 1e-6]) / (2 * math.pi)
    np.testing.assert_allclose(f[:5], ref_t, rtol=1e-9)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_controller_impedance_is_the_top_drive_law(controller):
    p = TopDriveParams(controller=controller, J=2000.0, Z=296.5, f_t=0.194, k_zt=0.5)
    u, g = top_vector(S_POINTS, p)
    np.testing.assert_allclose(-g / u, controller_impedance(p, S_POINTS), rtol=1e-12)
    num, den = controller_polynomials(p)
    assert np.all(np.isfinite(np.polyval(num, 0.0))) and np.polyval(den, 0.0) != 0


def _lumped(p) -> LinearDrilling:
    return LinearDrilling(axial=(), torsion=(), M=p.M, I=p.I, C=p.C, end_inertia=0.0,
                          k_c=p.n * p.a * p.zeta * p.eps, k_t=p.n * p.a ** 2 * p.eps / 2,
                          rho=p.V0 / p.Omega0, t_n=p.t_n0, top="velocity", hook="load")


@pytest.mark.parametrize("preset", ["field", "anti-resonance", "stick-slip"])
def test_lumped_model_is_the_papers_characteristic_equation(preset):
    """No string, the top speed prescribed, the weight held: the roots are those of
    physics.coupled.characteristic (paper (8)-(11)) times 1/t*, to 1e-9."""
    p = load_preset(preset)
    if not hasattr(p, "t_star"):
        p = p.to_si(load_preset("field"))
    d = p.to_dimensionless()
    ts = p.t_star
    im_max = 3.0 * math.sqrt(d.n * d.psi) + 3.0
    rs = _lumped(p).roots(0.999 * im_max / ts / (2 * math.pi), re_min=-3.0 / ts)
    ref = characteristic_roots(d)
    ref = ref[ref.imag < 0.999 * im_max]
    assert rs.certified, rs.reason
    assert rs.roots.size == ref.size
    np.testing.assert_allclose(rs.roots * ts, ref, rtol=1e-9, atol=1e-9)
    scale = np.abs(rs.roots * ts) ** 4
    assert np.all(np.abs(characteristic(rs.roots * ts, d)) < 1e-9 * scale)
    assert rs.unstable_count == 2 * int(np.sum(ref.real > 0))


def test_preset_roots_polished_and_count_certified():
    lin = linear_from_preset("well-3km", "softspeed")
    rs = lin.roots(20.0)
    assert rs.certified, rs.reason
    assert np.all(rs.steps < 1e-10)
    assert rs.unstable_count == rs.found_unstable > 0
    assert np.all(np.diff(rs.roots.real) <= 0)  # rightmost first
    # the bound: no root right of sigma_max (a contour three times as wide counts the same,
    # and the search there finds none)
    sigma, why = lin.sigma_bound()
    assert why is None
    n3, why3, _ = unstable_count(lin, 3 * rs.sigma_max, rs.omega_max)
    assert why3 is None and n3 == rs.unstable_count
    far, _ = search_roots(lin, rs.sigma_max, 3 * rs.sigma_max, rs.omega_max, 0.5)
    assert far.size == 0
    # the rotation prescribed (axial loop alone) is nearly the coupled loop at this speed
    ra = linear_from_preset("well-3km", family="axial").roots(20.0)
    assert abs(ra.roots[0] - rs.roots[0]) < 0.05 * abs(rs.roots[0])


def test_hook_velocity_and_controllers():
    for ctrl in CONTROLLERS:
        rs = linear_from_preset("well-3km", ctrl, family="torsional").roots(10.0)
        assert rs.certified, rs.reason
    # ZTorque absorbs: no unstable torsional root at 60 rpm; the stiff PI has one
    assert linear_from_preset("well-3km", "ztorque", family="torsional").roots(
        10.0).unstable_count == 0
    assert linear_from_preset("well-3km", "stiff", family="torsional").roots(
        10.0).unstable_count > 0
    rv = linear_from_preset("well-3km", hook="velocity", family="axial").roots(10.0)
    assert rv.certified, rv.reason


@pytest.mark.parametrize("kw, name", [
    ({"wob": 15e3}, "wob"),  # below the contact force n a l sigma = 31.1 kN
    ({"rpm": 0.5}, "rpm"),
    ({"family": "lateral"}, "family"),
    ({"rotation": "prescribed", "family": "torsional"}, "rotation"),
    ({"rotation": "dynamic", "family": "axial"}, "rotation"),
    ({"hook": "free"}, "hook"),
    ({"controller": "pid"}, "controller"),
])
def test_no_steady_state_or_bad_option_is_refused(kw, name):
    with pytest.raises(ParameterError) as e:
        linear_from_preset("well-3km", **kw)
    assert e.value.name == name


def test_bad_frequency_limit():
    lin = linear_from_preset("well-2km")
    for f in (0.0, -1.0, math.inf, 5e3):
        with pytest.raises(ParameterError) as e:
            lin.roots(f)
        assert e.value.name == "fmax"


def test_wall_friction_linearized():
    """The J well: the sliding wall contact adds an axial drag mu n/|u| per length where the
    well is inclined (none in its vertical part), nearly nothing in torsion without a
    Stribeck slope; with one (v_s = 0.5 m/s) the torsional damping turns negative and the
    bound is not proven, so the count is not certified."""
    lin = linear_from_preset("well-j-2500")
    assert lin.steady["wall"]["cross_ratio"] < 0.01
    ks = np.array([ln.damping for ln in lin.axial])
    assert ks[0] == pytest.approx(0.05) and ks.max() > 5.0
    assert lin.axial[0].length >= 1450.0  # the vertical part in one piece (to 1475 m)
    kt = np.array([ln.damping for ln in lin.torsion])
    assert np.all(np.abs(kt - 0.05) < 1e-3)
    assert lin.end_damping_axial > 1e3
    rs = lin.roots(20.0)
    assert rs.certified, rs.reason
    p = load_string_preset("well-j-2500")
    st = replace(p, well=replace(p.well, stribeck_speed=0.5))
    lin_s = linear_from_preset(st)
    assert min(ln.damping for ln in lin_s.torsion) < 0
    rs = lin_s.roots(5.0)
    assert not rs.certified and "Stribeck" in rs.reason


def test_loops_and_margins():
    """1 + G_a + G_t vanishes at the coupled roots; the loops' gain margins are below 1 where
    the loop alone has unstable roots (the axial loop; the stiff PI's torsional loop) and
    above where it has none (ZTorque's torsional loop), and Im G = 0 at the phase
    crossover."""
    from fmu_drill.numerics.stability_loops import loop_gain, loop_gains

    for ctrl, stable in (("stiff", False), ("ztorque", True)):
        lin = linear_from_preset("well-3km", ctrl)
        rs = lin.roots(20.0)
        assert np.all(np.abs(1 + loop_gain(lin, rs.roots[:8], "coupled")) < 1e-10)
        loops = loop_gains(lin, 20.0)
        assert loops["axial"]["margins"]["gain_margin"] < 1.0
        tors = loops["torsional"]["margins"]
        n_t = linear_from_preset("well-3km", ctrl, family="torsional").roots(20.0)
        assert (n_t.unstable_count == 0) == stable
        assert (tors["gain_margin"] > 1.0) == stable
        w = 2 * math.pi * tors["gain_margin_freq_hz"]
        g = loop_gain(lin, np.array([1j * w]), "torsional")[0]
        assert abs(g.imag) < 1e-9 * abs(g) and g.real == pytest.approx(
            -1 / tors["gain_margin"], rel=1e-9)


def test_a_preset_of_one_uniform_section(tmp_path):
    """A preset with a single uniform section and no well: the axial loop's roots satisfy
    MODEL.md 10's closed form with the preset's bit (velocity-held top: coth)."""
    from pathlib import Path

    text = (Path(__file__).parents[1] / "models/presets/strings/well-3km.toml").read_text()
    a = text.index("[[section]]")
    b = text.index("[[section]]", a + 5)
    c = text.index("[string]")
    path = tmp_path / "uniform.toml"
    path.write_text(text[:b] + text[c:])
    lin = linear_from_preset(str(path), family="axial", hook="velocity")
    assert len(lin.axial) == 1
    rs = lin.roots(10.0)
    assert rs.certified, rs.reason
    ln = lin.axial[0]
    for s in rs.roots[:6]:
        q = s * np.sqrt(1 + ln.damping / s)
        terms = [lin.M * s * s, ln.Z * q / np.tanh(q * ln.travel_time),
                 lin.k_c * (1 - np.exp(-s * lin.t_n))]
        assert abs(sum(terms)) < 1e-9 * max(abs(t) for t in terms)
