"""Claims about the decoupled axial equation (27)-(28) (MODEL.md section 3, paper section 3)."""

import numpy as np
import pytest
from scipy.signal import argrelmax

from fmu_drill.numerics import axial_model as K
from fmu_drill.numerics.integrators import AxialIntegrator, simulate
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import (
    TAU_HOPF,
    AxialParams,
    MethodOptions,
    characteristic,
    characteristic_root,
    jacobians,
    param_vector,
)

PAPER = AxialParams(4.5, 10.0, 1.0)  # the paper's Figs 7-8 parameters


@pytest.fixture(scope="module")
def paper_periods():
    """Period at the paper's parameters for a sequence of halved steps."""
    hs = (0.04, 0.02, 0.01, 0.005, 0.0025)
    return hs, [measure(simulate(PAPER, MethodOptions(h=h), t_end=400)) for h in hs]


def test_filippov_integrator_keeps_order_four_across_events(paper_periods):
    # successive differences of the period shrink by 2^4 per halving of h (order 4), although
    # every cycle has four non-smooth events (entry into and exit from sliding)
    _, ms = paper_periods
    p = np.array([m.period for m in ms])
    w = np.array([m.w1_min for m in ms])
    for q in (p, w):
        d = np.abs(np.diff(q))
        orders = np.log2(d[:-1] / d[1:])
        assert np.all(np.abs(orders - 4.0) < 0.5), orders
    # README: the period 6.5904522261 with successive differences 3.0e-8, 1.9e-9, 1.3e-10,
    # 7.8e-12 for h = 0.04 ... 0.0025 (the two digits stated)
    np.testing.assert_allclose(np.abs(np.diff(p)), [3.0e-8, 1.9e-9, 1.3e-10, 7.8e-12], rtol=0.05)
    assert p[-1] == pytest.approx(6.5904522261, abs=1e-10)


def test_period_is_resolved_to_1e_9_at_the_default_step(paper_periods):
    hs, ms = paper_periods
    ref = ms[-1].period
    assert abs(ms[2].period - ref) < 1e-9  # h = 0.01
    assert ms[2].period_spread < 1e-10  # settled: equal periods over six cycles


def test_hopf_point_is_pi_over_sqrt2_with_frequency_sqrt2():
    s = characteristic_root(TAU_HOPF)
    assert abs(s.real) < 1e-12
    assert s.imag == pytest.approx(np.sqrt(2.0), abs=1e-12)
    assert 2 * np.pi / s.imag == pytest.approx(4.442883, abs=1e-6)
    d = 1e-5
    slope = (characteristic_root(TAU_HOPF + d).real - characteristic_root(TAU_HOPF - d).real) / (
        2 * d)
    assert slope == pytest.approx(4 / (8 + TAU_HOPF**2), rel=1e-6)
    assert slope == pytest.approx(0.3093, abs=1e-4)
    # s = 0 is always a root: the invariant I
    assert characteristic(0.0, 3.7) == 0


@pytest.mark.parametrize("tau", [1.6, 2.0, 2.4, 2.8])
def test_equilibrium_perturbations_grow_at_the_rate_of_the_characteristic_root(tau):
    # v0 = 1e3 keeps the perturbation (amplitude 100) far from Sigma: the linear regime
    s = characteristic_root(tau)
    tr = simulate(AxialParams(tau, 1.0, 1e3), MethodOptions(h=0.01), t_end=80)
    sel = tr.t > 20  # faster roots have died out
    t, w = tr.t[sel], tr.w2[sel]
    k = argrelmax(w)[0]
    rate = np.polyfit(t[k], np.log(w[k]), 1)[0]
    # node maxima are within h of the true maxima: rate error ~ 1e-4 over 60 time units
    assert rate == pytest.approx(s.real, abs=2e-4)
    assert (rate < 0) == (tau < TAU_HOPF)


@pytest.mark.parametrize(
    ("method", "params", "modes"),
    [("filippov", AxialParams(3.0, 2.0, 1.0), {K.VPLUS, K.VMINUS, K.SLIDE}),
     ("switch", AxialParams(3.0, 2.0, 1.0), {K.VPLUS, K.VMINUS, K.STICK, K.BANDUP, K.BANDDOWN}),
     ("smooth", AxialParams(4.5, 10.0, 1.0), {K.SMOOTH})])
