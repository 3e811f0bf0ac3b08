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
    assert abs(sol["T"] - T_sim) < 3e-6
    assert sol["residual"] < TOL
    ev_s = settled.events[settled.events["mode_to"] == SLIDE][-1]
    ev = sol["run"].events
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
    mu_s = sol["nontrivial"]
    pair_v = mu_v[mu_v.imag > 1e-3][0]
    pair_s = mu_s[mu_s.imag > 1e-3][0]
    assert abs(pair_v - pair_s) < 1e-3
    real_v = mu_v[(np.abs(mu_v.imag) < 1e-9) & (mu_v.real < -0.05)][0]
    real_s = mu_s[(np.abs(mu_s.imag) < 1e-9) & (mu_s.real < -0.05)][0]
    assert abs(real_v - real_s) < 1e-3
    # the two trivial multipliers: the depth translation (exact up to the difference
    # quotient, measured 2e-6) and the time shift (mesh accuracy, 6e-5 at m = 90)
    err = np.sort(np.abs(sol["trivial"] - 1.0))
    assert err[0] < 1e-5 and err[1] < 5e-4


def test_branch_continues_into_the_unstable_part_and_locates_a_torus_bifurcation(branch):
    pts = [p for p in branch.points if p.kind == "branch"]
    unstable = [p for p in pts if not p.stable]
    assert unstable and all(p.max_multiplier > 1.0 for p in unstable)
    assert all(p.residual < TOL for p in pts)  # every point converged (Newton)
    assert max(p.omega0 for p in unstable) > 1.65
    # the located loss: a complex pair on the unit circle (secant on |mu| - 1 to 1e-6 or an
    # omega0 bracket of 1e-6: measured 5 iterations, |mu| - 1 = 7.5e-7); against the
    # settled-simulation method's ~1.60 (its points bracket
    # 1.5875-1.60 and its extrapolations give 1.605-1.616: the reference is itself good to
    # ~0.02, hence the tolerance)
    sl = branch.stability_loss
    assert "Neimark-Sacker" in sl["kind"]
    assert abs(sl["max_multiplier"] - 1.0) < 1e-5 and sl["residual"] < TOL
    assert sl["bracket"][1] - sl["bracket"][0] < 1e-3
    assert abs(branch.loses_stability - 1.60) < 0.025
    re, im = sl["multipliers"][0]
    assert abs(im) > 0.5  # a genuinely complex pair (angle ~1.03 rad)
    d = json.loads(branch.to_json())
    for key in ("omega0", "period", "stable", "max_multiplier", "min_bit_speed", "residual"):
        assert all(key in q for q in d["branch"])


def test_lower_end_is_the_sliding_boundary_not_a_fold_or_stick(branch):
    """Down from the preset the cycle stays stable (largest multiplier 0.895) and the bit
    never near stopping (min speed 1.10); the branch ends where the entry into sliding
    reaches F = lambda (measured at omega0 = 1.371914; below it the lunge ends in a bounce
    into V-): the settled method's lower end 1.381 was a jump to the coexisting stick-slip
    attractor, not the end of the cycle."""
    edge = branch.sliding_boundary[0]
    assert abs(edge["entry_F"] - P.lambda_) < 1e-5
    assert 1.365 < edge["omega0"] < 1.378
    assert edge["max_multiplier_last_point"] < 0.95 and edge["min_bit_speed"] > 1.0
    low = [p for p in branch.points if p.kind == "branch" and p.omega0 < 1.381]
    assert low and all(p.stable for p in low)
    assert branch.starts_to_stick is None  # no stick anywhere on the followed branch
    assert min(p.min_bit_speed for p in branch.points) > 1.0


def test_located_loss_is_stable_under_mesh_and_step_refinement(branch):
    """m = 60 with omega0 steps <= 0.06 against m = 80 with steps <= 0.03. Measured (docs):
    the located loss is 1.61555-1.61574 at m = 60 for three step sequences (the anchor's grid
    phase changes the discretization error by ~2e-4), 1.62126 at m = 80, 1.62188 at 90,
    1.62287 at 120: it moves by the mesh error of the multiplier, 5.7e-3 from 60 to 80 and
    6e-4 from 80 to 90."""
    fine = continue_shooting("anti-resonance", 1.45, 1.65, m=80, ds=0.04, dw_max=0.03,
                             ds_max=0.25, direction=1)
    assert fine.loses_stability is not None
    assert "Neimark-Sacker" in fine.stability_loss["kind"]
    d = fine.loses_stability - branch.loses_stability
    assert 0 < d < 1e-2  # measured 5.5e-3 (the coarse mesh loses stability early)
    assert math.isfinite(fine.stability_loss["period"])
