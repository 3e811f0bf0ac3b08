"""Harmonic balance (AFT) with K harmonics: convergence in K against the true cycles.

Reference cycles are shooting solutions of the same equation: the smoothed law (30) at the
same eps (RK4, h = 0.005: period error ~3e-10) and the Filippov cycle (event location).
"""

import json
import math

import numpy as np
import pytest
from fmu_drill_analyzers import AxialProblem
from fmu_drill_analyzers import harmonic_balance as hb
from fmu_drill_analyzers.dfm import describing_function, run_dfm
from fmu_drill_analyzers.shooting import shoot

from fmu_drill.cli import main
from fmu_drill.numerics.integrators import simulate
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import AxialParams, MethodOptions

P = AxialParams(4.5, 10.0, 1.0)


def _start(p=P):
    d = describing_function(p)
    return d["b"], np.array([d["a"] / 2]), d["omega"]


def _rows(res):
    return {r["K"]: r for r in res.diagnostics["error_vs_k"]}


@pytest.fixture(scope="module")
def smooth10():
    prob = AxialProblem(P, MethodOptions("smooth", eps=10.0, h=0.005))
    ref = shoot(prob, svd=False, floquet=False)
    assert ref.converged
    return ref, run_dfm(prob, 64, ref)


@pytest.fixture(scope="module")
def filippov():
    ref = shoot(AxialProblem(P), svd=False, floquet=False)
    assert ref.converged
    return ref, run_dfm(AxialProblem(P), 128, ref, sweep=[8, 16, 32, 64])


@pytest.mark.parametrize("law", ["smooth", "projected"])
def test_aft_jacobian_equals_central_differences(law):
    s = hb.AFTSystem(P, 5, 64, law, 10.0, 50.0)
    x = np.concatenate([[-1.0, 3.0, 0.95], 0.3 * np.random.default_rng(0).standard_normal(8)])
    _, J = s.residual(x)
    Jn = np.zeros_like(J)
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = 1e-7
        Jn[:, j] = (s.residual(x + e, False) - s.residual(x - e, False)) / 2e-7
    assert np.abs(J - Jn).max() < 1e-6 * np.abs(J).max()  # central differences: O(h^2)+round-off


def test_k1_member_is_the_describing_function():
    d = describing_function(P)
    prev = None
    for eps in (100.0, 1000.0):
        s = hb.harmonic_balance(P, [1], _start(), "smooth", eps, n_samples=4096)[0]
        assert s["converged"]
        # the first-harmonic frequency equation does not depend on the single-valued law
        assert abs(s["omega"] - d["omega"]) < 1e-12
        # bias and amplitude: the smoothed law's describing function -> the relay's as 1/eps
        err = max(abs(s["b"] - d["b"]), abs(2 * abs(s["W"][0]) - d["a"]))
        assert err < 2.0 / eps  # measured 0.78/eps and 0.70/eps
        if prev is not None:
            assert err < prev / 5
        prev = err
    # the Filippov problem with K = 1 is the classic DFM: its answer solves the first-harmonic
    # balance (HB_1) and the mean balance (HB_0) of the relay law, whose Fourier coefficients
    # are computed here by quadrature (not by the closed forms of describing_function)
    res = run_dfm(AxialProblem(P), 1)
    w, b = 2 * math.pi / res.period, res.diagnostics["bias_w2"]
    W1 = res.diagnostics["first_harmonic_amplitude"] / 2  # w2 = b + 2 W1 cos(theta)
    th = (np.arange(200_000) + 0.5) * 2 * math.pi / 200_000
    g = 0.5 * P.lambda_ * (1 - np.sign(b + 2 * W1 * np.cos(th) + P.v0))
    G0, G1 = g.mean(), (g * np.exp(-1j * th)).mean()
    # midpoint rule on a relay: error ~ 1/200000 per crossing
    assert abs((1 - w**2 - np.exp(-1j * w * P.tau)) * W1 - 1j * w * G1) < 1e-4 * abs(w * G1)
    assert abs(P.tau * b - G0) < 1e-4 * abs(G0)


