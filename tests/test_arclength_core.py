"""The continuation core on a problem whose special points are known in closed form: the
curve p = 1 - x^2 (X = (x, p), F = x^2 + p - 1), with synthetic Floquet multipliers along
it, so that every detection and location of the core is checked against exact values:

* a fold where p turns: x = 0, p = 1;
* a complex pair of modulus 0.7 + 0.5 (x + 1) through the unit circle (torus): x = -0.4,
  p = 0.84;
* a real multiplier -(0.1 + 0.5 (x + 1)) through -1 (period doubling): x = 0.8, p = 0.36;
* a boundary test 1.2 - x changing sign (terminal): x = 1.2, p = -0.44;
* a corrector that fails beyond x = 1.1, with the boundary 1.1 - x near 0 there: the edge
  located at x = 1.1, p = -0.21.

The secants stop at |t_p| < 1e-10 (fold), ||mu| - 1| < 1e-6 (crossings) and |test| < 1e-6
(boundaries), so the located parameters are good to the test's slope times those: p is
quadratic in x at the fold (1e-20), and dp/dx = -2x elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_drill_analyzers import arclength as core
from fmu_drill_analyzers.branch import Branch, Point


class Toy(core.PointType):
    orbit, parameter, method = "toy", "p", "closed form"
    base: dict = {}
    newton = core.NewtonRules(max_iter=9, contraction=0.5, max_refresh=None)
    natural = core.NewtonRules(max_iter=20, contraction=0.5, max_refresh=None)

    def __init__(self, fail_beyond=math.inf, stick_at=1.2):
        self.fail_beyond, self.stick_at = fail_beyond, stick_at

    def weights(self, X):
        return np.ones(X.size)

    def residual(self, X, frame, ctx, fast):
        if X[0] > self.fail_beyond:
            raise core.Failure("no solution beyond the edge")
        return np.array([X[0] ** 2 + X[1] - 1.0]), None

    def jacobian(self, X, frame, ctx):
        return np.array([[2.0 * X[0], 1.0]])

    def finish(self, X, frame, ctx, info):
        x = float(X[0])
        r = 0.7 + 0.5 * (x + 1.0)
        mu = np.array([r * np.exp(1j), r * np.exp(-1j), -(0.1 + 0.5 * (x + 1.0))])
        mu = mu[np.argsort(-np.abs(mu))]
        mx = float(np.abs(mu).max())
        point = Point("toy", "p", float(X[1]), {"p": float(X[1])}, 1.0, mx < 1.0, mx, "",
                      [[z.real, z.imag] for z in mu], [], "closed form", info["how"],
                      residual=float(info["residuals"][-1]), iterations=info["iterations"],
                      step=info["step"], measures={"x": x})
        return core.Solution(X.copy(), None, self.jacobian(X, None, None), point, mu)

    def boundaries(self, sol):
        x = sol.point.measures["x"]
        return [core.Boundary("starts to stick", self.stick_at - x, 1.0, "x reaches stick_at"),
                core.Boundary("sliding entry", self.fail_beyond - x, 1.0, "the edge")]


def _first(pt):
    X = np.array([-1.0, 0.0])
    t = np.array([0.0, 1.0])
    return core.start(pt, X, None, t, 1e-12)


def _rules(**kw):
    return core.StepRules(ds=0.05, ds_min=1e-4, ds_max=0.1, **kw)


@pytest.fixture(scope="module")
def toy_branch() -> Branch:
    pt = Toy(fail_beyond=math.inf, stick_at=1.2)
    return core.continue_curve(pt, _first(pt), _rules(), 1e-12, (-1.0, 2.0))


def test_fold_located_where_the_parameter_turns(toy_branch):
    (f,) = toy_branch.folds
    assert abs(f.value - 1.0) < 1e-12 and abs(f.measures["x"]) < 1e-9
    assert f.location["converged"] and f.location["test_value"] < 1e-10


def test_torus_and_period_doubling_located_at_their_crossings(toy_branch):
    torus = toy_branch.labelled("torus")
    pd = toy_branch.labelled("period doubling")
    assert len(torus) == 1 and len(pd) == 1
    # ||mu| - 1| < 1e-6 stops the secant: x within 2e-6 of the crossing
    assert abs(torus[0].measures["x"] + 0.4) < 2e-6
    assert abs(torus[0].value - 0.84) < 2e-6 and torus[0].location["stability"] == "loses"
    assert abs(pd[0].measures["x"] - 0.8) < 2e-6 and abs(pd[0].value - 0.36) < 4e-6
    assert "period doubling" in pd[0].location["text"]


def test_terminal_boundary_ends_the_leg_there(toy_branch):
    (stick,) = toy_branch.labelled("starts to stick")
    assert abs(stick.measures["x"] - 1.2) < 1e-6 and abs(stick.value + 0.44) < 3e-6
    assert toy_branch.ends[0].kind == "starts to stick"
    assert max(p.measures["x"] for p in toy_branch.points) < 1.2  # not past it
    # every regular point is on the curve
    x, p = toy_branch.values("x"), toy_branch.values("value")
    assert np.abs(x**2 + p - 1).max() < 1e-12


def test_edge_located_where_the_corrector_starts_to_fail():
    pt = Toy(fail_beyond=1.1, stick_at=5.0)
    br = core.continue_curve(pt, _first(pt), _rules(), 1e-12, (-1.0, 2.0))
    (edge,) = br.labelled("sliding entry")
    assert br.ends[0].kind == "sliding entry"
    assert abs(edge.measures["x"] - 1.1) < 1e-6  # the last converged point, f < 1e-6
    assert abs(edge.location["estimate"] - (1 - 1.1**2)) < 1e-6


def test_range_end_keeps_no_point_outside_and_both_legs_join():
    pt = Toy()
    X = np.array([-0.5, 0.75])
    first = core.start(pt, X, None, np.array([0.0, 1.0]), 1e-12)
    br = core.continue_curve(pt, first, _rules(), 1e-12, (0.5, 2.0), directions=(1, -1))
    p = br.values("value")
    assert p.min() >= 0.5 and [e.kind for e in br.ends] == ["range", "range"]
    x = br.values("x")
    assert np.all(np.diff(x) > 0)  # the second leg reversed before the first: one curve
