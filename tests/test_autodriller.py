"""The autodriller (issue 16 item 4; physics/autodriller.py, docs/string.md "Autodriller"):
the block released to hold a weight-on-bit or a rate-of-penetration set-point, in the one
coupling of the in-process system."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.numerics.drilling_kernel import A_INT, A_V
from fmu_drill.numerics.drilling_system import DrillingSystem
from fmu_drill.physics.autodriller import AD_ROP, AD_WOB, AutodrillerParams, autodriller_step


def _run(ad, preset="well-3km", t_end=100.0, rpm=60.0):
    s = DrillingSystem.from_preset(preset, controller="softspeed", rpm=rpm, autodriller=ad)
    r = s.run(t_end, record_every=10)
    late = r.t >= t_end / 2
    return s, r, float(np.mean(r["force_bottom"][late])), float(np.mean(r["rop"][late]))


def test_weight_on_bit_set_point_is_held():
    """From steady drilling at W0 = 45 kN the set-point 50 kN: the mean weight on bit over
    the second half within 0.5 % (the weight itself oscillates at the axial modes)."""
    _, _, wob, rop = _run(AutodrillerParams("wob", 50e3))
    assert wob == pytest.approx(50e3, rel=5e-3)
    _, _, wob45, rop45 = _run(AutodrillerParams("wob", 45e3), t_end=20.0)
    assert rop > rop45  # more weight, faster


def test_rate_of_penetration_set_point_is_held():
    _, _, wob, rop = _run(AutodrillerParams("rop", 18.0 / 3600.0))
    assert rop == pytest.approx(18.0 / 3600.0, rel=5e-3)
    assert 45e3 < wob < 50e3


def test_the_weight_limit_takes_over_in_rop_mode():
    """30 m/h asked, the weight limited to 50 kN: the weight settles at the limit (0.5 %) and
    the ROP stays where 50 kN drills (below the set-point)."""
    _, _, wob, rop = _run(AutodrillerParams("rop", 30.0 / 3600.0, wob_max=50e3))
    assert wob == pytest.approx(50e3, rel=5e-3)
    assert rop < 25.0 / 3600.0


def test_set_point_at_the_steady_weight_starts_without_a_bump():
    s, r, wob, _ = _run(AutodrillerParams("wob", 45e3), t_end=5.0)
    v0 = s.bit_params.V0
    assert s._ad[A_V] == pytest.approx(v0, rel=2e-2)
    assert wob == pytest.approx(45e3, rel=5e-3)


def test_rollback_reruns_bit_for_bit():
    s = DrillingSystem.from_preset("well-3km", controller="softspeed", rpm=60.0,
                                   autodriller=AutodrillerParams("wob", 50e3))
    s.run(3.0)
    x = s.get_state()
    a = s.run(5.0).data["force_bottom"].copy()
    s.set_state(x)
    b = s.run(5.0).data["force_bottom"]
    np.testing.assert_array_equal(a, b)


def test_the_law_clamps_and_does_not_wind_up():
    """Clamped at v_max the integrator is frozen; below v_min likewise."""
    v, i = autodriller_step(AD_WOB, 1e-3, 0.0, 0.0, 1.0, 1e5, 1e-3, 1e-3, 0.0, 0.05, 1e6, 0.0)
    assert v == 0.05 and i == 1.0
    v, i = autodriller_step(AD_WOB, 1e-3, 2e5, 0.0, 1.0, 1e5, 1e-3, 1e-3, 0.0, 0.05, 1e6, 0.0)
    assert v == 0.0 and i == 1.0
    # rop mode: the weight limit's error, not the ROP's, when the weight is at the limit
    v, i = autodriller_step(AD_ROP, 1.0, 6e4, 0.0, 0.0, 0.01, 1.0, 0.0, -1.0, 1.0, 5e4, 1e-7)
    assert v == pytest.approx(-1e-3) and i == pytest.approx(-1e-3)
    assert math.isfinite(v)


@pytest.mark.parametrize("kw,name", [
    (dict(mode="torque"), "mode"),
    (dict(mode="wob", setpoint=-1.0), "setpoint"),
    (dict(mode="rop", setpoint=1.0), "setpoint"),
    (dict(kp=-1.0), "kp"),
    (dict(v_min=0.1, v_max=0.05), "v_min, v_max"),
    (dict(wob_max=0.0), "wob_max"),
    (dict(filter_time=math.inf), "filter_time"),
])
def test_bad_settings_are_refused_naming_them(kw, name):
    with pytest.raises(ParameterError, match=name):
        AutodrillerParams(**kw)


def test_the_autodriller_needs_the_bit_on_bottom():
    with pytest.raises(ParameterError, match="autodriller"):
        DrillingSystem.from_preset("well-3km", off_bottom=True,
                                   autodriller=AutodrillerParams())
    s = DrillingSystem.from_preset("well-3km", autodriller=AutodrillerParams())
    assert s.strings.hook == "velocity"
    assert s._ad[A_INT] != 0.0
