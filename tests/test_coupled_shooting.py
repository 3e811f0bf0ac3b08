"""Newton shooting of the coupled model's anti-resonance cycle and its continuation in omega0
(analyzers/coupled_shooting.py, docs/continuation.md "Coupled model").

Measured numbers quoted in the comments come from runs on this machine (load 4-8 on 2 cores);
they are deterministic (no timing enters the numerics)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmu_drill_analyzers.coupled_floquet import (
    coupled_floquet,
    measure_period,
    orbit_from_trajectory,
)
from fmu_drill_analyzers.coupled_shooting import (
    TOL,
    CoupledShooting,
    Mesh,
    continue_shooting,
    coupled_summary,
    start_from_simulation,
)

from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, HistoryNodes
from fmu_drill.physics.coupled import SLIDE, VPLUS, as_dimensionless, load_preset

P = as_dimensionless(load_preset("anti-resonance"))
EV_PHI, EV_PHIP, EV_D, EV_TAUN = 7, 8, 10, 11  # columns of the event record (EV_COLS)


@pytest.fixture(scope="module")
def settled():
    """600 time units from the default history: the period spread is 4e-8 by then."""
    integ = CoupledIntegrator(P, None, None, record_stride=1, span=3 * P.tau_n0 + 1)
    integ.advance(600.0)
    return integ.trajectory()


@pytest.fixture(scope="module")
def shot():
    """The cycle at the preset's omega0 by shooting on the m = 90 mesh."""
    sh = CoupledShooting(P, m=90)
    z, T, mesh, dphi = start_from_simulation(sh, P.omega0, 300.0)
    return sh, sh.solve(z, T, P.omega0, mesh, dphi=dphi)


@pytest.fixture(scope="module")
def branch():
    """Both legs at m = 60: up through the loss of stability to 1.7, down to the end (large
    steps: 11 points; 14 s + 10 s CPU measured)."""
    return continue_shooting("anti-resonance", 1.3, 1.7, m=60, ds=0.06, dw_max=0.06,
                             ds_max=0.25)


def test_history_nodes_reproduce_the_spline_and_start_sliding():
    """The start-from-history path: the integrator's Hermite history on the mesh's knots is
    the spline itself (values and slopes at arbitrary points), and the mode at t0 comes from
    the state (u' = -v0 with 0 <= F <= lambda: sliding)."""
    mesh = Mesh(40, (0.3, 0.71))
    rng = np.random.default_rng(3)
    z = np.concatenate([np.cumsum(rng.normal(size=mesh.nk)) * 1e-2, 1e-2 * rng.normal(
        size=mesh.nk), [-P.v0, 0.01]])
    z[mesh.nk - 1] = 0.0
    r = 1.2
    h = mesh.nodes(z, r)
    assert isinstance(h, HistoryNodes) and h.s[-1] == 0.0 and len(h.breaks) == 2
    xi = np.linspace(0.001, 0.999, 57)
    u_spline, _ = mesh.evaluate(z, xi)
    from fmu_drill.numerics.hermite import hermite_value

    s = r * (xi - 1.0)
    k = np.searchsorted(h.s, s, side="right") - 1
    u_h = np.array([hermite_value(h.s[j], h.s[j + 1], h.y[j, 0], h.fp[j, 0], h.y[j + 1, 0],
                                  h.fm[j + 1, 0], x) for j, x in zip(k, s, strict=True)])
    assert np.max(np.abs(u_h - u_spline)) < 1e-13  # the same cubic pieces (round-off)


def test_newton_converges_quadratically():
    """Newton with the finite-difference monodromy on a fixed mesh (m = 60) from a 200-unit
    simulation: measured residuals 2.4e-3, 1.5e-4, 8.5e-9, 5.7e-13, i.e. r_{k+1}/r_k^2 = 27
    and 0.36 above the round-off floor (a linear method would keep r_{k+1}/r_k fixed)."""
    sh = CoupledShooting(P, m=60)
    z, T, mesh, dphi = start_from_simulation(sh, P.omega0, 200.0)
    c = sh.phase_row(z, dphi, mesh)
    out = sh.newton(z, T, P.omega0, mesh, (z[mesh.nk:2 * mesh.nk].copy(), c))
    r = out["residuals"]
    assert r[-1] < TOL and out["iterations"] <= 6
    steps = [(a, b) for a, b in zip(r[:-1], r[1:], strict=True) if a > 1e-8]
    assert len(steps) >= 2
    assert all(b <= 50.0 * a * a for a, b in steps)  # quadratic: measured <= 27
    assert r[-2] / r[-3] < 1e-3  # superlinear: the last contraction factors 5e-5, 7e-5


def test_shooting_agrees_with_the_settled_simulation(shot, settled):
    """Period and state of the shot cycle (m = 90) against 600 settled time units.

    Measured: |dT| = 4.4e-7 at m = 90 (3.0e-6 at 60; with other anchors 9.7e-7 and 4.6e-6,
    3.1e-7 at 120: the mesh error falls like hs^4), the state at the entry into sliding
    within 1.1e-5 (phi), 2.2e-6 (phi'), 5.6e-6 (F), 1.7e-7 (tau_n) at m = 90. The settled
    period is good to its spread (4e-8)."""
    sh, sol = shot
    T_sim, spread = measure_period(orbit_from_trajectory(settled), 8)
    assert spread < 1e-7
    assert abs(sol.point.period - T_sim) < 3e-6
    assert sol.point.residual < TOL
    ev_s = settled.events[settled.events["mode_to"] == SLIDE][-1]
    ev = sol.run.events
    entry = ev[(ev[:, 2] == SLIDE) & (ev[:, 1] == VPLUS)][0]
    got = entry[[EV_PHI, EV_PHIP, EV_D, EV_TAUN]]
    want = np.array([ev_s["phi"], ev_s["phip"], ev_s["D"], ev_s["tau_n"]])
    assert np.max(np.abs(got - want)) < 3e-5  # measured 1.1e-5 (phi)


