"""Coulomb wall friction along the string (issue 16 item 3; docs/string.md "Wall friction").

The friction acts at the faces of the CFL-1 wave step, set-valued and solved exactly at every
step (numerics/string_friction.py). Checked here on a straight inclined well, where the
soft-string normal force is the buoyed weight's normal component w_b sin(inc) per metre
whatever the tension, so every capacity has a closed form."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.numerics import string_friction as SF
from fmu_drill.numerics.string_kernel import DrillStringModel, StringModel
from fmu_drill.numerics.string_wall import (
    WallContact,
    face_loads,
    face_spans,
    set_wall_friction,
    well_contact,
)
from fmu_drill.physics.string import load_string_preset

INC = math.radians(40.0)
DT = 1e-3


def _string(damping: float | None = None):
    p = load_string_preset("well-3km")
    s = p.string
    if damping is not None:
        s = s.with_(sections=tuple(dataclasses.replace(x, damping=damping,
                                                       axial_damping=damping)
                                   for x in s.sections))
    return p, s


def _normal(s, inc=INC):
    """N(md) of a straight well at inclination inc [N/m] (the lowest section's below)."""
    w = np.array([x.buoyed_weight(s.mud_density) / x.length for x in s.sections])
    bounds = np.cumsum([x.length for x in s.sections])

    def N(md):
        k = np.minimum(np.searchsorted(bounds, md, side="right"), w.size - 1)
        return w[k] * math.sin(inc)

    return N, w


def _torsion(s, mu_s, mu_d, top="velocity", lumped=30.0):
    m = StringModel(s, dt=DT, friction=True, top=top)
    N, _ = _normal(s)
    P, PR = face_loads(m, N, lumped)
    r = 0.5 * s.sections[0].od
    m.set_wall_friction(SF.face_parameters(m.Z, mu_s * PR, mu_d * PR, r, 0.0, 0))
    return m, P, PR


def test_face_loads_integrate_the_normal_force_exactly():
    p, s = _string()
    N, w = _normal(s)
    m = StringModel(s, dt=DT, friction=True)
    P, PR = face_loads(m, N, p.lumped_length)
    L = [x.length for x in s.sections]
    exact = math.sin(INC) * (w[0] * L[0] + w[1] * (L[1] + p.lumped_length))
    exact_r = math.sin(INC) * (w[0] * L[0] * s.sections[0].od / 2
                               + w[1] * (L[1] + p.lumped_length) * s.sections[1].od / 2)
    assert P.sum() == pytest.approx(exact, rel=1e-8)
    assert PR.sum() == pytest.approx(exact_r, rel=1e-8)
    lo, hi = face_spans(m, p.lumped_length)
    # the spans tile the string from the surface to the bottom of the lumped part
    assert lo[1] == 0.0 and hi[-1] == pytest.approx(sum(L) + p.lumped_length, rel=1e-12)
    np.testing.assert_allclose(lo[2:], hi[1:-1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("mu_s,mu_d", [(0.3, 0.3), (0.3, 0.2)])
def test_energy_balance_to_round_off(mu_s, mu_d):
    """Work in at the top = stored + dissipated by friction, through start-up (sticking and
    breaking loose) and sliding, without damping."""
    _, s = _string(damping=0.0)
    m, _, _ = _torsion(s, mu_s, mu_d)
    e0 = m.energy()
    win = 0.0
    for k in range(6000):
        om = min(2.0, k * DT / 1.5)
        m.set_inputs(omega_top=om, torque_bottom=0.0)
        win += m.torque_top() * om * DT
        m.advance((k + 1) * DT)
    assert m.friction_work > 0.3 * win  # a real share of the work is dissipated
    assert (m.energy() - e0 + m.friction_work - win) / win == pytest.approx(0.0, abs=1e-12)


def test_rest_stays_at_rest_below_the_break_off_torque():
    """A top torque ramped slowly (20 s) to half the break-off torque (the static capacity of
    every face): the loaded part reaches as far as the kinetic friction carries the torque
    (the faces slip while loaded, and then hold), the rest of the string never moves (face
    speeds exactly 0, the bottom exactly still), the loaded part comes to rest, and then
    nothing creeps: every face stays exactly still within its static capacity."""
    _, s = _string(damping=0.5)
    m, _, PR = _torsion(s, 0.3, 0.2, top="torque")
    T0 = 0.5 * 0.3 * PR.sum()
    moved = np.zeros(m.n, dtype=bool)
    for k in range(30000):
        m.set_inputs(torque_top=min(1.0, k * DT / 20.0) * T0, torque_bottom=0.0)
        m.advance((k + 1) * DT)
        assert m.omega_bottom() == 0.0
        moved |= m.cell_state[SF.CS_W] != 0.0
    reach_s = np.searchsorted(np.cumsum(m.cell_params[SF.CP_CAPS]), T0)
    reach_d = np.searchsorted(np.cumsum(m.cell_params[SF.CP_CAPD]), T0)
    assert reach_s < np.count_nonzero(moved) <= reach_d + 3 < m.n - 20
    assert np.all(m.cell_state[SF.CS_W, 1:] == 0.0)  # at rest now
    phi = m.outputs()["phi_top"]
    for k in range(30000, 32000):
        m.advance((k + 1) * DT)
        assert np.all(m.cell_state[SF.CS_W, 1:] == 0.0)
    # the faces hold exactly; the top angle moves only by the ringing of the half cell above
    # the first face (no friction there), which the damping takes away
    assert abs(m.outputs()["phi_top"] - phi) < 1e-7
    f = m.cell_state[SF.CS_FORCE, 1:]
    assert np.all(np.abs(f) <= m.cell_params[SF.CP_CAPS, 1:] * (1 + 1e-12))


def test_above_the_break_off_torque_the_bottom_turns():
    _, s = _string(damping=0.5)
    m, _, PR = _torsion(s, 0.3, 0.2, top="torque")
    T0 = 1.05 * 0.3 * PR.sum()
    for k in range(8000):
        m.set_inputs(torque_top=min(1.0, k * DT / 2.0) * T0, torque_bottom=0.0)
        m.advance((k + 1) * DT)
    assert m.omega_bottom() > 0.1


def test_steady_rotation_gives_the_soft_string_torque():
    """Off bottom (no bit torque), rotating at 60 rpm from a start-up ramp: the surface torque
    settles to the kinetic friction mu_d integral(N r_o) (the soft-string rotating torque of a
    straight well) plus the viscous drag, within 1e-3."""
    p, s = _string(damping=1.0)
    m, _, PR = _torsion(s, 0.2, 0.2, lumped=p.lumped_length)
    om = 2 * math.pi
    for k in range(20000):
        m.set_inputs(omega_top=min(om, om * k * DT / 2), torque_bottom=0.0)
        m.advance((k + 1) * DT)
    tq = []
    for k in range(20000, 21000):
        m.advance((k + 1) * DT)
        tq.append(m.torque_top())
    drag = sum(x.damping * x.material.rho * x.J * om * x.length for x in s.sections)
    N, w = _normal(s)
    exact = 0.2 * math.sin(INC) * (w[0] * s.sections[0].length * s.sections[0].od / 2
                                   + w[1] * (s.sections[1].length + p.lumped_length)
                                   * s.sections[1].od / 2)
    assert 0.2 * PR.sum() == pytest.approx(exact, rel=1e-8)
    assert np.mean(tq) == pytest.approx(exact + drag, rel=1e-3)
    assert np.std(tq) < 1e-3 * exact


def test_set_steady_with_friction_is_a_fixed_point():
    _, s = _string(damping=0.0)
    m, _, PR = _torsion(s, 0.3, 0.2)
    m.set_steady(3.0, 500.0)
    assert m.torque_top() == pytest.approx(500.0 + 0.2 * PR.sum(), rel=1e-12)
    x0 = m.get_state()
    m.advance(1000 * DT)
    x1 = m.get_state()
    n = m.n
    np.testing.assert_allclose(x1[:2 * n], x0[:2 * n], rtol=0, atol=1e-11)
    assert m.torque_top() == pytest.approx(500.0 + 0.2 * PR.sum(), rel=1e-12)


def test_a_start_up_reaches_the_bit_no_sooner_than_the_travel_time():
    _, s = _string(damping=0.05)
    m, _, _ = _torsion(s, 0.3, 0.2)
    tt = m.travel_time
    t_first = None
    for k in range(int(3 * tt / DT)):
        m.set_inputs(omega_top=10.0, torque_bottom=0.0)  # a hard start, above break-off
        m.advance((k + 1) * DT)
        if t_first is None and m.omega_bottom() != 0.0:
            t_first = (k + 1) * DT
    assert t_first is not None and t_first >= tt - 1e-12


def test_rotation_lowers_the_axial_drag():
    """Both families sliding steadily: the axial friction is mu_d P v/|slip| and the torque
    mu_d PR (r omega)/|slip| (the combined slip), kept over 1000 steps."""
    p, s = _string(damping=0.0)
    N, _ = _normal(s)
    m = DrillStringModel(s, dt=DT, hook="velocity", friction=True)
    set_wall_friction(m, N, 0.25, 0.25, lumped_length=p.lumped_length)
    Pa, _ = face_loads(m.axial, N, p.lumped_length)
    _, PR = face_loads(m.torsion, N, p.lumped_length)
    v, om = 0.2, 2 * math.pi  # pulling up 0.2 m/s (v < 0 is up) while rotating at 60 rpm
    m.set_steady(om, 0.0, velocity=-v, force_bottom=0.0)
    m.set_inputs(velocity_hook=-v)
    u = 0.5 * s.sections[0].od * om  # slip of the pipe (collars differ: per face below)
    fa = -m.axial.torque_top()  # the pull at the hook above the bottom force (F compressive)
    r = m.axial.cell_params[SF.CP_OTHER, 1:]
    share = v / np.hypot(v, r * om)
    assert fa == pytest.approx(float(np.sum(0.25 * Pa[1:] * share)), rel=1e-9)
    assert fa < 0.5 * 0.25 * Pa.sum()  # rotating lowers the drag (well below mu P)
    assert u > v
    t0 = m.torsion.torque_top()
    m.advance(1000 * DT)
    assert m.axial.torque_top() == pytest.approx(-fa, rel=1e-9)
    assert m.torsion.torque_top() == pytest.approx(t0, rel=1e-9)
    rt = m.torsion.cell_params[SF.CP_SELF, 1:]
    assert t0 == pytest.approx(float(np.sum(0.25 * PR[1:] * rt * om / np.hypot(v, rt * om))),
                               rel=1e-9)


def test_zero_normal_force_changes_nothing_bit_for_bit():
    _, s = _string()
    a = StringModel(s, dt=DT)
    b = StringModel(s, dt=DT, friction=True)
    b.set_wall_friction(SF.face_parameters(b.Z, 0.0, 0.0, 0.0635, 0.0, 0))
    for m in (a, b):
        m.set_steady(1.0, 1000.0)
        for k in range(500):
            m.set_inputs(omega_top=1.0 + 0.5 * math.sin(k * DT * 7), torque_bottom=1000.0)
            m.advance((k + 1) * DT)
    np.testing.assert_array_equal(a.get_state(), b.get_state()[:a.state_size])


def test_state_restore_reruns_bit_for_bit():
    _, s = _string(damping=0.05)
    m, _, _ = _torsion(s, 0.3, 0.2)
    for k in range(1500):
        m.set_inputs(omega_top=min(3.0, k * DT), torque_bottom=0.0)
        m.advance((k + 1) * DT)
    x = m.get_state()
    runs = []
    for _ in range(2):
        m.set_state(x)
        for k in range(1500, 2500):
            m.set_inputs(omega_top=3.0, torque_bottom=0.0)
            m.advance((k + 1) * DT)
        runs.append(m.get_state())
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("kw,name", [
    (dict(mu_static=-0.1, mu_kinetic=0.0), "friction_dynamic"),
    (dict(mu_static=0.2, mu_kinetic=0.3), "friction_dynamic"),
    (dict(mu_static=0.3, mu_kinetic=0.2, stribeck=-1.0), "stribeck_speed"),
    (dict(mu_static=math.nan, mu_kinetic=0.2), "friction_static"),
])
def test_bad_friction_is_refused_naming_it(kw, name):
    _, s = _string()
    N, _ = _normal(s)
    m = DrillStringModel(s, dt=DT, friction=True)
    with pytest.raises(ParameterError, match=name):
        set_wall_friction(m, N, **kw)


def test_wall_contact_needs_the_rows():
    _, s = _string()
    m = StringModel(s, dt=DT)
    with pytest.raises(ParameterError, match="friction"):
        m.set_wall_friction(None)
    N, _ = _normal(s)
    assert WallContact(N, 0.3, 0.2).friction_static == 0.3


@pytest.mark.parametrize("bad", [-1.0, 1.5, math.nan, 2.0**31])
def test_a_face_map_that_is_not_whole_indices_is_refused(bad):
    """The rows' map of each face to the other family's (the exchange's integer map,
    string_stepper.face_map): a negative, fractional, nan or too large index is refused
    naming it, the rows and the map kept as they were."""
    from fmu_drill.numerics import string_stepper as W

    _, s = _string()
    m = StringModel(s, dt=DT, friction=True)
    rows = SF.face_parameters(m.Z, np.full(m.n, 1.0), np.full(m.n, 0.5), 1.0, 1.0,
                              np.arange(m.n) % 7)
    m.set_wall_friction(rows)
    before, params = W.face_map(m.I).copy(), m.cell_params.copy()
    assert list(before[1:m.n]) == list(np.arange(1, m.n) % 7)
    rows[SF.CP_MAP, 3] = bad
    with pytest.raises(ParameterError, match="map row"):
        m.set_wall_friction(rows)
    assert np.array_equal(W.face_map(m.I), before)
    assert np.array_equal(m.cell_params, params)  # (nothing half written)


def test_slack_off_hook_load_rises_with_rpm_on_the_j_well():
    """Lowering the J well's string at 0.3 m/s (bit off bottom, moving with it) while
    rotating: the hook load rises with rpm (rotation takes the axial share of the friction),
    within 3 % of the soft-string combined mode (whose normal force follows the slack-off
    tension; the dynamics keep the static profile's: docs/string.md)."""
    from fmu_drill.physics.torque_drag import combined, static_normal_force, tension_static

    p = load_string_preset("well-j-2500")
    v = 0.3
    hooks, ref = [], []
    for rpm in (0.0, 10.0, 30.0, 60.0, 120.0):
        m = DrillStringModel(p.string, dt=DT, hook="velocity", friction=True)
        set_wall_friction(m, lambda md: static_normal_force(p, md), 0.2, 0.2,
                          lumped_length=p.lumped_length)
        om = rpm * math.pi / 30
        m.set_steady(om, 0.0, velocity=v, force_bottom=0.0)
        m.set_inputs(velocity_hook=v, velocity_bottom=v, omega_top=om)
        m.advance(1.0)
        hooks.append(float(tension_static(p, 0.0)) - m.axial.torque_top())
        ref.append(combined(p, -v, rpm).hook_load)
    assert np.all(np.diff(hooks) > 0)
    np.testing.assert_allclose(hooks, ref, rtol=3e-2)


@pytest.mark.parametrize("omega", [0.5, 2.0, 6.0])
def test_stribeck_decay_at_the_sliding_speed(omega):
    """With a Stribeck speed v_s the kinetic capacity is mu_d + (mu_s - mu_d) exp(-|u|/v_s)
    of the slip speed u = r_o omega: the steady state at omega carries exactly that torque and
    is a fixed point of the step."""
    _, s = _string(damping=0.0)
    m = StringModel(s, dt=DT, friction=True)
    N, _ = _normal(s)
    _, PR = face_loads(m, N, 30.0)
    r = 0.5 * np.array([x.od for x in s.sections])
    rf = np.where(m.face_positions[:-1] < s.sections[0].length, r[0], r[1])
    vs = 0.2
    m.set_wall_friction(SF.face_parameters(m.Z, 0.3 * PR, 0.2 * PR, rf, 0.0, 0, stribeck=vs))
    m.set_steady(omega, 0.0)
    mu = 0.2 + 0.1 * np.exp(-np.abs(rf[1:] * omega) / vs)
    expected = float(np.sum(mu * PR[1:]))
    assert m.torque_top() == pytest.approx(expected, rel=1e-12)
    m.advance(500 * DT)
    assert m.torque_top() == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("preset", ["well-j-2500", "well-h-3000"])
def test_faces_above_the_first_contact_are_skipped_exactly(preset):
    """The face pass steps from the first face in contact (or read by the other family's
    faces) down: against the same lines with every face stepped, 3000 steps of drilling with
    sticking and sliding faces and the exchange give the same cells, ends and faces in
    contact bit for bit; the faces skipped carry no capacity; the friction work agrees to
    round-off (its summation order)."""
    from fmu_drill.numerics import string_stepper as W
    from fmu_drill.numerics.drilling_system import DrillingSystem

    s = DrillingSystem.from_preset(load_string_preset(preset), controller="stiff", rpm=30.0)
    s.run(1.0)
    lines = (s.strings.torsion, s.strings.axial)
    j0 = [int(m.cell_params[SF.CP_MAP, 0]) for m in lines]
    assert all(1 < j < m.n - 1 for j, m in zip(j0, lines, strict=True))  # some skipped
    for m, j in zip(lines, j0, strict=True):
        assert np.all(m.cell_params[SF.CP_CAPS, 1:j] == 0.0)
        assert np.all(m.cell_params[SF.CP_CAPS, j:] > 0.0) or preset == "well-j-2500"
        reads = lines[1 - lines.index(m)].cell_params[SF.CP_MAP]  # (the other's map)
        assert reads[j0[1 - lines.index(m)]:].min() >= j
    runs = []
    for first in (None, 1):
        F = [m.F.copy() for m in lines]
        I = [m.I.copy() for m in lines]  # noqa: E741
        if first is not None:
            for m, f in zip(lines, F, strict=True):
                g = W.geometry(m.I)
                f[g[W.G_CP] + SF.CP_MAP * m.n] = first  # every face stepped
        rng = np.random.default_rng(9)
        t = lines[0].t
        ws = W.geometry(lines[0].I)[W.G_CS] + SF.CS_W * lines[0].n
        stuck = sliding = 0  # torsional faces in contact, counted over the steps
        for k in range(3000):  # the top speed swings through zero: faces stick and slip
            F[0][W.N_AB * lines[0].n + W.N_S + W.U_OMTOP] = 0.5 * math.sin(k / 200.0)
            F[1][W.N_AB * lines[1].n + W.N_S + W.U_OMBOT] = 0.003 * (1.0 + rng.normal(0.0, 0.3))
            t += 1e-3
            W.advance_pair(F[0], I[0], F[1], I[1], t, 2)
            w = F[0][ws + j0[0]:ws + lines[0].n]
            stuck += int(np.sum(w == 0.0))
            sliding += int(np.sum(w != 0.0))
        assert stuck > 1000 and sliding > 1000, (stuck, sliding)
        runs.append(F)
    for m, j, a, b in zip(lines, j0, runs[0], runs[1], strict=True):
        g = W.geometry(m.I)
        cs = g[W.G_CS]
        diff = np.flatnonzero(a != b)
        skipped = [cs + row * m.n + c for row in range(SF.N_CS) for c in range(j)]
        allowed = set(skipped) | {g[W.G_CP] + SF.CP_MAP * m.n}
        assert set(diff.tolist()) <= allowed, sorted(set(diff.tolist()) - allowed)[:5]
        work_a, work_b = a[cs + SF.CS_FORCE * m.n], b[cs + SF.CS_FORCE * m.n]
        assert work_a > 0.0 and abs(work_a - work_b) <= 1e-12 * work_a


def test_plain_python_path_equals_the_compiled_path_with_the_wall_friction():
    """Both families of the J well with the wall friction, the faces sticking and sliding
    (a rotation from rest with a torque step and an axial speed step) and their speeds
    exchanged through the integer face map (string_stepper.face_map), run as plain Python
    (FMU_DRILL_NO_NUMBA=1) and compiled: every float of both lines bit for bit, but for the
    dissipated work of each line, a vectorised (reassociated) sum: to round-off."""
    from plain_python import plain_and_compiled

    code = ("import numpy as np\n"
            "from fmu_drill.numerics import string_friction as SF\n"
            "from fmu_drill.numerics.string_kernel import DrillStringModel\n"
            "from fmu_drill.numerics.string_wall import well_contact\n"
            "from fmu_drill.physics.string import load_string_preset\n"
            "p = load_string_preset('well-j-2500')\n"
            "s = DrillStringModel(p.string, dt=1e-3, friction=True)\n"
            "well_contact(p).apply(s)\n"
            "s.set_steady(0.0, 0.0, 0.0, 0.0)\n"
            "s.set_inputs(omega_top=2.0, torque_bottom=500.0, velocity_bottom=0.01)\n"
            "[s.advance(k * 1e-3) for k in range(1, 251)]\n"
            "w = s.torsion.cell_state[1]\n"  # (CS_FORCE: the faces' friction forces)
            "print(repr([float(x) for x in np.concatenate([s.torsion.F, s.axial.F])]))\n"
            "print(repr([s.friction_work, int(np.count_nonzero(s.torsion.cell_state[0])),\n"
            "            int(np.count_nonzero(w))]))\n"
            "def work_slot(m, o=0):\n"  # (cell_state is a view of F: CS_FORCE column 0)
            "    a = m.cell_state.__array_interface__['data'][0]\n"
            "    return o + (a - m.F.__array_interface__['data'][0]) // 8 + SF.CS_FORCE * m.n\n"
            "print(repr([work_slot(s.torsion), work_slot(s.axial, s.torsion.F.size)]))\n")
    out = plain_and_compiled(code)
    assert len(out[0][0]) == len(out[1][0]) > 2000
    slots = out[1][2]
    assert out[0][2] == slots
    plain, compiled = np.array(out[0][0]), np.array(out[1][0])
    for k in slots:  # the work: to round-off, and not trivially
        assert compiled[k] > 0.0 and abs(plain[k] - compiled[k]) <= 1e-13 * compiled[k]
    others = np.setdiff1d(np.arange(plain.size), slots)
    assert np.array_equal(plain[others], compiled[others])  # (bit for bit: no nan in F)
    assert out[0][1][1:] == out[1][1][1:]
    assert abs(out[0][1][0] - out[1][1][0]) <= 1e-13 * out[1][1][0]
    work, sliding, loaded = out[1][1]
    # not a trivial equality: the friction worked, some faces slide, more carry a force
    assert work > 0.0 and 0 < sliding < loaded


def test_sliding_windows_copied_back_equal_stepping_from_the_logical_layout():
    """A line's cells are two sliding windows, copied back to the logical slots every n steps
    (string_stepper): the J well with the wall friction (both families, faces sticking and
    sliding, the exchange after every step) stepped over 2.5 travel times of its torsional
    line (two copy-backs of each line) equals the same system with its layout made logical
    after every step (reading ``a``): every state bit for bit. A 0.4 s advance of the
    torsional line alone (its copy-backs inside one call) equals 400 advances of a step."""
    p = load_string_preset("well-j-2500")

    def model():
        s = DrillStringModel(p.string, dt=1e-3, friction=True)
        well_contact(p).apply(s)
        s.set_steady(0.0, 0.0, 0.0, 0.0)
        s.set_inputs(omega_top=2.0, torque_bottom=500.0, velocity_bottom=0.01)
        return s

    sliding, logical = model(), model()
    n = sliding.torsion.n
    seen = set()
    for k in range(1, int(2.5 * n) + 1):
        sliding.advance(k * 1e-3)
        seen.add(int(sliding.torsion.R[0]))
        logical.advance(k * 1e-3)
        for line in (logical.torsion, logical.axial):
            assert line.a is line.A and line.R[0] == 0  # (the logical slots, copied back)
    assert seen == set(range(n))  # the torsional windows slid through every offset
    for a, b in ((sliding.torsion, logical.torsion), (sliding.axial, logical.axial)):
        assert np.array_equal(a.get_state(), b.get_state())
    assert sliding.friction_work > 0.0
    j0 = int(sliding.torsion.cell_params[SF.CP_MAP, 0])  # the faces in contact: some stick
    assert 0 < np.count_nonzero(sliding.torsion.cell_state[SF.CS_W, j0:]) < n - j0
    one, many = sliding.torsion, logical.torsion  # one line alone: one call against many
    t0 = one.t
    one.advance(t0 + 0.4)
    for k in range(1, 401):
        many.advance(t0 + k * 1e-3)
    assert np.array_equal(one.get_state(), many.get_state())
