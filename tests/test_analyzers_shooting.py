"""Shooting and Floquet multipliers: the claims of the paper's section 3.2.3 and 3.3."""

import math

import numpy as np
import pytest
from fmu_drill_analyzers import AxialProblem
from fmu_drill_analyzers.floquet import floquet_from_trajectory, monodromy_finite_difference
from fmu_drill_analyzers.shooting import shoot, simulate_guess
from fmu_drill_analyzers.variational import constrained

from fmu_drill.numerics.integrators import simulate
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import TAU_HOPF, AxialParams, MethodOptions


@pytest.fixture(scope="module")
def paper():
    p = AxialParams(4.5, 10.0, 1.0)
    return {c: shoot(AxialProblem(p, constraint=c)) for c in (True, False)}


@pytest.mark.parametrize("tau", [3.0, 4.5, 7.0])
def test_shooting_period_equals_long_simulation(tau):
    p = AxialParams(tau, 10.0, 1.0)
    res = shoot(AxialProblem(p), svd=False, floquet=False)
    ms = measure(simulate(p, MethodOptions(), t_end=40 * (tau + 2.1)))
    assert res.converged and res.diagnostics["residual_norm"] < 1e-10
    # both are 4th order at h = 0.01 on the same step grid: measured 9.4e-14, 3.6e-13,
    # 9.9e-13 relative (tau 4.5, 7, 3; README: 5e-13 at tau = 4.5)
    assert abs(res.period - ms.period) < (5e-13 if tau == 4.5 else 2e-12) * ms.period


def test_one_multiplier_at_one_with_constraint(paper):
    # README and docs/analyzers.md: exactly one multiplier at 1 (to 3e-12), the next 0.108 and
    # all the others below 1e-3 (the paper's Fig 8). The trivial one is exact in the scheme
    # (the time shift); 0.1079 is checked against finite differences of the history map in
    # test_variational_monodromy_agrees_with_finite_differences_of_the_history_map
    mu = paper[True].multipliers
    near = np.abs(mu - 1.0) < 1e-6
    assert near.sum() == 1 and abs(mu[near][0] - 1.0) < 1e-11  # measured 3.3e-12
    rest = np.sort(np.abs(mu[~near]))[::-1]
    assert rest[0] == pytest.approx(0.108, abs=5e-4)  # 0.10791
    assert np.all(rest[1:] < 1e-3)  # entering sliding kills w2 perturbations


def test_two_multipliers_at_one_and_singular_newton_without_constraint(paper):
    free, con = paper[False], paper[True]
    assert free.converged
    assert free.trivial_multipliers() == 2
    d = free.diagnostics
    # docs/analyzers.md: sigma_min 3e-12 of 38 (measured 2.3e-12 of 37.7); the second unit
    # multiplier (the invariant I) exact to 2e-11 (measured 2.1e-11)
    assert d["rank_deficiency"] == 1 and d["sigma_min"] < 1e-11 and d["sigma_max"] > 30
    assert np.sort(np.abs(free.multipliers - 1.0))[1] < 5e-11
    c = con.diagnostics
    # with (34): regular, sigma_min 0.06 of 37
    assert c["rank_deficiency"] == 0 and c["sigma_min"] > 1e-3 * c["sigma_max"]
    # same period along the continuum
    assert abs(free.period - con.period) < 1e-9 * con.period


def test_trajectory_multipliers_agree_with_shooting(paper):
    p = AxialParams(4.5, 10.0, 1.0)
    tr = simulate(p, MethodOptions(), t_end=200)
    fl = floquet_from_trajectory(tr, constraint=True)
    assert fl.converged and fl.trivial_multipliers() == 1
    mu_s, mu_t = paper[True].multipliers, fl.multipliers
    # the same variational scheme on the trajectory's own nodes: measured 7e-11, 8e-11
    assert abs(mu_t[0] - mu_s[0]) < 1e-9 and abs(mu_t[1] - mu_s[1]) < 1e-9
    assert floquet_from_trajectory(tr, constraint=False).trivial_multipliers() == 2


