"""The delay-history machinery on problems with exact solutions (MODEL.md section 5)."""

from math import factorial, floor

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.numerics.dde import solve_dde
from fmu_drill.numerics.hermite import hermite_integral, hermite_value


def exact_negative_feedback(t: float) -> float:
    """y' = -y(t - 1), y = 1 on t <= 0: y = sum_j (-1)^j (t - j + 1)^j / j!."""
    return sum((-1) ** j * (t - j + 1) ** j / factorial(j) for j in range(int(floor(t)) + 2))


def _solve(h, t_end):
    return solve_dde(lambda t, y, yd: -yd, 1.0, lambda t: np.array([1.0]), t_end, h)


def test_piecewise_polynomial_solution_on_0_3_is_reproduced_to_round_off():
    # On [0, 3] the solution is a cubic per unit interval; RK4 stepping exactly on the
    # breaking points t = 1, 2 with a cubic Hermite history integrates it exactly.
    sol = _solve(0.1, 3.0)
    s = np.linspace(0.0, 3.0, 301)
    ref = np.where(s <= 1, 1 - s, np.where(s <= 2, 1 - s + (s - 1) ** 2 / 2,
                                           1 - s + (s - 1) ** 2 / 2 - (s - 2) ** 3 / 6))
    assert np.abs(sol(s) - ref).max() < 1e-12


def test_convergence_order_is_four_with_dense_hermite_history():
    # On [0, 8] the pieces reach degree 9, so RK4's truncation error shows: order 4.
    s = np.linspace(0.0, 8.0, 801)
    ref = np.array([exact_negative_feedback(x) for x in s])
    errs = [np.abs(_solve(h, 8.0)(s) - ref).max() for h in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errs[:-1]) / errs[1:])
    assert np.all(np.abs(orders - 4.0) < 0.15), orders


def test_relay_dde_period_and_amplitude_match_the_closed_form():
    mu, a, tau = 0.5, 1.0, 1.0
    period = 2 * tau + (2 / mu) * np.log(2 - np.exp(-mu * tau))
    amplitude = (a / mu) * (1 - np.exp(-mu * tau))
    assert period == pytest.approx(3.327186, abs=1e-6)
    assert amplitude == pytest.approx(0.786939, abs=1e-6)
    sol = solve_dde(lambda t, y, yd: -mu * y - a * np.sign(yd), tau, lambda t: np.array([0.5]),
                    40.0, 0.01, events=[lambda y: y[0]])
    x = sol.y[:, 0]
    idx = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    from scipy.optimize import brentq

    tc = np.array([brentq(lambda s: sol(s)[0], sol.t[k], sol.t[k + 1]) for k in idx])
    # the breaking points make the scheme of order 4; at h = 0.01 the error is ~1e-11
    assert np.abs(np.diff(tc)[-3:] - period).max() < 1e-9
    late = sol.t > 20
    assert x[late].max() == pytest.approx(amplitude, abs=1e-9)
    assert -x[late].min() == pytest.approx(amplitude, abs=1e-9)


def test_hermite_integral_is_exact_for_cubics():
    # the integral of a cubic Hermite interpolant of a cubic equals the cubic's integral
    def p(t):
        return 2 - t + 3 * t**2 - 0.5 * t**3

    def dp(t):
        return -1 + 6 * t - 1.5 * t**2

    t0, t1 = 0.3, 1.7
    assert hermite_value(t0, t1, p(t0), dp(t0), p(t1), dp(t1), 1.1) == pytest.approx(p(1.1),
                                                                                   abs=1e-14)
    def exact(t):
        return 2 * t - t**2 / 2 + t**3 - t**4 / 8

    got = hermite_integral(t0, t1, p(t0), dp(t0), p(t1), dp(t1), 0.5, 1.2)
    assert got == pytest.approx(exact(1.2) - exact(0.5), abs=1e-14)


def test_step_larger_than_delay_is_refused():
    with pytest.raises(ParameterError, match="h"):
        solve_dde(lambda t, y, yd: -yd, 1.0, lambda t: np.array([1.0]), 2.0, 1.5)
