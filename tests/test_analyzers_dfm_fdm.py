"""Describing function, harmonic balance and finite differences (paper 3.2.1, 3.2.2)."""

import numpy as np
import pytest
from fmu_drill_analyzers import AxialProblem, analyze
from fmu_drill_analyzers.dfm import cycle_measures, run_dfm
from fmu_drill_analyzers.fdm import fdm
from fmu_drill_analyzers.shooting import shoot

from fmu_drill.physics.axial import AxialParams, MethodOptions


@pytest.fixture(scope="module")
def true_cycles():
    return {tau: shoot(AxialProblem(AxialParams(tau, 10.0, 1.0)), svd=False, floquet=False)
            for tau in (3.0, 4.5, 6.0, 8.0)}


@pytest.mark.parametrize("tau", [3.0, 4.5, 6.0, 8.0])
def test_dfm_frequency_within_ten_percent_amplitude_and_mean_bad(true_cycles, tau):
    ref = true_cycles[tau]
    res = run_dfm(AxialProblem(AxialParams(tau, 10.0, 1.0)), 1, ref)
    assert res.converged
    err = res.diagnostics["relative_error"]
    assert err["omega"] < 0.10  # measured 6-8.3 %
    # the paper: amplitude and mean "badly estimated" (no stick phase in one harmonic)
    # (measured: amplitude 20-70 % off, mean 26-83 % off)
    assert err["amplitude_w2"] > 0.15 and err["mean_w2"] > 0.15
    w_true, w_dfm = 2 * np.pi / ref.period, 2 * np.pi / res.period
    assert err["omega"] == pytest.approx(abs(w_dfm - w_true) / w_true, rel=1e-12)
    assert cycle_measures(ref)["period"] == ref.period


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
    assert errs[1] < 1e-4 * smooth_refs[100.0]
    assert 3.0 < errs[0] / errs[1] < 5.0  # trapezoidal rule: error / 4 per halving of h


def test_fdm_without_constraint_reports_the_singular_matrix():
    res = fdm(AxialProblem(AxialParams(4.5, 10.0, 1.0), MethodOptions("smooth", eps=100.0),
                           constraint=False), 400)
    d = res.diagnostics
    assert not res.converged
    assert d["rank_deficiency"] == 1 and d["sigma_min"] < 1e-12 * d["sigma_max"]
    assert "singular" in res.reason and "rank deficiency 1" in res.reason


def test_fdm_approaches_filippov_as_eps_grows(smooth_refs):
    T_f = shoot(AxialProblem(AxialParams(4.5, 10.0, 1.0)), svd=False, floquet=False).period
    p = AxialParams(4.5, 10.0, 1.0)
    T = {eps: fdm(AxialProblem(p, MethodOptions("smooth", eps=eps)), 800).period
         for eps in (10.0, 100.0)}
    # measured 0.179 (eps 10) -> 0.046 (eps 100): the smoothing error falls like eps^-0.6
    assert abs(T[100.0] - T_f) < 0.5 * abs(T[10.0] - T_f)
    assert T[10.0] < T[100.0] < T_f


def test_fdm_through_the_plugin_manager():
    res = analyze("fdm", AxialProblem(AxialParams(4.5, 10.0, 1.0),
                                      MethodOptions("smooth", eps=30.0)), n_nodes=300)
    assert res.converged and np.isfinite(res.period)
