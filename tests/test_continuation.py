"""Continuation of the axial cycle (the continuation core with the axial point type) and its
CLI: the numbers docs/continuation.md states, at the accuracy it states.

Every branch here is deterministic (no timing enters the numerics), so a number stated to k
digits is tested to half a unit of its last digit; where a stated number is the midpoint of a
bisection bracket its accuracy as a threshold is the bracket's half-width, tested separately.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from fmu_drill_analyzers.branch import Branch
from fmu_drill_analyzers.continuation import (
    COARSE,
    Settings,
    continue_branch,
    hopf_point,
    rightmost_root,
    slope,
    summary,
    threshold_curve,
)

from fmu_drill.physics.axial import MethodOptions


def test_hopf_at_pi_over_sqrt2_with_frequency_sqrt2():
    """docs: taubar = 2.2214414690791813 against pi/sqrt(2) = ...831 (2e-15, before the Newton
    step in tau; after it the crossing is at round-off)."""
    h = hopf_point(10.0, 1.0, MethodOptions())
    assert abs(h.tau - math.pi / math.sqrt(2)) < 2e-15
    assert abs(h.omega - math.sqrt(2)) < 1e-15
    assert abs(h.period - math.sqrt(2) * math.pi) < 1e-14
    assert abs(h.dre_dtau - 4 / (8 + h.tau**2)) < 1e-12  # 0.309243 (MODEL.md: 0.3093)
    # the crossing is located, not assumed: stable just below, unstable just above
    assert rightmost_root(h.tau - 1e-3).real < 0 < rightmost_root(h.tau + 1e-3).real


def test_smoothing_damps_and_moves_the_hopf_point():
    """docs: eps = 100 moves the Hopf point to 2.2529429622926 (damping b = 0.0310)."""
    h = hopf_point(10.0, 1.0, MethodOptions(method="smooth", eps=100))
    assert abs(h.tau - 2.2529429622926) < 5e-14
    assert abs(h.damping - 0.0310) < 5e-5 and abs(h.omega - 1.4138746526) < 5e-11


@pytest.fixture(scope="module")
def branch_m100():
    """The main job's branch: Filippov, lambda 10, vbar0 1, m = 100, h = 0.01 (~3 s CPU)."""
    return continue_branch(10.0, 1.0, settings=Settings(m=100))


@pytest.fixture(scope="module")
def filippov_branch():
    return continue_branch(10.0, 1.0, p_max=12.0, settings=COARSE)


def test_slope_one_on_4_to_10_at_the_stated_digits(branch_m100):
    """docs: mean dT/dtau = 0.99999983 over 73 pairs on [4, 10], max deviation 2.6e-5,
    T - tau = 2.0904520 (the slope's 1.7e-7 from 1 is the mesh: shooting gives dT/dtau = 1
    to 1e-10)."""
    sl = slope(branch_m100)
    assert sl["slope_points"] == 73
    assert abs(sl["slope_mean"] - 0.99999983) < 5e-9
    assert 2.55e-5 < sl["slope_max_dev"] < 2.65e-5
    assert abs(sl["period_minus_tau_mean"] - 2.0904520) < 5e-8


def test_threshold_is_the_grazing_of_the_T_minus_zone(branch_m100):
    """docs: threshold 10.82711 (midpoint of the simulation bracket 10.82680 - 10.82742, 40
    periods per test, tolerance 1e-3), where the branch ends in the grazing of w1 = -lambda,
    located at 10.826856 by the core's one-sided secant (inside the bracket)."""
    br = branch_m100
    thr = br.threshold
    assert abs(thr.value - 10.82711) < 5e-6
    assert abs(thr.bracket[0] - 10.82680) < 5e-6 and abs(thr.bracket[1] - 10.82742) < 5e-6
    graze = br.labelled("grazing")
    assert len(graze) == 1
    g = graze[0]
    assert abs(g.location["estimate"] - 10.826856) < 5e-7
    assert thr.bracket[0] < g.location["estimate"] < thr.bracket[1]
    assert abs(g.get("w1_min") + 10.0) < 1e-5  # the last point touches w1 = -lambda
    assert br.ends[0].kind == "grazing"
    assert len(br.points) == 140 and br.folds == []


