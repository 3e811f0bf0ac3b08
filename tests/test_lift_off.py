"""Lift-off and landing of the RGD bit (issue 16 item 4): the string pulling the bit up (a
negative weight input) lifts it off the rock, stuck or rotating; lowered again it lands on the
rock surface it left, remembered over the revolutions it spent off bottom."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from fmu_drill.errors import ParameterError
from fmu_drill.numerics.drillbit_model import SC_T0C, DrillBitModel
from fmu_drill.physics.coupled import load_preset
from fmu_drill.physics.laws.rgd import AIR, AIRSTICK, E_LAND, E_LIFT, RIDE, SLIDE, STICK

H = 1e-3  # s, the communication step


def _bit():
    p = load_preset("field")
    m = DrillBitModel(p)
    m.integrator.set_keep(None)
    return p, m


def _run(m, duration, omega_top, wob):
    """Steps of H with the inputs held; the output rows, each with its time "t" [s]."""
    rows = []
    t = m.t
    for k in range(1, int(round(duration / H)) + 1):
        m.set_inputs(omega_top, wob)
        m.advance(t + k * H)
        rows.append(m.outputs() | {"t": m.t})
    return rows


def test_a_stuck_bit_pulled_up_leaves_the_rock_and_lands_where_it_left():
    p, m = _bit()
    _run(m, 3.0, p.Omega0, p.W0)
    rows = _run(m, 3.0, 0.0, p.W0)  # the top drive stopped: the bit sticks in its cut
    assert rows[-1]["mode"] == STICK and rows[-1]["omega_bit"] == 0.0
    depth_stuck = rows[-1]["depth"]
    rows = _run(m, 0.3, 0.0, -0.2 * p.W0)  # the string pulls: the contact leaves the rock
    assert {r["mode"] for r in rows} == {AIRSTICK}
    assert all(r["wob"] == 0.0 for r in rows)  # the weight on bit is never negative
    assert rows[-1]["depth"] < depth_stuck - 1e-3  # it rose
    _, events = m.integrator.recorded()
    lift = events[events[:, 3] == E_LIFT]
    assert lift.shape[0] == 1 and int(lift[0, 1]) == STICK and int(lift[0, 2]) == AIRSTICK
    rows = _run(m, 3.0, 0.0, 0.2 * p.W0)  # lowered: it lands back in its own cut
    assert rows[-1]["mode"] == STICK
    assert abs(rows[-1]["depth"] - depth_stuck) < 1e-13  # (measured 1.3e-15 m)
    assert rows[-1]["wob"] == pytest.approx(0.2 * p.W0, rel=1e-12)  # held by the rock
    rows = _run(m, 3.0, p.Omega0, p.W0)  # and drills on
    assert rows[-1]["rop"] > 0.0 and rows[-1]["wob"] > 0.0


def _surface_before(rows, t_lift, angle, n):
    """Absolute depth [m] of the rock surface at bit angle ``angle`` [rad] as the bit's path
    before ``t_lift`` [s] left it: the last pass of a blade (angle - j 2 pi/n), by cubic
    Hermite interpolation in time of the bit's depth and angle (their rates are outputs)."""
    rows = [r for r in rows if r["t"] <= t_lift]
    t = np.array([r["t"] for r in rows])
    th = np.array([r["phi_bit"] for r in rows])
    depth = np.array([r["depth"] for r in rows])
    lag = 2.0 * math.pi / n
    target = angle - math.ceil((angle - th[-1]) / lag) * lag
    k = int(np.searchsorted(th, target)) - 1
    assert 0 <= k < t.size - 1
    sl = slice(k, k + 2)
    ths = CubicHermiteSpline(t[sl], th[sl], [r["omega_bit"] for r in rows[sl]])
    dps = CubicHermiteSpline(t[sl], depth[sl], [r["rop"] for r in rows[sl]])
    ts = brentq(lambda s: ths(s) - target, t[k], t[k + 1], xtol=1e-15)
    return float(dps(ts))