def test_invariant_is_conserved_to_round_off_in_every_mode(method, params, modes):
    # explicit initial data: I0 = w1(0) + int_{-tau}^0 w2 in closed form (not the integrator's)
    c = 0.3
    hist = lambda th: c * np.sin(2 * np.pi * th / params.tau) + 0.05  # noqa: E731
    w1_0 = -0.2
    I0 = w1_0 + 0.05 * params.tau
    integ = AxialIntegrator(params, MethodOptions(method=method, eps=300.0), history=hist,
                            w1_0=w1_0)
    integ.advance(150.0)
    tr = integ.trajectory()
    assert modes <= set(tr.mode.tolist()) and integ.bounded
    # ~1.5e4 steps on O(1) numbers: the drift is a random walk of ulps (README: "about
    # 1e-13"; measured at most 5e-14, 8e-14, 2.4e-13 for Filippov, switch, smooth)
    assert np.abs(tr.invariant() - I0).max() < 5e-13
    assert abs(integ.invariant() - I0) < 5e-13


def test_cycles_with_different_invariant_have_equal_periods_and_different_amplitudes():
    # the continuum of limit cycles indexed by I (paper Fig 7, MODEL.md section 3)
    res = []
    for I in (0.0, 0.8, -1.5):
        res.append(measure(simulate(PAPER, MethodOptions(), t_end=400, invariant=I)))
    periods = [m.period for m in res]
    assert np.ptp(periods) < 1e-8
    w1_mins = [m.w1_min for m in res]
    assert min(abs(a - b) for i, a in enumerate(w1_mins) for b in w1_mins[i + 1:]) > 0.1


def test_constraint_34_makes_different_histories_reach_one_cycle():
    histories = [None, lambda th: 0.3 * np.cos(2 * np.pi * th / 4.5),
                 np.linspace(0.0, 0.5, 40), lambda th: 0.05 + 0.0 * th]
    ms = [measure(simulate(PAPER, MethodOptions(), t_end=400, history=h)) for h in histories]
    for m in ms[1:]:
        assert m.period == pytest.approx(ms[0].period, abs=1e-9)
        assert m.w1_min == pytest.approx(ms[0].w1_min, abs=1e-8)
        assert m.w2_max == pytest.approx(ms[0].w2_max, abs=1e-8)


def test_scaling_symmetry_maps_solutions_to_solutions():
    c = 3.7
    phi = lambda th: 0.2 * np.sin(1.3 * th) + 0.05  # noqa: E731
    a = simulate(PAPER, MethodOptions(), t_end=100, history=phi)
    b = simulate(PAPER.scaled(c), MethodOptions(), t_end=100, history=lambda th: c * phi(th))
    s = np.linspace(0, 100, 2001)
    # event times agree to the location tolerance (1e-13 relative): states to ~1e-10
    assert np.abs(c * a(s, 0) - b(s, 0)).max() < 1e-9 * c
    assert np.abs(c * a(s, 1) - b(s, 1)).max() < 1e-9 * c
    assert np.allclose(a.events["t"], b.events["t"], atol=1e-10)


def test_switch_model_converges_to_filippov_as_the_band_shrinks(paper_periods):
    _, ms = paper_periods
    ref = ms[-1]
    errs, period_errs = [], []
    for eta in (1e-2, 1e-3, 1e-4):
        m = measure(simulate(PAPER, MethodOptions(method="switch", eta=eta, tau_s=eta),
                             t_end=400))
        period_errs.append(abs(m.period - ref.period))
        errs.append(max(period_errs[-1], abs(m.w1_min - ref.w1_min)))
    # measured 5.5e-5, 5.6e-7, 6.6e-9 (w1_min; the period 2.6e-5, 2.6e-7, 2.7e-9): second
    # order in the band width; README: the period 2.6e-7 off at eta = 1e-3
    assert errs[0] / errs[1] > 50 and errs[1] / errs[2] > 50, errs
    assert period_errs[1] < 3e-7, period_errs


