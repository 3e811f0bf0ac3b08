"""Claims about the coupled model (8)-(11): scaling, steady state, linearization, frozen limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import find_peaks

from fmu_drill.errors import ParameterError
from fmu_drill.numerics import coupled_kernel as K
from fmu_drill.numerics.coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    IntegrationError,
    default_history,
    steady_history,
)
from fmu_drill.numerics.integrators import AxialIntegrator
from fmu_drill.physics.axial import AxialParams, MethodOptions
from fmu_drill.physics.coupled import (
    DimParams,
    SIParams,
    characteristic,
    characteristic_roots,
    load_preset,
)

AR = DimParams(n=4, psi=100.0, lambda_=1.0, beta=0.3, omega0=1.5, v0=1.0)


def test_si_to_dimensionless_matches_model_md_formulas():
    p = load_preset("field")
    d = p.to_dimensionless()
    ts = math.sqrt(p.I / p.C)
    L = 2 * p.C / (p.a ** 2 * p.eps)
    assert d.psi == pytest.approx(p.a * p.zeta * p.eps * p.I / (p.M * p.C), rel=1e-15)
    assert d.lambda_ == pytest.approx(p.a ** 2 * p.l * p.sigma / (2 * p.zeta * p.C), rel=1e-15)
    assert d.beta == pytest.approx(p.mu * p.gamma * p.zeta, rel=1e-15)
    assert d.omega0 == pytest.approx(p.Omega0 * ts, rel=1e-15)
    # steady drilling: W0 = n a zeta eps d0 + n a l sigma, V0 = d0 / t_n0
    V0 = (p.W0 - p.n * p.a * p.l * p.sigma) / (p.n * p.a * p.zeta * p.eps) * p.n * p.Omega0 / (
        2 * math.pi)
    assert d.v0 == pytest.approx(V0 * ts / L, rel=1e-14)
    # delta0 = v0 tau_n0 is the steady depth of cut over L*
    assert d.delta0 == pytest.approx(p.d0 / L, rel=1e-14)


def test_dimensionless_to_si_round_trip():
    base = load_preset("field")
    back = AR.to_si(base).to_dimensionless()
    for k in ("psi", "lambda_", "beta", "omega0", "v0"):
        assert getattr(back, k) == pytest.approx(getattr(AR, k), rel=1e-13)
    assert back.n == AR.n


@pytest.mark.parametrize("kw,name", [({"psi": -1.0}, "psi"), ({"omega0": 0.0}, "omega0"),
                                     ({"n": 0}, "n"), ({"v0": float("nan")}, "v0"),
                                     ({"lambda_": -0.1}, "lambda")])
def test_bad_dimensionless_parameters_name_the_parameter(kw, name):
    args = AR.to_dict() | kw
    with pytest.raises(ParameterError) as e:
        DimParams(**args)
    assert e.value.name == name


def test_weight_below_contact_force_is_rejected_with_the_bound():
    p = load_preset("field").to_dict() | {"W0": 1000.0}
    with pytest.raises(ParameterError, match="W0.*contact force"):
        SIParams(**p)


def test_steady_drilling_is_an_exact_solution():
    """Steady drilling (u = phi = 0, tau_n = tau_n0) has zero residual; with a stable set it
    stays steady, with an unstable one roundoff grows at most like the rightmost root."""
    it = CoupledIntegrator(AR, history=steady_history)
    assert abs(it.depth_offset) < 1e-14 and max(map(abs, it.acceleration)) < 1e-12
    it.advance(5.0)
    growth = math.exp(characteristic_roots(AR)[0].real * 5.0)
    assert np.abs(it.state[:4]).max() < 1e-13 * growth
    eq = load_preset("equilibrium")
    it = CoupledIntegrator(eq, history=steady_history)
    it.advance(200.0)
    assert np.abs(it.state[:4]).max() < 1e-13
    assert it.tau_n == pytest.approx(eq.tau_n0, abs=1e-12)
    assert len(it.recorded()[1]) == 0


def test_characteristic_equation_zero_root_and_axial_factor():
    # s = 0 is a root (the depth offset u -> u + c is neutral)
    assert abs(characteristic(0.0, AR)) == 0.0
    # without the delay coupling (v0/omega0 term) it factors into the torsional oscillator
    # s^2 + 1 and the frozen axial equation s^2 + n psi (1 - exp(-s tau_n0)) of MODEL.md 3
    rng = np.random.default_rng(1)
    for s in rng.normal(size=5) + 1j * rng.normal(size=5) * 10:
        e1 = 1 - np.exp(-s * AR.tau_n0)
        split = (s * s + 1) * (s * s + AR.n * AR.psi * e1)
        coupling = -s * s * AR.n * e1 * AR.v0 / AR.omega0
        assert characteristic(s, AR) == pytest.approx(split + coupling, rel=1e-12)
    # the rightmost roots are roots
    for r in characteristic_roots(AR)[:4]:
        assert abs(characteristic(r, AR)) < 1e-8 * abs(r) ** 4


@pytest.mark.parametrize("p,t_end", [
    (DimParams(n=1, psi=1.0, lambda_=1.0, beta=0.3, omega0=3.0, v0=1.0), 60.0),  # unstable
    (DimParams(n=1, psi=0.03, lambda_=1.0, beta=0.3, omega0=1.25, v0=0.1), 150.0),  # stable
])
def test_small_perturbations_grow_at_the_rate_of_the_rightmost_root(p, t_end):
    root = characteristic_roots(p)[0]
    it = CoupledIntegrator(p, history=default_history(p, 1e-7, 1e-7))
    it.advance(t_end)
    tr = it.trajectory()
    assert len(tr.events) == 0  # stays in the linear regime (V+, no switching)
    for sig in (tr.phip, tr.up):
        pk, _ = find_peaks(np.abs(sig))
        pk = pk[tr.t[pk] > t_end / 3]
        rate = np.polyfit(tr.t[pk], np.log(np.abs(sig[pk])), 1)[0]
        # peaks sampled on nodes (h = 0.02): the fitted rate is good to ~1e-3 absolute
        assert rate == pytest.approx(root.real, abs=2e-3)
    # oscillation frequency: mean spacing of peaks of |phi'| is pi / Im(s)
    pk, _ = find_peaks(tr.phip)
    pk = pk[tr.t[pk] > t_end / 3]
    assert 2 * math.pi / np.diff(tr.t[pk]).mean() == pytest.approx(root.imag, rel=2e-3)


def _frozen_pair(hb, t_bar=60.0):
    """Frozen coupled run and the axial integrator (27)-(28) on the same initial data."""
    p = AR
    sq = math.sqrt(p.n * p.psi)
    taub, vb = p.tau_n0 * sq, p.v0 / sq
    A, wb = 0.3 * vb, math.sqrt(2.0)
    ax = AxialIntegrator(AxialParams(taub, p.lambda_, vb), MethodOptions(h=hb),
                         history=lambda th: A * np.sin(wb * th))
    ax.advance(t_bar)

    def hist(s):
        s = np.asarray(s, float)
        return -A / wb * np.cos(wb * sq * s), sq * A * np.sin(wb * sq * s), 0 * s, 0 * s

    co = CoupledIntegrator(p, CoupledOptions(h=hb / sq, frozen=True), history=hist,
                           span=1.2 * p.tau_n0)
    co.advance(t_bar / sq)
    return sq, ax.trajectory(), co.trajectory()


def test_frozen_delay_reduces_to_the_axial_equation():
    """w1 = -(u - u~), w2 = u'/sqrt(n psi), tbar = tau sqrt(n psi) map (8) onto (27)-(28)."""
    errs = []
    for hb in (0.02, 0.01):
        sq, ax, co = _frozen_pair(hb)
        tb = co.t * sq
        w2 = co.up / sq
        late = co.t >= AR.tau_n0  # u~ from the recorded nodes (the history is not recorded)
        w1 = -(co.u[late] - co(co.t[late] - AR.tau_n0, "u"))
        assert len(co.events) == len(ax.events) > 4  # same switching sequence
        np.testing.assert_array_equal(co.events["mode_to"], ax.events["mode_to"])
        errs.append(max(np.abs(w2 - ax(tb)).max(), np.abs(w1 - ax(tb[late], 0)).max()))
    # both methods are fourth order: the difference shrinks ~16x per halving of h (measured
    # 1.06e-9 -> 6.9e-11, ratio 15.5, order 3.95); ratio > 12 asks for order > 3.58
    assert errs[0] < 1e-8 and errs[1] < errs[0] / 12


def test_no_root_of_the_delay_equation_is_a_clear_error():
    with pytest.raises(ParameterError, match="span"):
        CoupledIntegrator(AR, span=0.5 * AR.tau_n0)


def test_history_turning_backwards_is_rejected():
    def back(s):
        s = np.asarray(s, float)
        return 0 * s, 0 * s, -2 * AR.omega0 * s, -2 * AR.omega0 + 0 * s

    with pytest.raises(ParameterError, match="history"):
        CoupledIntegrator(AR, history=back)


def test_integration_error_type_is_runtime_error():
    assert issubclass(IntegrationError, RuntimeError)
    assert K.ST_NO_ROOT != K.ST_DONE
