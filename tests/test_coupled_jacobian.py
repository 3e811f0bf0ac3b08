"""The Jacobians exported by the SI facade equal central differences of its vector field."""

import numpy as np
import pytest

from fmu_drill.numerics.drillbit_model import DrillBitModel, field_like_params


@pytest.mark.parametrize("t", [1.0, 3.7, 8.2])
def test_exported_jacobians_match_finite_differences_with_the_delay_eliminated(t):
    m = DrillBitModel(field_like_params(), perturbation=1.0)
    m.advance(t)
    x, xd, J = m.state, m.delayed_state(), m.jacobian()
    # at the current point the probe reproduces the state's own derivative Phi' = omega_bit
    f0 = m.vector_field(x, xd, m.params.Omega0)
    assert f0[0] == pytest.approx(x[1], rel=1e-12)
    A, B = np.zeros((4, 4)), np.zeros((4, 4))
    for j in range(4):
        d = 1e-6 * max(1.0, abs(x[j]))
        e = np.zeros(4)
        e[j] = d
        A[:, j] = (m.vector_field(x + e, xd, 0.0) - m.vector_field(x - e, xd, 0.0)) / (2 * d)
        B[:, j] = (m.vector_field(x, xd + e, 0.0) - m.vector_field(x, xd - e, 0.0)) / (2 * d)
    # the field is piecewise linear in the state within a mode (plus the delay solve):
    # central differences are exact up to round-off amplified by 1/d ~ 1e-10
    assert np.abs(A - J["A"]).max() <= 1e-6 * np.abs(J["A"]).max()
    assert np.abs(B - J["B"]).max() <= 1e-6 * np.abs(J["B"]).max()
    assert np.abs(J["B"]).max() > 0  # the delayed terms are really there
    before = m.state.copy()
    m.vector_field(x + 1.0, xd - 1.0, 0.0)
    assert np.array_equal(m.state, before)  # probing leaves the model untouched