def test_multipliers_agree_with_coupled_floquet(shot, settled):
    """The eigenvalues of shooting's monodromy (finite differences of the period map on its
    mesh) against coupled_floquet's variational monodromy on the settled orbit (m = 105):
    the torsional pair 0.96442 against 0.96429 (the pair 0.9657 at m = 60, 0.9642 at 120) and
    the real -0.11884 against -0.11872; 1e-3 bounds both methods' mesh errors."""
    _, sol = shot
    cf = coupled_floquet(orbit_from_trajectory(settled))
    mu_v = cf.multipliers
    mu_s = sol.mu
    pair_v = mu_v[mu_v.imag > 1e-3][0]
    pair_s = mu_s[mu_s.imag > 1e-3][0]
    assert abs(pair_v - pair_s) < 1e-3
    real_v = mu_v[(np.abs(mu_v.imag) < 1e-9) & (mu_v.real < -0.05)][0]
    real_s = mu_s[(np.abs(mu_s.imag) < 1e-9) & (mu_s.real < -0.05)][0]
    assert abs(real_v - real_s) < 1e-3
    # the two trivial multipliers: the depth translation (exact up to the difference
    # quotient, measured 2e-6) and the time shift (mesh accuracy, 6e-5 at m = 90)
    err = np.sort(np.abs(sol.keep - 1.0))  # the trivial multipliers
    assert err[0] < 1e-5 and err[1] < 5e-4


def test_branch_continues_into_the_unstable_part_and_locates_a_torus_bifurcation(branch):
    pts = branch.points
    unstable = [p for p in pts if not p.stable]
    assert unstable and all(p.max_multiplier > 1.0 for p in unstable)
    assert all(p.residual < TOL for p in pts)  # every point converged (Newton)
    assert max(p.value for p in unstable) > 1.65
    # the located loss: a complex pair on the unit circle (secant on |mu| - 1 to 1e-6 or an
    # omega0 bracket of 1e-6; d|mu|/d omega0 ~ 0.23, so omega0 to ~5e-6 of the m = 60 mesh's
    # crossing); the mesh error is tested below (m = 90)
    s = coupled_summary(branch, P.omega0)
    sl = s["stability_loss"]
    assert sl["label"] == "torus" and "Neimark-Sacker" in sl["kind"]
    assert abs(sl["max_multiplier"] - 1.0) < 1e-6 and sl["residual"] < TOL
    assert abs(s["loses_stability"] - 1.61574) < 5e-5  # the m = 60 value (docs: 1.615735)
    re, im = sl["multipliers"][0]
    assert abs(im) > 0.5  # a genuinely complex pair (angle ~1.03 rad)
    d = json.loads(branch.to_json())
    for key in ("value", "period", "stable", "max_multiplier", "residual", "measures"):
        assert all(key in q for q in d["points"])
    assert all("min_bit_speed" in q["measures"] for q in d["points"])


def test_lower_end_is_the_sliding_boundary_not_a_fold_or_stick(branch):
    """Down from the preset the cycle stays stable (largest multiplier 0.895) and the bit
    never near stopping (min speed 1.10); the branch ends where the entry into sliding
    reaches F = lambda (measured at omega0 = 1.371914; below it the lunge ends in a bounce
    into V-): the settled method's lower end 1.381 was a jump to the coexisting stick-slip
    attractor, not the end of the cycle."""
    s = coupled_summary(branch, P.omega0)
    edge = branch.labelled("sliding entry")[0]
    assert abs(edge.measures["entry_F"] - P.lambda_) < 1e-5
    assert abs(s["lower_end"] - 1.371914) < 5e-6
    assert abs(edge.location["estimate"] - edge.value) < 1e-5
    lowest = branch.points[0]  # the last branch point before the edge
    assert lowest.max_multiplier < 0.95 and lowest.measures["min_bit_speed"] > 1.0
    low = [p for p in branch.points if p.value < 1.381]
    assert low and all(p.stable for p in low)
    assert s["starts_to_stick"] is None  # no stick anywhere on the followed branch
    assert min(p.measures["min_bit_speed"] for p in branch.points) > 1.0
    assert {e.kind for e in branch.ends} == {"range", "sliding entry"}


@pytest.fixture(scope="module")
def fine():
    """The up leg at m = 90, the docs' mesh for the stated accuracy (~10 s CPU)."""
    return continue_shooting("anti-resonance", 1.45, 1.65, m=90, direction=1)


def test_neimark_sacker_point_at_the_stated_accuracy(fine, branch):
    """docs: omega0_NS = 1.623 +- 0.002 (m = 90: 1.6219, m = 120: 1.6229; with the integrator
    step halved 1.6231, 1.6229). At m = 90 the located torus point lies in that interval; from
    m = 60 to 90 it moves by the mesh error of the multiplier (docs: 6.3e-3)."""
    s = coupled_summary(fine, P.omega0)
    assert "Neimark-Sacker" in s["stability_loss"]["kind"]
    assert abs(s["loses_stability"] - 1.623) < 0.002
    d = s["loses_stability"] - coupled_summary(branch, P.omega0)["loses_stability"]
    assert 5e-3 < d < 8e-3  # the coarse mesh loses stability early
    assert math.isfinite(s["stability_loss"]["period"])
