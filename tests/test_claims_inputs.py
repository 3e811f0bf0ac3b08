"""The inputs of the SI facade and of the DrillBit FMU: the input Jacobian Bu_ext against finite
differences of the actual flow map, and the weight-on-bit input against steady drilling
(MODEL.md section 1: W0 = n a zeta eps d0 + n a l sigma fixes V0 from the weight and speed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_fmu_build import built_fmus

from fmu_drill.numerics.drillbit_model import DrillBitModel
from fmu_drill.physics.coupled import load_preset


def _ext(m: DrillBitModel) -> np.ndarray:
    o = m.outputs()
    return np.array([o["phi_bit"], o["omega_bit"], o["depth"], o["rop"], o["phi_top"]])


@pytest.mark.parametrize("t", [1.0, 3.7, 8.2])
def test_input_jacobian_bu_ext_matches_finite_differences_of_the_flow(t):
    """x_ext(t + dt) under inputs u +- du from one saved state: d x_ext/d u = Bu dt + A Bu
    dt^2/2 + A^2 Bu dt^3/6 + O(dt^4) over one internal step dt (the 4-state "Bu" is zero by
    construction; the extended one carries d Phi_top'/d Omega_top = 1 and d U''/d W = 1/M)."""
    p = load_preset("field")
    m = DrillBitModel(p, perturbation=1.0)
    m.advance(t)
    while m.integrator.mode != 0:  # a V+ node: the weight acts through the contact
        m.advance(m.t + 10 * m.h)
    J = m.jacobian()
    Bu, A = J["Bu_ext"], J["A_ext"]
    s0, t0, dt = m.get_state(), m.t, m.h
    ins = (p.Omega0, p.W0)
    for j, du in ((0, 1e-4), (1, 1.0)):
        cols = []
        for sgn in (1.0, -1.0):
            m.set_state(s0)
            u = list(ins)
            u[j] += sgn * du
            m.set_inputs(*u)
            m.advance(t0 + dt)
            cols.append(_ext(m))
        fd = (cols[0] - cols[1]) / (2 * du)
        b = Bu[:, j]
        model = b * dt + A @ b * dt**2 / 2 + A @ A @ b * dt**3 / 6
        scale = np.abs(model).max()
        # the flow is affine in the held inputs within a mode: the residual is the next Taylor
        # term: measured residual 7.2e-6 (W) and 3e-8 (Omega_top) of the scale. Before the fix of
        # CoupledIntegrator.set_weight the first RK4 stage used the node's derivative of the
        # old weight: 6.6e-2 off (the gain of the first step after a weight change was 0.934)
        assert np.abs(fd - model).max() < 3e-5 * scale, (j, fd, model)
    m.set_state(s0)
    assert Bu[4, 0] == 1.0 and Bu[3, 1] == pytest.approx(1 / p.M, rel=1e-12)
    assert np.all(J["Bu"] == 0.0)


def _stable_si():
    """The equilibrium preset (linearly stable, rightmost root -0.056) on the field bit, rock
    and string, with a 20x lighter BHA inertia (so that the mass stays in the FMU's range)."""
    from fmu_drill.physics.coupled import SIParams

    base = load_preset("field")
    base = SIParams(**(base.to_dict() | {"I": base.I / 20}))
    return load_preset("equilibrium").to_si(base)


def _steady_rop(s, W: float) -> float:
    """V of steady drilling at weight W and speed Omega0, from MODEL.md section 1."""
    d = (W - s.n * s.a * s.l * s.sigma) / (s.n * s.a * s.zeta * s.eps)
    return d * s.n * s.Omega0 / (2 * math.pi)


def test_weight_on_bit_input_changes_rop_as_steady_drilling_predicts():
    s = _stable_si()
    ts = math.sqrt(s.I / s.C)
    m = DrillBitModel(s)
    W1 = 1.05 * s.W0
    m.set_inputs(s.Omega0, W1)
    m.advance(400.0 * ts)  # transient decays like exp(-0.056 t/t*): 2e-10 of the 5 % step
    o = m.outputs()
    assert o["rop"] == pytest.approx(_steady_rop(s, W1), rel=1e-8)
    assert o["wob"] == pytest.approx(W1, rel=1e-8)
    assert o["rop"] / _steady_rop(s, s.W0) > 1.05  # more weight, deeper cut, faster


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def test_fmu_weight_on_bit_input_changes_rop_as_steady_drilling_predicts(fmus):
    from fmu_drill.cosim.master import FmuSpec, Master
    from fmu_drill.cosim.system import SI_NAMES

    s = _stable_si()
    ts = math.sqrt(s.I / s.C)
    W1 = 0.95 * s.W0
    start = {k: getattr(s, k) for k in SI_NAMES}
    start.update(omega_top=s.Omega0, wob_from_input=True, wob_in=W1)
    with Master([FmuSpec("drillbit", fmus["DrillBit"], start)], [],
                record=["drillbit.rop", "drillbit.wob"]) as m:
        r = m.run(400.0 * ts, 20 * 0.02 * ts)
    assert r["drillbit.rop"][-1] == pytest.approx(_steady_rop(s, W1), rel=1e-8)
    assert r["drillbit.wob"][-1] == pytest.approx(W1, rel=1e-8)
