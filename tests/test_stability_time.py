"""The linear roots against the in-process simulation (issue 17 item 4): a small perturbation
of steady drilling grows (decays) at the rightmost root's rate within 2 % and frequency
within 0.5 %, the root of the string as the simulator discretises it (its sections'
represented lengths at the string's cell time)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fmu_drill.numerics.stability import linear_from_preset
from fmu_drill.numerics.stability_check import time_domain_check
from fmu_drill.physics.string import load_string_preset

STEP = 5e-4


def short_damped():
    """A short (200 m of pipe + 120 m of collars), well-damped (k = 5 1/s) string at a low
    cutting stiffness (eps = 10 MPa): steady drilling is stable."""
    p = load_string_preset("well-2km")
    secs = [replace(s, damping=5.0, axial_damping=5.0) for s in p.string.sections]
    secs[0] = replace(secs[0], length=200.0)
    return replace(p, string=replace(p.string, sections=tuple(secs)),
                   bit={**p.bit, "eps": 10e6}, name="short-damped")


@pytest.mark.parametrize("case", ["unstable", "stable", "wall"])
def test_perturbation_follows_the_rightmost_root(case):
    if case == "unstable":
        preset, window, pert, signal = "well-3km", (4.0, 6.5), 1e-7, "rop"
    elif case == "wall":  # the J well with its wall friction (linear_wall)
        preset, window, pert, signal = "well-j-2500", (4.0, 6.5), 1e-7, "rop"
    else:
        preset, window, pert, signal = short_damped(), (12.0, 20.0), 1e-3, "omega_bit"
    lin = linear_from_preset(preset, "softspeed", string_dt=STEP)
    rs = lin.roots(20.0)
    assert rs.certified, rs.reason
    s0 = rs.roots[0]
    assert (s0.real > 0) == (case != "stable") and s0.imag > 0
    d = time_domain_check(preset, s0, window, "softspeed", signal=signal, step=STEP,
                          perturbation=pert)
    print(case, d)
    assert d["vplus"]  # linear regime: the bit stayed on bottom, slipping, in contact
    assert d["re_error"] < 0.02 and d["freq_error"] < 0.005
    assert d["residual"] < 0.05
    grows = d["amplitude"][1] > d["amplitude"][0]
    assert grows == (case != "stable")
    # measured: unstable 2.1389 + 3.2481 Hz against 2.1240 + 3.2401 Hz (0.70 %, 0.25 %);
    # stable -0.7194 + 1.16406 Hz against -0.7214 + 1.16413 Hz (0.27 %, 0.006 %);
    # J well 1.9329 + 3.2501 Hz against 1.9128 + 3.2452 Hz (1.05 %, 0.15 %)
