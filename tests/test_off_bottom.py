"""The drilling system off bottom on a deviated well (issue 16 items 3, 5, 7; docs/string.md
"Wall friction", docs/well.md): the bit off the rock, the hook holding the string, the wall
friction alone loading it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmu_drill.numerics.drilling_system import DrillingSystem, drilling_metrics
from fmu_drill.physics.string import load_string_preset
from fmu_drill.physics.torque_drag import tension_static, torque_drag
from fmu_drill.physics.well import Well


@pytest.fixture(scope="module")
def jwell():
    return load_string_preset("well-j-2500")


def _with_friction(p, mu_s, mu_d):
    return dataclasses.replace(p, well=Well(p.well.trajectory, mu_s, mu_d))


def _run(p, rpm, t_end, controller="stiff", start="rest"):
    s = DrillingSystem.from_preset(p, controller=controller, rpm=rpm, off_bottom=True,
                                   start=start)
    return s, s.run(t_end, record_every=10)


def test_steady_rotation_off_bottom_gives_the_soft_string_torque(jwell):
    """60 rpm off bottom, from steady rotation: the surface torque settles at the soft-string
    rotating torque (mu_d) plus the string's viscous drag k rho J omega L (not in the static
    model), within 1 %, and the hook load is the static one."""
    s, r = _run(jwell, 60.0, 40.0, controller="softspeed", start="steady")
    k = r.t.size // 2
    om = 2 * math.pi
    drag = sum(x.damping * x.material.rho * x.J * om * x.length for x in jwell.string.sections)
    td = torque_drag(jwell, mu=jwell.well.friction_dynamic).torque_rotating
    tq = r["torque_top"][k:]
    assert np.mean(tq) == pytest.approx(td + drag, rel=1e-2)
    assert np.ptp(tq) < 0.02 * td
    np.testing.assert_allclose(r["hook_load"], tension_static(jwell, 0.0), rtol=1e-12)
    assert np.all(r["wob"] == 0.0) and np.all(r["torque_bit"] == 0.0)


def test_off_bottom_stick_slip_needs_static_above_dynamic_friction(jwell):
    """A start-up from rest at 5 rpm with a stiff top drive: with friction_static 0.3 above
    friction_dynamic 0.2 the bit sticks and slips with no bit at all (the string's bottom
    stuck a large part of the time); with equal coefficients it turns steadily."""
    _, r = _run(jwell, 5.0, 90.0)
    m = drilling_metrics(r, 0.108)
    assert m["stick_fraction"] > 0.25
    assert m["stick_slip_period"] is not None and 3.0 < m["stick_slip_period"] < 9.0
    _, r = _run(_with_friction(jwell, 0.25, 0.25), 5.0, 90.0)
    m = drilling_metrics(r, 0.108)
    assert m["stick_fraction"] == 0.0
    assert np.min(r["omega_bit"][r.t.size // 2:]) > 0.0


def test_the_oscillation_dies_out_as_the_coefficients_meet(jwell):
    """The surface-torque swing and the time stuck shrink as mu_d/mu_s goes to 1 (mu_d 0.2)."""
    swing, stuck = [], []
    for mu_s in (0.3, 0.24, 0.2):
        _, r = _run(_with_friction(jwell, mu_s, 0.2), 5.0, 90.0)
        m = drilling_metrics(r, 0.108)
        k = r.t.size // 2
        swing.append(float(np.ptp(r["torque_top"][k:])))
        stuck.append(m["stick_fraction"])
    assert swing[0] > swing[1] > swing[2]
    assert stuck[0] > stuck[1] >= stuck[2] == 0.0


def test_a_start_up_reaches_the_bit_no_sooner_than_the_travel_time(jwell):
    """The top drive started from rest: the string's bottom stays exactly still for the
    torsional travel time (0.78 s on the J well) and longer, while the build section's
    friction holds the string."""
    s = DrillingSystem.from_preset(jwell, controller="stiff", rpm=60.0, off_bottom=True,
                                   start="rest")
    tt = s.string.travel_time
    r = s.run(3.0, record_every=1)
    moving = r.t[r["omega_bit"] != 0.0]
    assert moving.size == 0 or moving[0] >= tt - 1e-12
    assert 0.7 < tt < 0.8