def test_filippov_branch_from_hopf_to_threshold(filippov_branch):
    br = filippov_branch
    assert abs(br.points[0].value - math.pi / math.sqrt(2)) < 1e-6
    assert br.hopf is not None and br.hopf.label == "hopf"
    assert br.corners and abs(br.corners[0] - math.pi / math.sqrt(2)) < 1e-6  # grazing
    stable = [p for p in br.points if p.stable]
    assert stable and all(p.max_multiplier < 0.2 for p in stable if p.value > 4)
    assert br.folds == []
    thr = br.threshold
    assert thr is not None and thr.bracket[1] - thr.bracket[0] <= 1e-3
    assert abs(thr.value - 10.82722) < 5e-6  # docs (threshold curve, m = 60): 10.82722
    d = br.to_dict()
    assert {"points", "special", "ends", "threshold"} <= set(d)
    assert {"value", "params", "period", "stable", "max_multiplier", "multipliers", "orbit",
            "method", "measures"} <= set(d["points"][0])
    json.loads(br.to_json())


def test_branch_round_trips_through_json(filippov_branch):
    br = filippov_branch
    back = Branch.from_dict(json.loads(br.to_json()))
    assert [p.value for p in back.points] == [p.value for p in br.points]
    assert back.points[5].multipliers == br.points[5].multipliers
    assert back.threshold.bracket == br.threshold.bracket
    assert [q.label for q in back.special] == [q.label for q in br.special]
    assert back.ends[0].kind == br.ends[0].kind and back.to_dict() == br.to_dict()


def test_threshold_stable_under_refinement_of_the_step(filippov_branch):
    a = filippov_branch
    b = continue_branch(10.0, 1.0, p_max=12.0,
                        settings=Settings(m=60, h=0.02, ds_max=0.1, tol=1e-8))
    assert len(b.points) > len(a.points)
    assert abs(a.threshold.value - b.threshold.value) < 2e-3
    # the grazing point itself moves far less than the bisection's tolerance
    ga, gb = (br.labelled("grazing")[0].location["estimate"] for br in (a, b))
    assert abs(ga - gb) < 1e-5


def test_scaling_symmetry_maps_the_branch_and_the_threshold(filippov_branch):
    """MODEL.md 3: (w1, w2, vbar0, lambda) -> k (...) maps solutions to solutions, so at
    (5, 0.5) and (20, 2) the branch is the one at (10, 1) with the amplitude scaled, the same
    periods and multipliers; docs: thresholds 10.82722, 10.82728, 10.82726 (bisection
    midpoints, bracket width 6e-4) and one grazing point to 1e-6."""
    a = filippov_branch
    b = continue_branch(5.0, 0.5, p_max=12.0, settings=COARSE)
    c = continue_branch(20.0, 2.0, p_max=12.0, settings=COARSE)
    ta, tb = a.values("value"), b.values("value")
    sel = (ta > 4) & (ta < 10)
    assert np.abs(np.interp(ta[sel], tb, b.values("period")) - a.values("period")[sel]).max() < 1e-4
    assert np.abs(2 * np.interp(ta[sel], tb, b.values("w2_max"))
                  - a.values("w2_max")[sel]).max() < 1e-3
    assert np.abs(np.interp(ta[sel], tb, b.values("max_multiplier"))
                  - a.values("max_multiplier")[sel]).max() < 1e-3
    assert abs(b.threshold.value - 10.82728) < 5e-6
    assert abs(c.threshold.value - 10.82726) < 5e-6
    g = [br.labelled("grazing")[0].location["estimate"] for br in (a, b, c)]
    assert max(g) - min(g) < 2e-6  # measured 10.826956 at all three


def test_threshold_curve_consistent_with_one_parameter_thresholds(filippov_branch):
    """taubar*(lambda) at lambda 5 and 10, crossed at fixed taubar = 8 by a branch in lambda:
    that branch ends (the cycle grazes T-, w1_min = -lambda) where the curve says."""
    curve = threshold_curve([5.0], 1.0, settings=COARSE)
    thr5, thr10 = curve["threshold_tau"][0], filippov_branch.threshold.value
    assert curve["ratio"] == [5.0] and curve["folds"] == [[]]
    assert abs(thr5 - 5.41369) < 5e-6  # docs
    leg = continue_branch(10.0, 1.0, param="lambda", tau=8.0, p_min=2.0, p_max=10.5,
                          settings=COARSE, direction=-1)
    lam_end = leg.points[-1].value
    lam_curve = 5.0 + (8.0 - thr5) * (10.0 - 5.0) / (thr10 - thr5)  # the curve is ~linear
    assert abs(lam_end - 7.38913) < 5e-6  # docs: 7.38913 against the curve's 7.38877
    assert abs(lam_end - lam_curve) < 1e-3
    assert abs(leg.points[-1].get("w1_min") + lam_end) < 1e-3
    assert leg.ends[0].kind == "grazing"