def test_a_rotating_bit_pulled_up_lands_on_the_surface_it_left_revolutions_later():
    p, m = _bit()
    d = p.to_dimensionless()
    before = _run(m, 3.0, p.Omega0, p.W0)
    rows = _run(m, 0.4, p.Omega0, -0.3 * p.W0)  # picked up while rotating
    assert rows[-1]["mode"] == AIR and all(r["wob"] >= 0.0 for r in rows)
    _, ev = m.integrator.recorded()
    t_lift = float(ev[ev[:, 2] == AIR][-1, 0]) * p.t_star
    before += rows
    rows = _run(m, 2.0, p.Omega0, 0.0)  # off bottom, turning
    assert {r["mode"] for r in rows} == {AIR}
    rows = _run(m, 6.0, p.Omega0, 0.3 * p.W0)  # lowered: tags bottom
    assert any(r["wob"] > 0.0 for r in rows) and all(r["wob"] >= 0.0 for r in rows)
    _, ev = m.integrator.recorded()
    land = ev[(ev[:, 3] == E_LAND) & (ev[:, 0] * p.t_star > t_lift)][0]
    depth_land = (land[4] + d.v0 * land[0]) * p.L_star
    angle_land = d.omega0 * land[0] + land[7] - m.sc[SC_T0C]
    angle_lift = next(r["phi_bit"] for r in reversed(before) if r["t"] <= t_lift)
    assert (angle_land - angle_lift) / (2.0 * math.pi) > 2.0  # revolutions off bottom
    surface = _surface_before(before, t_lift, angle_land, p.n)
    assert abs(depth_land - surface) < 1e-12 * (1.0 + abs(surface))  # (measured 1.2e-17 m)


def test_a_law_without_lift_off_refuses_a_pulling_string():
    p = load_preset("vw-stick-slip")
    m = DrillBitModel(p)
    with pytest.raises(ParameterError, match="no lift-off"):
        m.set_inputs(1.0, -1.0)


def test_a_gentle_landing_rides_the_rock_with_the_contact_force_in_its_set():
    """Resting on bottom at half the contact's capacity (the surface flattened under it), the
    bit lifted a few micrometres and lowered at 0.3 of the capacity lands gently: it rides
    the surface (mode "riding": no cut, the rock's force in [0, capacity]) and settles
    sliding on it; the depth it overshoots the surface by while riding is bounded by the
    landing speed over the drift's pull rate a = 4 sqrt(n psi)/t*."""
    p, m = _bit()
    cap = p.n * p.a * p.l * p.sigma  # the contact's capacity [N]
    _run(m, 3.0, p.Omega0, p.W0)
    _run(m, 3.0, p.Omega0, 0.5 * cap)
    rows = _run(m, 0.05, p.Omega0, -0.002 * p.W0) + _run(m, 2.0, p.Omega0, 0.3 * cap)
    riding = [r for r in rows if r["mode"] == RIDE]
    assert riding and rows[-1]["mode"] == SLIDE
    assert all(0.0 <= r["wob"] <= cap for r in riding)
    d = p.to_dimensionless()
    pull = 4.0 * math.sqrt(d.n * d.psi) / p.t_star  # [1/s]
    v_land = max(abs(r["rop"]) for r in rows)
    assert max(abs(r["depth_of_cut"]) for r in riding) < 2.0 * v_land / pull
    assert rows[-1]["wob"] == pytest.approx(0.3 * cap, rel=1e-12)


def test_a_stuck_twisted_bit_pulled_up_turns_out_of_its_cut_without_a_zeno_loop():
    """well-3km at 60 rpm and 75 kN (a stability-map point): the bit sticks in its cut, the
    string pulls it up while twisted. It turns only when the string torque exceeds the
    cutting torque of the rock still ahead of the blade (then it cuts, moving up) or once it
    has risen out of its cut; before, stuck -> lifted -> turning off bottom -> landing ->
    stuck repeated at one instant (a Zeno loop the integrator refused)."""
    from fmu_drill.numerics.drilling_system import DrillingSystem
    from fmu_drill.physics.coupled import OFF_BOTTOM_MODES, STUCK_MODES

    s = DrillingSystem.from_preset("well-3km", "softspeed", 60.0, 75e3, hook="load")
    r = s.run(20.0, record_every=10)
    import numpy as np

    assert np.isin(r["mode"], STUCK_MODES).any() and np.isin(r["mode"], OFF_BOTTOM_MODES).any()
    assert np.min(r["wob"]) >= 0.0
