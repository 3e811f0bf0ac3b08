"""Describing function, harmonic balance and finite differences (paper 3.2.1, 3.2.2)."""

import math

import numpy as np
import pytest
from fmu_drill_analyzers import AxialProblem, analyze
from fmu_drill_analyzers.dfm import run_dfm
from fmu_drill_analyzers.fdm import fdm
from fmu_drill_analyzers.shooting import shoot
from scipy.optimize import brentq

from fmu_drill.physics.axial import AxialParams, MethodOptions


@pytest.fixture(scope="module")
def true_cycles():
    return {tau: shoot(AxialProblem(AxialParams(tau, 10.0, 1.0)), svd=False, floquet=False)
            for tau in (3.0, 4.5, 6.0, 8.0)}


def _first_harmonic_frequency(tau: float) -> float:
    """Smallest root of 1 - w^2 = cos(w tau) with sin(w tau) < 0 (docs/analyzers.md: the DFM's
    frequency, independent of the amplitude), bracketed on a grid and refined by Brent."""
    def f(w):
        return 1.0 - w * w - np.cos(w * tau)

    w = np.linspace(1e-3, 3.0, 30001)
    v = f(w)
    for i in np.nonzero(v[:-1] * v[1:] < 0)[0]:
        root = brentq(f, w[i], w[i + 1], xtol=1e-15)
        if math.sin(root * tau) < 0:
            return root
    raise AssertionError("no root")


# docs/analyzers.md, the DFM table: relative errors of omega, amplitude and mean of w2 against
# the true cycle (shooting), to the digits stated
DFM_ERRORS = {3.0: (0.060, 0.20, 0.26), 4.5: (0.083, 0.45, 0.61), 6.0: (0.077, 0.59, 0.75),
              8.0: (0.065, 0.70, 0.83)}


@pytest.mark.parametrize("tau", [3.0, 4.5, 6.0, 8.0])
def test_dfm_frequency_within_ten_percent_amplitude_and_mean_bad(true_cycles, tau):
    ref = true_cycles[tau]
    res = run_dfm(AxialProblem(AxialParams(tau, 10.0, 1.0)), 1, ref)
    assert res.converged
    # the frequency is the first-harmonic balance's, solved here on its own
    assert 2 * math.pi / res.period == pytest.approx(_first_harmonic_frequency(tau), rel=1e-12)
    err = res.diagnostics["relative_error"]
    assert err["omega"] < 0.10  # measured 6-8.3 %
    # the paper: amplitude and mean "badly estimated" (no stick phase in one harmonic)
    # (measured: amplitude 20-70 % off, mean 26-83 % off)
    assert err["amplitude_w2"] > 0.15 and err["mean_w2"] > 0.15
    w_true = 2 * math.pi / ref.period  # the true cycle's, from shooting
    assert abs(2 * math.pi / res.period - w_true) / w_true == pytest.approx(err["omega"],
                                                                            rel=1e-12)
    want = DFM_ERRORS[tau]
    got = (err["omega"], err["amplitude_w2"], err["mean_w2"])
    assert np.all(np.abs(np.subtract(got, want)) < (5e-4, 5e-3, 5e-3)), (got, want)


def test_dfm_says_when_it_finds_no_solution():
    res = run_dfm(AxialProblem(AxialParams(4.5, 1.0, 1.0)), 1)
    assert not res.converged and res.reason.startswith("no solution")


def test_dfm_without_constraint_reports_the_free_bias():
    res = run_dfm(AxialProblem(AxialParams(4.5, 10.0, 1.0), constraint=False), 1)
    assert not res.converged and "continuum" in res.reason


@pytest.fixture(scope="module")
def smooth_refs():
    p = AxialParams(4.5, 10.0, 1.0)
    return {eps: shoot(AxialProblem(p, MethodOptions("smooth", eps=eps)), svd=False,
                       floquet=False).period for eps in (10.0, 100.0)}


def test_fdm_converges_to_the_smoothed_cycle_second_order(smooth_refs):
    p = AxialParams(4.5, 10.0, 1.0)
    prob = AxialProblem(p, MethodOptions("smooth", eps=100.0))
    errs = []
    for n in (400, 800):
        res = fdm(prob, n)
        assert res.converged and res.diagnostics["rank_deficiency"] == 0
        errs.append(abs(res.period - smooth_refs[100.0]))
    # docs/analyzers.md: +6.3e-5, +1.6e-5 at N = 400, 800 (eps = 100)
    assert errs[0] < 7e-5 and errs[1] < 2e-5, errs
    assert 3.5 < errs[0] / errs[1] < 4.5  # trapezoidal rule: error / 4 per halving of h


def test_fdm_without_constraint_reports_the_singular_matrix():
    res = fdm(AxialProblem(AxialParams(4.5, 10.0, 1.0), MethodOptions("smooth", eps=100.0),
                           constraint=False), 400)
    d = res.diagnostics
    assert not res.converged
    # the sum of the w1 equations is an identity: sigma_min is round-off (2.7e-15 of 4.7)
    assert d["rank_deficiency"] == 1 and d["sigma_min"] < 1e-14 < 1.0 < d["sigma_max"]
    assert "singular" in res.reason and "rank deficiency 1" in res.reason


def test_fdm_approaches_filippov_as_eps_grows(smooth_refs):
    T_f = shoot(AxialProblem(AxialParams(4.5, 10.0, 1.0)), svd=False, floquet=False).period
    p = AxialParams(4.5, 10.0, 1.0)
    T = {eps: fdm(AxialProblem(p, MethodOptions("smooth", eps=eps)), 800).period
         for eps in (10.0, 100.0)}
    # docs/analyzers.md: 0.179 (eps 10) -> 0.046 (eps 100): the smoothing error falls like
    # eps^-0.6 (the FDM's own error at N = 800 is 1.4e-5, 1.6e-5)
    assert T_f - T[10.0] == pytest.approx(0.179, abs=1e-3)
    assert T_f - T[100.0] == pytest.approx(0.046, abs=1e-3)


def test_fdm_through_the_plugin_manager():
    res = analyze("fdm", AxialProblem(AxialParams(4.5, 10.0, 1.0),
                                      MethodOptions("smooth", eps=30.0)), n_nodes=300)
    assert res.converged and np.isfinite(res.period)
