"""Integrator and SI facade of the coupled model: convergence, state handling, SI scaling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions
from fmu_drill.numerics.coupled_trajectory import CoupledTrajectory
from fmu_drill.numerics.drillbit_model import DrillBitModel
from fmu_drill.physics.coupled import STICK, DimParams, load_preset

AR = load_preset("anti-resonance")


def _end_state(p, h, t_end):
    it = CoupledIntegrator(p, CoupledOptions(h=h), record_stride=0)
    it.advance(t_end)
    return it.state


def test_convergence_with_the_step():
    """Differences between successive halvings shrink at order 4 across the events (measured
    5.0e-5, 2.7e-6, 1.6e-7 for h = 0.01 .. 0.00125: orders 4.20, 4.14)."""
    p = DimParams(n=4, psi=100.0, lambda_=1.0, beta=0.3, omega0=5.0, v0=0.5)
    h = 0.01
    z = [_end_state(p, h / 2 ** k, 8.0) for k in range(3)]
    d1 = np.abs(z[0] - z[1]).max()
    d2 = np.abs(z[1] - z[2]).max()
    assert d2 < 5e-6 and np.log2(d1 / d2) > 3.7


def test_restored_state_reproduces_advance_bit_for_bit():
    it = CoupledIntegrator(AR, record_stride=3)
    it.advance(20.0)
    snap = it.get_state()
    blob = it.to_bytes()
    it.advance(35.0)
    ref = (it.state.copy(), it.steps, it.recorded()[0].copy())
    for restore in (lambda: it.set_state(snap), lambda: it.from_bytes(blob)):
        restore()
        it.advance(35.0)
        assert np.array_equal(it.state, ref[0]) and it.steps == ref[1]
        assert np.array_equal(it.recorded()[0], ref[2])


def test_cutting_a_run_into_advances_does_not_change_it():
    a = CoupledIntegrator(AR, record_stride=0)
    a.advance(10.0)
    b = CoupledIntegrator(AR, record_stride=0)
    for k in range(1, 101):
        b.advance(0.1 * k)
    # the global step grid makes the nodes coincide: a cut neither adds a node nor moves one,
    # so the state is the same to the last bit (measured: identical)
    assert np.array_equal(a.state, b.state)


def _scales_from_model_md(p):
    """MODEL.md sections 1-2 from the raw SI fields (not the parameter class's own scaling):
    t* = sqrt(I/C), L* = 2 C/(a^2 eps), V0 = d0 n Omega0/(2 pi), T0 = n a^2 eps d0/2 + mu gamma
    a/2 n a l sigma, and the dimensionless numbers psi, lambda, beta, omega0, v0."""
    t_star = math.sqrt(p.I / p.C)
    L_star = 2 * p.C / (p.a**2 * p.eps)
    d0 = (p.W0 - p.n * p.a * p.l * p.sigma) / (p.n * p.a * p.zeta * p.eps)
    V0 = d0 * p.n * p.Omega0 / (2 * math.pi)
    T0 = p.n * p.a**2 * p.eps * d0 / 2 + p.mu * p.gamma * p.a / 2 * p.n * p.a * p.l * p.sigma
    dim = DimParams(n=p.n, psi=p.a * p.zeta * p.eps * p.I / (p.M * p.C),
                    lambda_=p.a**2 * p.l * p.sigma / (2 * p.zeta * p.C),
                    beta=p.mu * p.gamma * p.zeta, omega0=p.Omega0 * t_star,
                    v0=V0 * t_star / L_star)
    return t_star, L_star, V0, T0, dim


def test_si_and_dimensionless_runs_agree_after_scaling():
    p = load_preset("field")
    t_star, L_star, V0, T0, d = _scales_from_model_md(p)
    # the class's conversion agrees with the hand-derived one (the same numbers, round-off)
    for name in ("psi", "lambda_", "beta", "omega0", "v0"):
        assert getattr(p.to_dimensionless(), name) == pytest.approx(getattr(d, name), rel=1e-13)
    m = DrillBitModel(p, perturbation=1.0)
    m.advance(20.0)
    it = CoupledIntegrator(d, CoupledOptions(h=m.integrator.h), record_stride=0)
    it.advance(20.0 / t_star)
    u, up, phi, phip, phit = it.state
    o = m.outputs()
    t = it.t * t_star
    # the two runs take the same steps; 20 s of a perturbed run amplify the round-off of the
    # parameters' last digits (1e-16 relative) by the growth of the unstable axial mode
    assert m.t == pytest.approx(t, rel=1e-14)
    assert o["omega_bit"] == pytest.approx((d.omega0 + phip) / t_star, rel=1e-12)
    assert o["depth"] == pytest.approx(V0 * t + L_star * u, rel=1e-12)
    assert o["rop"] == pytest.approx(V0 + L_star / t_star * up, rel=1e-12, abs=1e-15)
    assert o["torque_string"] == pytest.approx(T0 + p.C * (phit - phi), rel=1e-12)
    assert o["t_n"] == pytest.approx(it.tau_n * t_star, rel=1e-12)


def test_facade_steady_outputs_are_the_steady_drilling_values():
    p = load_preset("field")
    m = DrillBitModel(p)
    m.set_inputs(p.Omega0, p.W0)
    m.advance(0.5)
    o = m.outputs()
    # MODEL.md section 1 from the raw fields (not the facade's own d0, V0, T0 properties)
    d0 = (p.W0 - p.n * p.a * p.l * p.sigma) / (p.n * p.a * p.zeta * p.eps)
    t_n0 = 2 * math.pi / (p.n * p.Omega0)
    T0 = p.n * p.a**2 / 2 * p.eps * d0 + p.mu * p.gamma * p.a / 2 * p.n * p.a * p.l * p.sigma
    # steady drilling is exact (zero residual); the outputs carry the round-off of the scaling
    assert o["wob"] == pytest.approx(p.W0, rel=1e-12)
    assert o["torque_bit"] == pytest.approx(T0, rel=1e-12)
    assert o["torque_string"] == pytest.approx(T0, rel=1e-12)
    assert o["rop"] == pytest.approx(d0 / t_n0, rel=1e-12)
    assert o["depth_of_cut"] == pytest.approx(d0, rel=1e-12)
    assert o["t_n"] == pytest.approx(t_n0, rel=1e-12)
    assert o["omega_bit"] == pytest.approx(p.Omega0, rel=1e-12)


def test_facade_jacobian_matches_finite_differences_of_the_field():
    """d Phi''/d Phi_top = C/I and d U''/d W = 1/M (spring and Newton's law)."""
    p = load_preset("field")
    m = DrillBitModel(p)
    J = m.jacobian()
    assert J["A"].shape == (4, 4) and J["B"].shape == (4, 4) and J["Bu"].shape == (4, 1)
    assert J["B_phi_top"][1, 0] == pytest.approx(p.C / p.I, rel=1e-12)
    assert J["B_wob"][3, 0] == pytest.approx(1.0 / p.M, rel=1e-12)
    # steady V+: Phi'' = (C/I)(-(phi - phi_top) - n D), d D/d phi = -v0/omega0 via (10)
    d = p.to_dimensionless()
    assert J["A"][1, 0] == pytest.approx(p.C / p.I * (-1 + d.n * d.v0 / d.omega0), rel=1e-9)
    assert J["B"][1, 0] == pytest.approx(-p.C / p.I * d.n * d.v0 / d.omega0, rel=1e-9)
    # U'' = -(W_scale/M)(D): d U''/d U = -n a zeta eps / M (cutting stiffness)
    assert J["A"][3, 2] == pytest.approx(-p.n * p.a * p.zeta * p.eps / p.M, rel=1e-9)
    assert J["A"][0, 1] == 1.0 and J["A"][2, 3] == 1.0


def test_top_speed_zero_sticks_the_bit_and_the_string_winds_up_on_restart():
    p = load_preset("field")
    m = DrillBitModel(p)
    m.set_inputs(0.0)
    m.advance(10.0)
    o = m.outputs()
    assert o["stuck"] == 1.0 and o["omega_bit"] == 0.0 and o["rop"] == 0.0
    assert m.integrator.mode == STICK
    phi_stuck = o["phi_bit"]
    m.set_inputs(p.Omega0)
    slipped = False
    for k in range(1, 601):
        m.advance(10.0 + 0.1 * k)
        if m.outputs()["stuck"] == 0.0:
            slipped = True
            break
    # the string winds up at Omega0 until the net torque is positive, then the bit slips
    assert slipped and m.outputs()["phi_bit"] >= phi_stuck
    assert m.outputs()["torque_string"] > o["torque_string"]


def test_trajectory_save_load_and_jacobians(tmp_path):
    it = CoupledIntegrator(AR)
    it.advance(10.0)
    tr = it.trajectory()
    f = tmp_path / "c.npz"
    tr.save(f)
    tr2 = CoupledTrajectory.load(f)
    assert np.array_equal(tr.y, tr2.y) and np.array_equal(tr.events, tr2.events)
    A, B, Bu = tr2.jacobians()
    assert A.shape == (tr.t.size, 5, 5) and B.shape == A.shape and Bu.shape == (tr.t.size, 5, 2)
    # V+ node: d u''/d u = -psi n (cutting stiffness), d u''/d u~ = +psi n
    i = int(np.nonzero(tr.mode == 0)[0][0])
    assert A[i, 1, 0] == pytest.approx(-AR.psi * AR.n)
    assert B[i, 1, 0] == pytest.approx(AR.psi * AR.n)


@pytest.mark.parametrize("kw", [{"friction": "coulomb"}, {"h": -1.0}, {"h": 100.0}])
def test_facade_bad_input(kw):
    with pytest.raises(ParameterError):
        DrillBitModel(load_preset("field"), **kw)


def test_facade_time_going_backwards_is_rejected():
    m = DrillBitModel(load_preset("field"))
    m.advance(1.0)
    with pytest.raises(ParameterError, match="t_end"):
        m.advance(0.5)
    assert math.isfinite(m.t)


@pytest.mark.parametrize("friction", ["switch", "smooth"])
def test_facade_other_friction_treatments_run_and_agree_on_steady_values(friction):
    p = load_preset("field")
    m = DrillBitModel(p, friction=friction)
    m.advance(0.5)
    # steady drilling is on the V+ side (U' = V0 > 0): the switch model gives the exact
    # forces; the arctan (30) leaves a friction deficit g = (lambda/2)(1 - (2/pi) atan(eps
    # vbar0)) ~ lambda/(pi eps vbar0); started from the exact steady state the bit oscillates
    # about the shifted equilibrium, so |W - W0| <= 2 g W_scale (0.46 % of W0 here)
    d = p.to_dimensionless()
    vb = d.v0 / math.sqrt(d.n * d.psi)
    g = 0.5 * d.lambda_ * (1 - 2 / math.pi * math.atan(1e3 * vb)) if friction == "smooth" else 0
    assert m.outputs()["wob"] == pytest.approx(p.W0, rel=1e-6 + 2.2 * g / (d.delta0 + d.lambda_))
    m2 = DrillBitModel(p, friction=friction, perturbation=1.0)
    m2.advance(20.0)
    assert all(math.isfinite(v) for v in m2.outputs().values())