def test_switch_branch_converges_to_filippov(filippov_branch, monkeypatch):
    """The switch model (stick band of half-width eta) follows the Filippov branch: same Hopf
    point, threshold within the bisection tolerance, and period and largest multiplier on the
    slope-one stretch converging as eta -> 0."""
    ref = filippov_branch

    def at(br, key):
        return float(np.interp(4.5, br.values("value"), br.values(key)))

    # at eta = 1e-4 one corrector iterate chatters in the band and grew its record until the
    # machine ran out of memory (23 GB); the drivers' memory guard now stops that run (an
    # IntegrationError: the corrector halves its step). A legitimate orbit here holds < 10 MB.
    monkeypatch.setenv("FMU_DRILL_MEMORY_LIMIT", str(256 << 20))
    errs = []
    for eta in (1e-2, 1e-3, 1e-4):  # 1e-4 once raised MemoryError (docs/continuation.md)
        br = continue_branch(10.0, 1.0, method="switch", eta=eta, p_max=12.0, settings=COARSE)
        assert abs(br.hopf.value - ref.hopf.value) < 1e-12
        if eta >= 1e-3:  # at 1e-4 the corner step is not taken (docs/continuation.md)
            assert br.corners and abs(br.corners[0] - ref.hopf.value) < 1e-6
        assert abs(br.threshold.value - ref.threshold.value) < 1e-3  # measured 6e-5, 7e-5, 7e-5
        assert abs(at(br, "period") - at(ref, "period")) < 1e-5  # 1.5e-6, 1.8e-6, 1.6e-7
        errs.append(abs(at(br, "max_multiplier") - at(ref, "max_multiplier")))
        assert br.settings["eta"] == eta
    # measured 7.5e-4, 1.7e-4, 1.8e-5: the multiplier converges to Filippov's as eta -> 0
    assert errs[1] < 0.5 * errs[0] and errs[2] < 0.5 * errs[1] and errs[2] < 5e-5


def test_smoothed_fold_at_eps_100_to_the_stated_digits():
    """docs: the smoothed branch (eps 100, m = 100, h = 0.01) turns at a fold located at
    9.885154891 (|t_p| 5e-13, sigma_min/sigma_max 1e-15): the stable branch ends there, a
    real multiplier through +1."""
    br = continue_branch(10.0, 1.0, method="smooth", eps=100.0,
                         settings=Settings(m=100, after_fold=3), threshold=False)
    assert len(br.folds) == 1
    f = br.folds[0]
    assert abs(f.value - 9.885154891) < 5e-10
    loc = f.location
    assert loc["converged"] and loc["test_value"] < 1e-11 and loc["sigma_min"] < 1e-13
    assert loc["stability"] == "loses"  # the fold's multiplier, not a separate branch point
    assert [q.label for q in br.special] == ["hopf", "fold"]
    assert abs(br.hopf.value - 2.2529429622926) < 5e-14


def _smooth(m):
    return continue_branch(10.0, 1.0, method="smooth", eps=20.0, p_max=12.0,
                           settings=Settings(m=m, h=0.02, ds_max=0.3, tol=1e-8, after_fold=3))


def test_fold_of_the_smoothed_branch_located_and_converged_in_the_mesh(tmp_path):
    coarse, fine = _smooth(50), _smooth(100)
    for br in (coarse, fine):
        assert len(br.folds) == 1
        f = br.folds[0]
        assert f.location["converged"] and f.location["test_value"] < 1e-7
        assert f.location["sigma_min"] < 1e-6
        # the branch turns there: stable before, unstable after
        assert f.value >= br.values("value").max() - 1e-9
        assert br.threshold.value == f.value
        # a multiplier through +1 next to the fold is the fold's (the discretized
        # monodromy's eigenvalue 1 and the singular F_X meet only as m grows)
        assert "branch point" not in [q.label for q in br.special]
    assert abs(coarse.folds[0].value - fine.folds[0].value) < 5e-3
    fine.plot(tmp_path / "b.png")
    assert (tmp_path / "b.png").stat().st_size > 10000


def test_continuation_in_lambda_both_ways():
    """One call, both legs from the cycle at (4.5, 10, 1) (joined through the start): the
    scaling symmetry makes T depend on lambda/vbar0 only."""
    cfg = Settings(m=60, h=0.02, ds_max=0.3, tol=1e-8, max_points=12)
    br = continue_branch(10.0, 1.0, param="lambda", tau=4.5, p_min=5.0, p_max=20.0,
                         settings=cfg, direction=0)
    lam = br.values("value")
    assert lam.min() < 9.0 and lam.max() > 11.0
    assert np.all(np.diff(lam) > 0)  # the down leg reversed before the up leg
    assert [e.direction for e in br.ends] == [1, -1]
    assert np.all(np.isfinite(br.values("period")))


# -- the command line ---------------------------------------------------------------------------
def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "fmu_drill", "continuation", *args],
                          capture_output=True, text=True, timeout=timeout)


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
    r = _cli(*args, "--json", timeout=60)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fmu-drill: error:")


