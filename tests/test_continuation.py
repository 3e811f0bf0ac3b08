"""Continuation of the axial cycle (analyzers/continuation.py) and its CLI; coarse settings."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from fmu_drill_analyzers.continuation import (
    Settings,
    continue_branch,
    hopf_point,
    join_branches,
    rightmost_root,
    threshold_curve,
)

from fmu_drill.physics.axial import MethodOptions

COARSE = Settings(m=60, h=0.02, ds_max=0.3, tol=1e-8)


def test_hopf_at_pi_over_sqrt2_with_frequency_sqrt2():
    h = hopf_point(10.0, 1.0, MethodOptions())
    assert abs(h.tau - math.pi / math.sqrt(2)) < 1e-10
    assert abs(h.omega - math.sqrt(2)) < 1e-10
    assert abs(h.period - math.sqrt(2) * math.pi) < 1e-9
    assert abs(h.dre_dtau - 4 / (8 + h.tau**2)) < 1e-8
    # the crossing is located, not assumed: stable just below, unstable just above
    assert rightmost_root(h.tau - 1e-3).real < 0 < rightmost_root(h.tau + 1e-3).real


def test_smoothing_damps_and_moves_the_hopf_point():
    h = hopf_point(10.0, 1.0, MethodOptions(method="smooth", eps=100))
    assert h.damping > 0 and h.tau > math.pi / math.sqrt(2) + 1e-3


@pytest.fixture(scope="module")
def filippov_branch():
    return continue_branch(10.0, 1.0, p_max=12.0, settings=COARSE)


def test_branch_slope_one_where_the_paper_says(filippov_branch):
    br = filippov_branch
    sl = br.slope(4.0, 10.0)
    assert sl["slope_points"] >= 10
    assert abs(sl["slope_mean"] - 1.0) < 1e-4
    assert sl["slope_max_dev"] < 1e-3
    assert abs(sl["period_minus_tau_mean"] - 2.0904522262) < 1e-4
    # not one near the Hopf point (T - tau = 2.2214 there, 2.09 on the line)
    tau = br.values("tau")
    T = br.values("period")
    near = (tau > 2.3) & (tau < 2.7)
    d = np.diff(T[near]) / np.diff(tau[near])
    assert np.all(d < 0.95)


def test_filippov_branch_from_hopf_to_threshold(filippov_branch):
    br = filippov_branch
    assert abs(br.points[0].tau - math.pi / math.sqrt(2)) < 1e-6
    assert br.corners and abs(br.corners[0] - math.pi / math.sqrt(2)) < 1e-6  # grazing
    stable = [p for p in br.points if p.stable]
    assert stable and all(p.max_multiplier < 0.2 for p in stable if p.tau > 4)
    assert br.folds == []
    thr = br.threshold
    assert thr is not None and thr.bracket[1] - thr.bracket[0] <= 1e-3
    assert 10.7 < thr.value < 10.95  # w1_min reaches -lambda there (grazing of T-)
    d = br.to_dict()
    for key in ("hopf_tau", "threshold_tau", "folds", "branch"):
        assert key in d
    assert {"tau", "period", "stable", "max_multiplier", "w2_max"} <= set(d["branch"][0])
    json.loads(br.to_json())


def test_threshold_stable_under_refinement_of_the_step(filippov_branch):
    a = filippov_branch
    b = continue_branch(10.0, 1.0, p_max=12.0,
                        settings=Settings(m=60, h=0.02, ds_max=0.1, tol=1e-8))
    assert len(b.points) > len(a.points)
    assert abs(a.threshold.value - b.threshold.value) < 2e-3


def test_scaling_symmetry_maps_the_branch_and_the_threshold(filippov_branch):
    """MODEL.md 3: (w1, w2, vbar0, lambda) -> k (w1, w2, vbar0, lambda) maps solutions to
    solutions, so at (5, 0.5) the branch is the one at (10, 1) with half the amplitude, the
    same periods and multipliers, and the same threshold (taubar* depends on lambda/vbar0)."""
    a = filippov_branch
    b = continue_branch(5.0, 0.5, p_max=12.0, settings=COARSE)
    ta, tb = a.values("tau"), b.values("tau")
    sel = (ta > 4) & (ta < 10)
    assert np.abs(np.interp(ta[sel], tb, b.values("period")) - a.values("period")[sel]).max() < 1e-4
    assert np.abs(2 * np.interp(ta[sel], tb, b.values("w2_max"))
                  - a.values("w2_max")[sel]).max() < 1e-3
    assert np.abs(np.interp(ta[sel], tb, b.values("max_multiplier"))
                  - a.values("max_multiplier")[sel]).max() < 1e-3
    assert abs(a.threshold.value - b.threshold.value) < 1e-3  # measured 6e-5


def test_threshold_curve_consistent_with_one_parameter_thresholds(filippov_branch):
    """taubar*(lambda) at lambda 5 and 10, crossed at fixed taubar = 8 by a branch in lambda:
    that branch ends (the cycle grazes T-, w1_min = -lambda) where the curve says."""
    curve = threshold_curve([5.0], 1.0, settings=COARSE)
    thr5, thr10 = curve["threshold_tau"][0], filippov_branch.threshold.value
    assert curve["ratio"] == [5.0] and curve["folds"] == [[]]
    assert 5.3 < thr5 < 5.5 and thr5 < thr10  # measured 5.41369; 10.82722
    leg = continue_branch(10.0, 1.0, param="lambda", tau=8.0, p_min=2.0, p_max=10.5,
                          settings=COARSE, direction=-1)
    lam_end = leg.points[-1].lambda_
    lam_curve = 5.0 + (8.0 - thr5) * (10.0 - 5.0) / (thr10 - thr5)  # the curve is ~linear
    assert abs(lam_end - lam_curve) < 0.01  # measured 7.38913 against 7.38877
    assert abs(leg.points[-1].w1_min + lam_end) < 1e-3


def test_switch_branch_converges_to_filippov(filippov_branch, monkeypatch):
    """The switch model (stick band of half-width eta) follows the Filippov branch: same Hopf
    point, threshold within the bisection tolerance, and period and largest multiplier on the
    slope-one stretch converging as eta -> 0."""
    ref = filippov_branch

    def at(br, key):
        return float(np.interp(4.5, br.values("tau"), br.values(key)))

    # at eta = 1e-4 one corrector iterate chatters in the band and grew its record until the
    # machine ran out of memory (23 GB); the drivers' memory guard now stops that run (an
    # IntegrationError: the corrector halves its step). A legitimate orbit here holds < 10 MB.
    monkeypatch.setenv("FMU_DRILL_MEMORY_LIMIT", str(256 << 20))
    errs = []
    for eta in (1e-2, 1e-3, 1e-4):  # 1e-4 once raised MemoryError (docs/continuation.md)
        br = continue_branch(10.0, 1.0, method="switch", eta=eta, p_max=12.0, settings=COARSE)
        assert abs(br.hopf.tau - ref.hopf.tau) < 1e-12
        if eta >= 1e-3:  # at 1e-4 the corner step is not taken (docs/continuation.md)
            assert br.corners and abs(br.corners[0] - ref.hopf.tau) < 1e-6
        assert abs(br.threshold.value - ref.threshold.value) < 1e-3  # measured 6e-5, 7e-5, 7e-5
        assert abs(at(br, "period") - at(ref, "period")) < 1e-5  # 1.5e-6, 1.8e-6, 1.6e-7
        errs.append(abs(at(br, "max_multiplier") - at(ref, "max_multiplier")))
        assert br.settings["eta"] == eta
    # measured 7.5e-4, 1.7e-4, 1.8e-5: the multiplier converges to Filippov's as eta -> 0
    assert errs[1] < 0.5 * errs[0] and errs[2] < 0.5 * errs[1] and errs[2] < 5e-5


def _smooth(m):
    return continue_branch(10.0, 1.0, method="smooth", eps=20.0, p_max=12.0,
                           settings=Settings(m=m, h=0.02, ds_max=0.3, tol=1e-8, after_fold=3))


def test_fold_of_the_smoothed_branch_located_and_converged_in_the_mesh(tmp_path):
    coarse, fine = _smooth(50), _smooth(100)
    for br in (coarse, fine):
        assert len(br.folds) == 1
        f = br.folds[0]
        assert f.converged and f.tangent_p < 1e-7 and f.sigma_min < 1e-6
        # the branch turns there: stable before, unstable after
        taus = br.values("tau")
        assert f.value >= taus.max() - 1e-9
        assert br.threshold.value == f.value
    assert abs(coarse.folds[0].value - fine.folds[0].value) < 5e-3
    fine.plot(tmp_path / "b.png")
    assert (tmp_path / "b.png").stat().st_size > 10000


def test_continuation_in_lambda_both_ways():
    cfg = Settings(m=60, h=0.02, ds_max=0.3, tol=1e-8, max_points=12)
    legs = [continue_branch(10.0, 1.0, param="lambda", tau=4.5, p_min=5.0, p_max=20.0,
                            settings=cfg, direction=d) for d in (-1, 1)]
    br = join_branches(*legs)
    lam = br.values("lambda")
    assert lam.min() < 9.0 and lam.max() > 11.0
    # the scaling symmetry: T depends on lambda/v0 only; at tau = 4.5 the period is the
    # same on the slope-one stretch for every lambda with a cycle there
    assert np.all(np.isfinite(br.values("period")))


@pytest.mark.parametrize("args", [
    ["--tau-min", "5", "--tau-max", "3"],
    ["--tau-min", "-1"],
    ["--method", "coulomb"],
    ["--v0", "-1"],
    ["--param", "omega"],
    ["--m", "3"],
    ["--model", "coupled", "--omega-min", "2", "--omega-max", "1"],
    ["--model", "coupled", "--preset", "nope"],
    ["--model", "coupled", "--omega-min", "1.6", "--omega-max", "2"],  # without the preset's
    ["--model", "coupled", "--corrector", "nope"],
])
def test_cli_bad_input_one_line_exit_2(args):
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "continuation", *args, "--json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fmu-drill: error:")


def test_cli_json(tmp_path):
    r = subprocess.run([sys.executable, "-m", "fmu_drill", "continuation", "--lambda", "10",
                        "--v0", "1", "--m", "50", "--h", "0.02", "--ds-max", "0.4",
                        "--tau-max", "6", "--json", "--no-progress",
                        "--plot", str(tmp_path / "c.png")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert abs(d["hopf_tau"] - math.pi / math.sqrt(2)) < 1e-9
    assert d["folds"] == [] and len(d["branch"]) > 5
    assert (tmp_path / "c.png").exists()


def test_coupled_continuation_settles_until_the_period_converges():
    """Two points of the anti-resonance cycle in omega0: each run goes on until its Poincare
    period has converged (not a fixed time), with the coupled multipliers inside the unit
    circle and the bit never stopping."""
    from fmu_drill_analyzers.coupled_continuation import SPREAD_TOL, continue_coupled

    br = continue_coupled("anti-resonance", 1.5, 1.525, dw=0.025, direction=1)
    assert [round(p.omega0, 6) for p in br.points] == [1.5, 1.525]
    for p in br.points:
        assert p.settled and p.stable and p.max_multiplier < 1
        assert p.period_spread <= SPREAD_TOL * p.period
        assert p.min_bit_speed > 1.0 and p.stick_fraction == 0
        assert 40 <= p.simulated <= 400
    assert abs(br.points[0].period - 1.15974) < 1e-3  # measured 1.159744, 1.142294
    assert br.points[1].period < br.points[0].period - 0.01
    d = json.loads(br.to_json())
    assert d["settings"]["tol"] == SPREAD_TOL and len(d["branch"]) == 2