def test_arctan_smoothing_converges_to_filippov_as_eps_grows(paper_periods):
    _, ms = paper_periods
    ref = ms[-1]
    errs = [abs(measure(simulate(PAPER, MethodOptions(method="smooth", eps=eps),
                                 t_end=150)).period - ref.period) for eps in (1e2, 1e3, 3e3)]
    assert errs[0] > errs[1] > errs[2]
    # the smoothed sliding layer has width ~ 1/eps; the period error falls like eps^-p with
    # p measured ~0.65 here (5e-2 at eps = 100, 5e-3 at eps = 3000)
    p = np.log(errs[0] / errs[2]) / np.log(30.0)
    assert 0.5 < p < 1.0
    assert errs[2] < 6e-3


def test_growth_without_bound_beyond_the_threshold_is_reported_not_overflowed():
    integ = AxialIntegrator(AxialParams(3.0, 1.0, 1.0))
    integ.advance(400.0)
    assert integ.status == K.ST_UNBOUNDED and not integ.bounded
    assert integ.t < 400.0
    m = measure(integ.trajectory())
    assert not m.bounded
    assert np.all(np.isfinite(integ.trajectory().y))
    # below the threshold the same lambda = 10 cycle stays bounded
    assert measure(simulate(AxialParams(10.0, 10.0, 1.0), t_end=600)).bounded


def test_exported_jacobians_match_finite_differences_of_the_vector_field():
    p, o = AxialParams(3.0, 2.0, 1.0), MethodOptions(method="smooth", eps=50.0)
    P = param_vector(p, o)
    x, xd = np.array([-0.4, -0.98]), np.array([0.1, 0.3])
    for mode in (K.VPLUS, K.VMINUS, K.SLIDE, K.STICK, K.SMOOTH):
        A, B = jacobians([mode], [x[1]], p, o)
        d = 1e-7
        for j in range(2):
            e = np.zeros(2)
            e[j] = d
            fa = (np.array(K.field(mode, *(x + e), xd[1], P))
                  - np.array(K.field(mode, *(x - e), xd[1], P))) / (2 * d)
            fb = (np.array(K.field(mode, *x, (xd + e)[1], P))
                  - np.array(K.field(mode, *x, (xd - e)[1], P))) / (2 * d)
            assert np.allclose(A[0][:, j], fa, atol=1e-6)
            assert np.allclose(B[0][:, j], fb, atol=1e-6)


def test_saltation_matrices_are_the_textbook_jump_of_the_sensitivity():
    # S = I + (f+ - f-) n^T / (n^T f-) with the surface normal n of each event (Leine and
    # Nijmeijer), written here entry by entry from the two fields, instead of checking
    # S f- = f+ (which every rank-one update of that form satisfies by construction)
    p, o = AxialParams(3.0, 2.0, 1.0), MethodOptions()
    tr = simulate(p, o, t_end=60)
    S = tr.saltation_matrices()
    P = param_vector(p, o)
    kinds = set()
    for e, s in zip(tr.events, S, strict=True):
        a, b = int(e["mode_from"]), int(e["mode_to"])
        fm = np.array(K.field(a, e["w1"], e["w2"], e["w2_delayed"], P))
        fp = np.array(K.field(b, e["w1"], e["w2"], e["w2_delayed"], P))
        kinds.add((a, b))
        if a == K.SLIDE:  # leaving sliding at w1 = 0 (n = (1, 0)): the field is continuous
            assert np.allclose(fm, fp, atol=1e-12) and np.allclose(s, np.eye(2), atol=1e-12)
        else:  # crossing or reaching Sigma = {w2 = -v0}, n = (0, 1)
            want = np.array([[1.0, (fp[0] - fm[0]) / fm[1]], [0.0, fp[1] / fm[1]]])
            assert np.allclose(s, want, rtol=1e-12, atol=1e-12), (a, b, s, want)
            if b == K.SLIDE:  # reaching sliding annihilates w2 perturbations
                assert s[1, 1] == 0.0 and abs(s[0, 1]) < 1e-12
    assert {(K.VPLUS, K.VMINUS), (K.VMINUS, K.SLIDE), (K.SLIDE, K.VPLUS)} <= kinds