@pytest.mark.parametrize("args, name, limit", [
    (["--method", "smooth", "--eps", "1e9"], "eps", "<= 9.05e+04 at m = 100"),  # was 24 GB
    (["--m", "5000", "--h", "1e-4"], "m", "<= 654 at h = 0.0001"),  # was > 8 GB in 20 s
    (["--m", "5000"], "m", "at h = 0.01"),  # the monodromy matrices alone: 1.6 GB
])
def test_cli_refuses_a_branch_beyond_the_memory_budget(args, name, limit):
    """Checked before any integration (the Hopf point only), one line naming the option and
    its limit, exit 2; the same values ran the machine out of memory before."""
    r = _cli(*args, "--json", "--no-progress", timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    line = r.stderr.strip()
    assert "\n" not in line and line.startswith(f"fmu-drill: error: {name} = ")
    assert limit in line and "FMU_DRILL_MEMORY_LIMIT" in line


def test_cli_range_above_the_hopf_point_starts_from_a_shot_cycle():
    """--tau-min 5 --tau-max 8 returned threshold_tau = 2.2224 (the Hopf point lies below the
    range, the threshold 10.83 above it): the branch now starts from the cycle at tau-min
    found by shooting, and a threshold outside the range is not reported."""
    r = _cli("--tau-min", "5", "--tau-max", "8", "--m", "50", "--h", "0.02", "--json",
             "--no-progress")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    tau = [p["value"] for p in d["points"]]
    assert abs(tau[0] - 5.0) < 1e-12 and d["points"][0]["how"] == "start: shooting at tau-min"
    assert 5.0 <= min(tau) and max(tau) <= 8.0 + 1e-12
    assert d["threshold_tau"] is None and d["hopf_tau"] is None
    assert "above" in d["threshold"]["how"] and d["ends"][0]["kind"] == "range"


@pytest.mark.parametrize("args, name", [
    (["--tau-max", "2"], "tau-max"),  # below the Hopf point: no cycle in the range
    (["--tau-min", "12"], "tau-min"),  # above the threshold: no cycle to start from
])
def test_cli_range_without_a_cycle_says_why(args, name):
    r = _cli(*args, "--m", "50", "--h", "0.02", "--json", "--no-progress")
    assert r.returncode == 2 and r.stdout == ""
    line = r.stderr.strip()
    assert "\n" not in line and line.startswith(f"fmu-drill: error: {name} = ")


def test_cli_json(tmp_path):
    r = _cli("--lambda", "10", "--v0", "1", "--m", "50", "--h", "0.02", "--ds-max", "0.4",
             "--tau-max", "6", "--json", "--no-progress", "--plot", str(tmp_path / "c.png"))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert abs(d["hopf_tau"] - math.pi / math.sqrt(2)) < 1e-15
    assert d["folds"] == [] and len(d["points"]) > 5
    assert max(p["value"] for p in d["points"]) <= 6.0  # no point outside the range kept
    assert d["threshold_tau"] is None  # the threshold (10.83) lies above tau-max
    assert (tmp_path / "c.png").exists()
    back = Branch.from_dict(d)
    assert summary(back)["hopf_tau"] == d["hopf_tau"]


def test_coupled_continuation_settles_until_the_period_converges():
    """--corrector simulation, a point type without a Jacobian (natural steps): two points of
    the anti-resonance cycle in omega0; each run goes on until its Poincare period has
    converged (not a fixed time), with the coupled multipliers inside the unit circle and the
    bit never stopping."""
    from fmu_drill_analyzers.coupled_continuation import SPREAD_TOL, continue_coupled

    br = continue_coupled("anti-resonance", 1.5, 1.525, dw=0.025, direction=1)
    assert [round(p.value, 6) for p in br.points] == [1.5, 1.525]
    for p in br.points:
        m = p.measures
        assert m["settled"] and p.stable and p.max_multiplier < 1
        assert m["period_spread"] <= SPREAD_TOL * p.period
        assert m["min_bit_speed"] > 1.0 and m["stick_fraction"] == 0
        assert 40 <= m["simulated"] <= 400
    # against the shooting period at 1.5 (1.1597534795, m -> infinity): the settled
    # simulation's period is good to its spread, 2e-4 T
    assert abs(br.points[0].period - 1.1597534795) < 2e-4 * 1.16  # measured 1.159744
    assert br.points[1].period < br.points[0].period - 0.01
    assert br.ends[0].kind == "range"
    d = json.loads(br.to_json())
    assert d["settings"]["tol"] == SPREAD_TOL and len(d["points"]) == 2
