"""Soft-string torque and drag (fmu_drill/physics/torque_drag.py) against closed forms, an
independent integration (scipy's solve_ivp on the same trajectory), and its convergence."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmu_drill.errors import ParameterError
from fmu_drill.physics import torque_drag as td
from fmu_drill.physics.string import GRAVITY, DrillString, Section, StringPreset, load_string_preset
from fmu_drill.physics.well import Trajectory, Well

DEG = math.pi / 180
PIPE = Section(2000.0, 0.127, 0.1086, name="pipe")
MUD = 1200.0
W_PIPE = (7850.0 - MUD) * PIPE.area * GRAVITY  # N/m


def _uniform(trajectory, mu_s=0.3, mu_d=0.2, length=2000.0) -> StringPreset:
    s = DrillString((replace(PIPE, length=length),), mud_density=MUD)
    return StringPreset("u", "", s, well=Well(trajectory, mu_s, mu_d))


def _well3km(stations, mu_s=0.3, mu_d=0.2) -> StringPreset:
    return replace(load_string_preset("well-3km"), well=Well(Trajectory(stations), mu_s, mu_d))


J3000 = [[0, 0, 0], [1500, 0, 0], [2100, 60, 0], [3000, 60, 0]]  # 3 deg/30 m build to 60 deg
TURN = [[0, 0, 0], [600, 0, 0], [900, 25, 40], [1200, 50, 75], [1500, 62, 110],
        [2200, 62, 110], [2500, 80, 150], [3000, 80, 150]]


def test_buoyed_weight_per_length_counts_the_lumped_part():
    p = load_string_preset("well-3km")
    pipe = td.pipe_of(p)
    assert pipe.length == p.length == 3000.0
    np.testing.assert_allclose(pipe.weight[0], W_PIPE, rtol=1e-15)
    collars = p.string.sections[-1]
    assert pipe.weight[-1] == pytest.approx(collars.buoyed_weight(MUD) / collars.length,
                                            rel=1e-14)
    # the whole pipe's weight = the string's buoyed weight + 30 m of collars
    total = float(np.sum(pipe.weight * (pipe.bottom - pipe.top)))
    assert total == pytest.approx(p.string.buoyed_weight() + 30 * pipe.weight[-1], rel=1e-14)
    np.testing.assert_array_equal(td.outer_radius(p, [0, 2799.9, 2800, 3000]),
                                  [0.0635, 0.0635, collars.od / 2, collars.od / 2])


def test_vertical_well_friction_changes_nothing():
    p = replace(load_string_preset("well-3km"), well=Well(Trajectory.vertical(3000), 0.4, 0.3))
    weight = float(np.sum((lambda q: q.weight * (q.bottom - q.top))(td.pipe_of(p))))
    for wob, tb in ((0.0, 0.0), (45e3, 8e3)):
        r = td.torque_drag(p, wob=wob, bit_torque=tb, dx=5.0)
        for mode in ("static", "pickup", "slackoff", "rotating", "breakoff"):
            assert r.hook_load(mode) == pytest.approx(weight - wob, rel=1e-13)
            np.testing.assert_array_equal(r.profiles[mode].normal_force, 0.0)
        assert r.torque_rotating == pytest.approx(tb, abs=1e-9)
        np.testing.assert_allclose(td.tension_static(p, [0.0, 3000.0], wob), [weight - wob, -wob],
                                   rtol=1e-14)
    assert weight == pytest.approx(833e3 + 30 * 1244.19, rel=1e-3)  # docs/string.md: 833 kN


@pytest.mark.parametrize("inc", [10.0, 45.0, 80.0])
def test_straight_inclined_well_closed_forms(inc):
    L, mu, ro = 2000.0, 0.25, 0.127 / 2
    p = _uniform(Trajectory([[0, inc, 30], [L, inc, 30]]))
    I = inc * DEG
    md = np.linspace(0, L, 17)
    np.testing.assert_allclose(td.static_normal_force(p, md), W_PIPE * math.sin(I), rtol=1e-14)
    np.testing.assert_allclose(td.axial_weight(p, md), W_PIPE * math.cos(I), rtol=1e-14)
    np.testing.assert_allclose(td.tension_static(p, md, 1e4), W_PIPE * (L - md) * math.cos(I)
                               - 1e4, rtol=1e-12, atol=1e-8)
    r = td.torque_drag(p, mu=mu, bit_torque=5e3, dx=7.0)
    WL = W_PIPE * L
    assert r.hook_load_static == pytest.approx(WL * math.cos(I), rel=1e-13)
    assert r.hook_load_pickup == pytest.approx(WL * (math.cos(I) + mu * math.sin(I)), rel=1e-13)
    assert r.hook_load_slackoff == pytest.approx(WL * (math.cos(I) - mu * math.sin(I)), rel=1e-13)
    assert r.hook_load_rotating == pytest.approx(WL * math.cos(I), rel=1e-13)
    assert r.torque_rotating == pytest.approx(5e3 + mu * WL * math.sin(I) * ro, rel=1e-13)
    assert r.profiles["breakoff"].surface_torque == pytest.approx(
        5e3 + 0.3 * WL * math.sin(I) * ro, rel=1e-13)  # friction_static
    # combined: the friction mu N split by the slip direction
    for v, rpm in ((0.5, 60.0), (-0.3, 120.0), (0.01, 200.0)):
        q = td.combined(p, v, rpm, mu=mu, bit_torque=5e3, dx=7.0)
        a = math.atan2(ro * rpm * math.pi / 30, v)
        assert q.hook_load == pytest.approx(WL * (math.cos(I) + mu * math.sin(I) * math.cos(a)),
                                            rel=1e-13)
        assert q.surface_torque == pytest.approx(5e3 + mu * WL * math.sin(I) * ro * math.sin(a),
                                                 rel=1e-13)


CAPSTAN = Trajectory([[0, 0, 0], [100, 0, 0], [400, 90, 0], [500, 90, 0]])  # 90 deg bend


def _capstan(mode, dx, mu=0.3, t_in=1e5):
    pipe = td.Pipe(np.array([0.0]), np.array([500.0]), np.array([0.0]), np.array([0.0635]))
    return td.soft_string(CAPSTAN, pipe, mode, mu, wob=-t_in, dx=dx)


def test_capstan_limit_weightless_string_over_a_bend():
    """T_out = T_in exp(+-mu theta) over theta = 90 deg; RK4: errors 9.0e-9, 5.7e-10,
    3.6e-11 at dx = 25, 12.5, 6.25 m (order 3.98, 3.99); 2.4e-14 at 1 m."""
    mu, t_in, theta = 0.3, 1e5, math.pi / 2
    errs = []
    for dx in (25.0, 12.5, 6.25):
        up, down = _capstan("pickup", dx), _capstan("slackoff", dx)
        errs.append(abs(up.hook_load / (t_in * math.exp(mu * theta)) - 1))
        assert abs(down.hook_load / (t_in * math.exp(-mu * theta)) - 1) < 1.2e-8 / 16 ** (
            len(errs) - 1)
    np.testing.assert_allclose(errs, [9.0e-9, 5.7e-10, 3.6e-11], rtol=0.05)
    orders = np.log2(np.array(errs[:-1]) / errs[1:])
    np.testing.assert_allclose(orders, 4.0, atol=0.1)
    assert abs(_capstan("pickup", 1.0).hook_load / (t_in * math.exp(mu * theta)) - 1) < 1e-13
    # pure rotation: no axial friction; the torque is mu T_in theta r_o (N = T kappa)
    rot = _capstan("rotating", 1.0)
    assert rot.hook_load == pytest.approx(t_in, rel=1e-14)
    assert rot.surface_torque == pytest.approx(mu * t_in * theta * 0.0635, rel=1e-12)


def _j_rhs(p, mu, share_a, share_t):
    """The planar J well written independently: N = |T dI/ds - w_b sin I| with I(s) of the
    build in closed form, dT/d(distance from bit) = w_b cos I + share_a mu N."""
    kop, k = 1500.0, 3 * DEG / 30
    pipe = td.pipe_of(p)

    def inc(s):
        return min(max(k * (s - kop), 0.0), 60 * DEG)

    def rhs(sig, y):
        s = p.length - sig
        j = min(np.searchsorted(pipe.top, s, side="right") - 1, len(pipe.top) - 1)
        w, ro = pipe.weight[j], pipe.radius[j]
        curv = k if kop < s < 2100.0 else 0.0
        n = abs(y[0] * curv - w * math.sin(inc(s)))
        return [w * math.cos(inc(s)) + share_a * mu * n, share_t * mu * n * ro]

    return rhs


def test_j_well_against_solve_ivp():
    """Hook loads and torque of a J well (well-3km's string, vertical to 1500 m, 3 deg/30 m
    to 60 deg, hold) beside scipy's DOP853 (rtol 1e-13; at 1e-12 DOP853 itself is off by
    7e-10 in the torque) on the planar equations, on bottom (wob 20 kN, bit torque 4 kN m)."""
    p = _well3km(J3000)
    mu = 0.2
    r = td.torque_drag(p, mu=mu, wob=20e3, bit_torque=4e3, dx=1.0)
    brk = [0.0, 30.0, 200.0, 900.0, 1500.0, 3000.0]  # distance from the bit: changes
    for mode, sa, st in (("static", 0, 0), ("pickup", 1, 0), ("slackoff", -1, 0),
                         ("rotating", 0, 1)):
        y = [-20e3, 4e3]
        for a, b in zip(brk[:-1], brk[1:], strict=True):
            y = solve_ivp(_j_rhs(p, mu, sa, st), (a, b), y, method="DOP853", rtol=1e-13,
                          atol=1e-9).y[:, -1]
        assert r.hook_load(mode) == pytest.approx(y[0], rel=1e-10), mode
        assert r.profiles[mode].surface_torque == pytest.approx(y[1], rel=1e-10), mode
    # the numbers: static 625.4 kN, pick-up 750.6, slack-off 535.6, torque 11.68 kN m
    assert r.hook_load_static == pytest.approx(625.36e3, abs=10)
    assert r.hook_load_pickup == pytest.approx(750.58e3, abs=10)
    assert r.hook_load_slackoff == pytest.approx(535.55e3, abs=10)
    assert r.torque_rotating == pytest.approx(11.676e3, abs=1)


def test_3d_well_against_solve_ivp_with_the_vector_normal_force():
    p = _well3km(TURN)
    traj, pipe = p.well.trajectory, td.pipe_of(p)
    mu, v, rpm = 0.25, 0.4, 80.0

    def rhs(sig, y):
        s = p.length - sig
        q = traj.at(s, traj.segment(s - 1e-12 if s > 0 else s))  # the arc above a station
        j = min(np.searchsorted(pipe.top, s, side="left") - 1, len(pipe.top) - 1)
        w, ro, t = pipe.weight[max(j, 0)], pipe.radius[max(j, 0)], q.tangent
        n = np.linalg.norm(y[0] * q.curvature_vector + w * (np.array([0, 0, 1]) - t[2] * t))
        vt = ro * rpm * math.pi / 30
        return [w * t[2] + mu * n * v / math.hypot(v, vt), mu * n * ro * vt / math.hypot(v, vt)]

    brk = sorted({0.0, p.length} | {p.length - m for m in traj.md if 0 < m < p.length}
                 | {30.0, 200.0})
    y = [0.0, 0.0]
    for a, b in zip(brk[:-1], brk[1:], strict=True):
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-6).y[:, -1]
    q = td.combined(p, v, rpm, mu=mu, dx=2.0)
    assert q.hook_load == pytest.approx(y[0], rel=1e-10)
    assert q.surface_torque == pytest.approx(y[1], rel=1e-10)


def _order(values, ref):
    e = np.abs(np.asarray(values) - ref)
    return e, np.log2(e[:-1] / e[1:])


def test_convergence_with_the_cell_length():
    """J well (well-3km string, off bottom) pick-up hook load and rotating torque: order 4
    (measured 4.00, 4.00 and 4.00, 4.01 at dx = 40, 20, 10 m; the pick-up error 1.1e-3 N at
    40 m, 4.3e-6 N at 10 m, round-off from 2.5 m); the 3-D well (combined mode): 3.6, 4.0,
    4.0 at dx = 40, 20, 10, 5 m."""
    p = _well3km(J3000)
    ref = td.torque_drag(p, dx=0.25)
    dxs = (40.0, 20.0, 10.0)
    runs = [td.torque_drag(p, dx=dx) for dx in dxs]
    e, order = _order([r.hook_load_pickup for r in runs], ref.hook_load_pickup)
    np.testing.assert_allclose(order, 4.0, atol=0.1)
    assert e[0] < 1.5e-3 and e[-1] < 6e-6  # N
    e, order = _order([r.torque_rotating for r in runs], ref.torque_rotating)
    np.testing.assert_allclose(order, 4.0, atol=0.1)
    q = _well3km(TURN)
    ref = td.combined(q, 0.4, 80, dx=0.25).hook_load
    e, order = _order([td.combined(q, 0.4, 80, dx=dx).hook_load for dx in dxs + (5.0,)], ref)
    np.testing.assert_allclose(order, [3.63, 4.0, 4.0], atol=0.1)


def test_a_planar_kink_in_n_lowers_the_order_to_two():
    """Off bottom on a short string in a long build, T kappa = w_b sin I at one depth (747 m):
    N has a kink there and the error is O(dx^2), of either sign by where the kink falls in
    its cell (measured |e|/dx^2 = 7e-4 .. 4.7e-3 N/m^2 at dx = 8 .. 0.25 m: 1.9e-3 N at
    1 m)."""
    tr = Trajectory([[0, 0, 0], [200, 0, 0], [1400, 60, 0]])  # 1.5 deg/30 m
    p = _uniform(tr, length=1400.0)
    prof = td.torque_drag(p, dx=0.5).profiles["pickup"]
    x = prof.tension * (1.5 * DEG / 30) - W_PIPE * np.sin(np.clip(prof.md - 200, 0, None)
                                                         * 1.5 * DEG / 30)
    assert np.any(np.diff(np.sign(x[prof.md > 200])) != 0)  # the kink is there
    ref = td.torque_drag(p, dx=0.01).hook_load_pickup
    dxs = np.array([8.0, 4.0, 2.0, 1.0, 0.5, 0.25])
    e = np.abs([td.torque_drag(p, dx=dx).hook_load_pickup - ref for dx in dxs])
    assert np.all(e < 6e-3 * dxs**2) and e[3] > 1e-4  # second order, not fourth


def test_rotating_lowers_the_axial_drag():
    p = _well3km(J3000)
    r = td.torque_drag(p)
    up, down = [], []
    for rpm in (0.0, 10.0, 30.0, 60.0, 120.0):
        up.append(td.combined(p, 0.3, rpm).hook_load)
        down.append(td.combined(p, -0.3, rpm).hook_load)
    assert up[0] == pytest.approx(r.hook_load_pickup, rel=1e-14)
    assert down[0] == pytest.approx(r.hook_load_slackoff, rel=1e-14)
    assert np.all(np.diff(up) < 0) and np.all(np.diff(down) > 0)  # towards the static load
    assert r.hook_load_slackoff < down[-1] < r.hook_load_static < up[-1] < r.hook_load_pickup
    slow = td.combined(p, 1e-9, 60.0)
    assert slow.surface_torque == pytest.approx(r.torque_rotating, rel=1e-9)


def test_the_static_api_matches_the_integrated_static_profile():
    """static_normal_force, tension_static, axial_weight (what the dynamics uses) beside
    the frictionless integration on the cell grid (exact: round-off)."""
    for stations in (J3000, TURN):
        p = _well3km(stations)
        prof = td.soft_string(p.well.trajectory, td.pipe_of(p), "static", dx=1.0, wob=30e3)
        np.testing.assert_allclose(td.tension_static(p, prof.md, 30e3), prof.tension, rtol=0,
                                   atol=1e-7)
        np.testing.assert_allclose(td.static_normal_force(p, prof.md[:-1], 30e3),
                                   prof.normal_force[:-1], rtol=1e-12, atol=1e-9)
        q = p.well.trajectory.at(prof.md)
        np.testing.assert_allclose(td.axial_weight(p, prof.md),
                                   td.weight_per_length(p, prof.md) * np.cos(q.inclination),
                                   rtol=1e-13)
    # the derivative of the static tension is minus the axial weight
    p = _well3km(TURN)
    md = np.array([300.0, 1000.0, 2000.0, 2900.0])
    d = (td.tension_static(p, md + 1e-3) - td.tension_static(p, md - 1e-3)) / 2e-3
    np.testing.assert_allclose(d, -td.axial_weight(p, md), rtol=1e-7)
    assert td.static_normal_force(p, 3000.0).shape == ()
    with pytest.raises(ParameterError, match=r"^md = 3001.0 .* in \[0, 3000\] m"):
        td.static_normal_force(p, [0.0, 3001.0])


def test_bad_arguments_name_the_parameter():
    p = _well3km(J3000)
    t, pipe = p.well.trajectory, td.pipe_of(p)
    with pytest.raises(ParameterError, match=r"^mode = 'drill'"):
        td.soft_string(t, pipe, "drill")
    with pytest.raises(ParameterError, match=r"^mu = -0.1 "):
        td.soft_string(t, pipe, "pickup", -0.1)
    with pytest.raises(ParameterError, match=r"^dx = 0.0 .* in \(0, 3000\] m"):
        td.soft_string(t, pipe, "pickup", 0.1, dx=0.0)
    with pytest.raises(ParameterError, match=r"^trip_speed, rpm = \(0.0, 0.0\) "):
        td.soft_string(t, pipe, "combined", 0.1)
    with pytest.raises(ParameterError, match=r"^survey \(md of its last station\) = 2000.0"):
        td.soft_string(Trajectory.vertical(2000.0), pipe, "pickup", 0.1)


def test_where_n_passes_through_zero_and_the_lateral_in_compression():
    """docs/well.md: N = 0 (the kink) in well-j-2500's slack-off profile at 2040 m and in
    well-h-3000's static one at 1380 m (to a cell); well-h-3000's slack-off is in compression
    below 906 m, down to -105.1 kN at 1578 m (soft string: no buckling check)."""
    for name, mode, md, build in (("well-j-2500", "slackoff", 2040.0, (1500, 2100)),
                                  ("well-h-3000", "static", 1380.0, (1200, 1740))):
        p = td.torque_drag(load_string_preset(name)).profiles[mode]
        sel = (p.md > build[0] + 1) & (p.md < build[1])  # inside the build
        i = np.argmin(p.normal_force[sel])
        assert p.md[sel][i] == pytest.approx(md, abs=1.0)
        assert p.normal_force[sel][i] < 0.02 < p.normal_force[sel].max() * 1e-3
    h = td.torque_drag(load_string_preset("well-h-3000")).profiles["slackoff"]
    assert h.tension.min() == pytest.approx(-105.1e3, abs=50)
    assert h.md[np.argmin(h.tension)] == pytest.approx(1578.0, abs=1.0)  # in the build
    assert h.md[np.argmax(h.tension < 0)] == pytest.approx(906.0, abs=1.0)