def test_variational_monodromy_agrees_with_finite_differences_of_the_history_map():
    p = AxialParams(4.5, 10.0, 1.0)
    m = 225
    prob = AxialProblem(p, MethodOptions(h=0.02), constraint=False)
    res = shoot(AxialProblem(p, MethodOptions(h=0.02)), m=m, svd=False)
    assert res.converged
    from fmu_drill_analyzers.shooting import run_orbit as _run
    from fmu_drill_analyzers.variational import monodromy

    th = -p.tau + p.tau / m * np.arange(m + 1)
    y = np.interp(np.mod(th, res.period), res.orbit_t, res.orbit_w2)
    b = np.array(res.diagnostics["history_breaks"])
    orbit = _run(prob, y, res.orbit_w1[0], res.period, b)
    Mv = monodromy(orbit, 0.0, res.period, m, b)["M"]
    Mf = monodromy_finite_difference(prob, y, res.orbit_w1[0], res.period, b)
    ev = [np.sort(np.abs(np.linalg.eigvals(M)))[::-1][:3] for M in (Mv, Mf)]
    # the routes differ by the RK4 error of the variational equation and O(delta^2) of the
    # central differences; the dominant multipliers (1, 1, 0.1079) agree to 1e-6
    assert np.allclose(ev[0], ev[1], atol=1e-6)
    assert np.linalg.norm(Mv - Mf) < 1e-4 * np.linalg.norm(Mf)


def test_continuum_member_depends_on_initial_data():
    p = AxialParams(4.5, 10.0, 1.0)
    out = []
    for w1_0 in (0.5, 3.0):
        prob = AxialProblem(p, constraint=False)
        res = shoot(prob, simulate_guess(prob, w1_0=w1_0), svd=False, floquet=False)
        out.append(res)
    assert abs(out[0].period - out[1].period) < 1e-9 * out[0].period
    assert out[1].extrema()["w2_max"] - out[0].extrema()["w2_max"] > 1.0


def test_switch_model_regularizes_and_matches_filippov(paper):
    p = AxialParams(4.5, 10.0, 1.0)
    res = shoot(AxialProblem(p, MethodOptions("switch", eta=1e-4, tau_s=1e-3)), svd=False)
    assert res.converged
    # one multiplier at 1, to 1.2e-5 only: the perturbations relax across the band in a layer
    # of width tau_s = 1e-3, ten times thinner than the history nodes (hs = 0.01)
    mu = res.multipliers
    assert np.sum(np.abs(mu - 1) < 2e-5) == 1 and np.abs(mu[1:]).max() < 0.2  # 1.2e-5
    # the stick band perturbs the cycle by O(eta + tau_s); measured 4.1e-8
    assert abs(res.period - paper[True].period) < 1e-7


def test_slope_one_of_period_against_delay():
    taus = np.array([4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0])
    T = np.array([shoot(AxialProblem(AxialParams(t, 10.0, 1.0)), svd=False,
                        floquet=False).period for t in taus])
    slope = np.diff(T) / np.diff(taus)
    # README: dT/dtau = 1 to 1e-10 for tau in [4, 10] (measured 4e-12; periods to ~1e-12 from
    # shooting), T = tau + 2.0904522262; below tau ~ 3.5 it is not (T - tau grows)
    assert np.all(np.abs(slope - 1.0) < 1e-10)
    np.testing.assert_allclose(T - taus, 2.0904522262, atol=1e-10)
    T3 = shoot(AxialProblem(AxialParams(3.0, 10.0, 1.0)), svd=False, floquet=False).period
    assert (T3 - 3.0) - (T[0] - 4.0) > 1e-3


def test_hopf_point_is_recovered():
    # just above the Hopf point the cycle exists and its period tends to sqrt(2) pi
    taus = TAU_HOPF * np.array([1.01, 1.03])
    T = np.array([shoot(AxialProblem(AxialParams(t, 10.0, 1.0)), svd=False,
                        floquet=False).period for t in taus])
    assert np.all(np.isfinite(T))
    tau_c = taus[0] - (T[0] - math.sqrt(2) * math.pi) * (taus[1] - taus[0]) / (T[1] - T[0])
    assert abs(tau_c - TAU_HOPF) < 0.01 * TAU_HOPF
    # below it the solution decays to the equilibrium: no cycle to shoot from
    res = shoot(AxialProblem(AxialParams(0.97 * TAU_HOPF, 10.0, 1.0)))
    assert not res.converged and res.reason


def test_constrained_monodromy_keeps_the_invariant_subspace(paper):
    tr = simulate(AxialParams(4.5, 10.0, 1.0), MethodOptions(), t_end=100)
    from fmu_drill_analyzers.variational import monodromy

    k = np.searchsorted(tr.t, 80.0)
    mono = monodromy(tr, tr.t[k], measure(tr).period, 450)
    Mc = constrained(mono["M2"], mono["q"])
    assert Mc.shape == (451, 451)
    # dI = dw1 + q . dw2 is conserved: the row (1, q) is a left eigenvector with eigenvalue 1
    row = np.concatenate([[1.0], mono["q"]])
    assert np.abs(row @ mono["M"] - row).max() < 1e-6