def test_smoothed_hb_converges_spectrally_to_the_smoothed_cycle(smooth10):
    ref, res = smooth10
    assert res.converged and res.diagnostics["law"] == "smooth"
    rows = _rows(res)
    assert all(rows[k]["converged"] for k in (1, 2, 4, 8, 16, 32, 64))
    e_T = {k: rows[k]["period_error"] for k in rows}
    e_o = {k: rows[k]["orbit_max_error_w2"] for k in rows}
    # measured: period 5.1e-2, 1.1e-2, 9e-4, 2e-4, 6.5e-6, 1.1e-7, 4.2e-10 (K = 1..64);
    # max |w2 error| 1.4, .31, .13, .041, 9.4e-3, 1.1e-3, 3.0e-5
    assert e_T[64] < 5e-10 and e_o[64] < 4e-5  # README: 4e-10 (measured 4.2e-10, 3.0e-5)
    # spectral (geometric) convergence: the error ratio per doubling of K grows (8.8 -> 36
    # for the orbit, 60 -> 260 for the period); algebraic convergence would keep it constant
    assert e_o[32] / e_o[64] > 2.0 * e_o[16] / e_o[32] > 10.0
    assert e_T[32] / e_T[64] > 100.0
    for k in (8, 16, 32):
        assert e_o[2 * k] < e_o[k] / 3
    # the same cycle as a plain simulation of the smoothed equation (its measured period)
    tr = simulate(P, MethodOptions("smooth", eps=10.0, h=0.005), 150.0)
    assert abs(measure(tr).period - res.period) < 1e-6 * res.period


def test_projected_hb_converges_algebraically_to_the_filippov_cycle(filippov):
    ref, res = filippov
    assert res.converged and res.diagnostics["law"] == "projected"
    rows = _rows(res)
    K = np.array([8, 16, 32, 64, 128])
    e_o = np.array([rows[k]["orbit_max_error_w2"] for k in K])
    e_r = np.array([rows[k]["orbit_rms_error_w2"] for k in K])
    e_T = np.array([rows[k]["period_error"] for k in K])
    # w2 has kinks (entry into sliding): its harmonics fall like k^-2, so the truncated series
    # is at best O(1/K) in max norm and O(K^-1.5) in RMS; measured slopes -1.12 and -1.56
    slope_max = np.polyfit(np.log(K), np.log(e_o), 1)[0]
    slope_rms = np.polyfit(np.log(K), np.log(e_r), 1)[0]
    assert -1.17 < slope_max < -1.07 and -1.61 < slope_rms < -1.51, (slope_max, slope_rms)
    assert np.all(np.diff(e_o) < 0) and np.all(e_o[:-1] / e_o[1:] < 3.0)  # never spectral
    # period: 4.7e-3 (K = 8) -> 1.9e-5 (K = 128); mean of w2 likewise
    assert e_T[-1] < 2.5e-5 and e_T[-1] < e_T[0] / 50  # 1.9e-5
    assert rows[128]["mean_w2_error"] < 1e-4 and rows[1]["mean_w2_error"] > 0.1
    assert abs(res.period - ref.period) < 1e-4 * ref.period


def test_smoothing_alone_cannot_reach_the_filippov_cycle(filippov):
    ref, _ = filippov
    # eps = 1000: the smoothed cycle itself is 1.6e-3 off in period; the HB error stalls there
    prob = AxialProblem(P, MethodOptions("smooth", eps=1000.0))
    res = run_dfm(prob, 64, ref)
    rows = _rows(res)
    assert rows[64]["converged"] and rows[64]["period_error"] > 1e-3
    assert abs(rows[64]["period_error"] - rows[32]["period_error"]) < 0.2 * rows[64][
        "period_error"]


def test_failure_is_reported_not_hidden():
    # a start far from any solution: Newton fails and says so
    s = hb.solve_k(P, 4, (0.0, np.array([0.01, 0.3]), 3.0), "projected", kappa=1e3)
    assert not s["converged"] and s["reason"].startswith("K=4:")
    # tau = 10 (a cycle exists, T = 12.09): from the DFM alone the continuation collapses
    # onto the equilibrium at K = 4; the result is a failure with the reason and the K it got
    res = run_dfm(AxialProblem(AxialParams(10.0, 10.0, 1.0)), 8)
    assert not res.converged and res.reason.startswith("harmonic balance: ")
    rows = _rows(res)
    assert rows[1]["converged"] and rows[2]["converged"] and not rows[8]["converged"]
    assert "degenerate" in rows[4]["reason"]


def test_cli_reports_the_error_against_k(tmp_path, capsys):
    fig = tmp_path / "hb.png"
    rc = main(["analyze", "dfm", "--tau", "4.5", "--harmonics", "16", "--sweep", "1,2,4",
               "--json", "--hb-figure", str(fig)])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["converged"] and fig.stat().st_size > 10_000
    rows = d["diagnostics"]["error_vs_k"]
    assert [r["K"] for r in rows] == [1, 2, 4, 8, 16]
    assert rows[-1]["period_error"] < rows[0]["period_error"] / 20  # measured 1.35e-3 / 7.7e-2
    assert main(["analyze", "dfm", "--harmonics", "0"]) == 2
    assert "harmonics" in capsys.readouterr().err
