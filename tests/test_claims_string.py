"""Numbers that README.md and docs/string.md state about the well-3km drilling system, each
against an independent derivation: the CFL-1 cell counts from the section lengths and wave
speeds, the buoyed weight and hook load from the geometry, and the controller comparison
with the bit step halved (a number that changes with the step is not a property of the
model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_drill.numerics.drilling_system import DrillingSystem, drilling_metrics
from fmu_drill.physics.string import load_string_preset

G, E, RHO, G0 = 79.3e9, 210e9, 7850.0, 9.80665  # steel (the presets' default), gravity
# well-3km (models/presets/strings/well-3km.toml): (length, od, id) of pipe and collars [m]
SECTIONS = ((2800.0, 0.127, 0.1086), (170.0, 0.17145, 0.07144))


def test_well_3km_cell_counts_are_the_travel_times_over_the_step():
    """README: 934 torsional and 574 axial cells at 1 ms: N_i = round(L_i/(c dt)) per section
    with c = sqrt(G/rho) and sqrt(E/rho)."""
    string = load_string_preset("well-3km").string
    for kind, modulus, want in (("torsional", G, 934), ("axial", E, 574)):
        c = math.sqrt(modulus / RHO)
        n = sum(round(length / (c * 1e-3)) for length, _, _ in SECTIONS)
        assert n == want
        s = DrillingSystem.from_preset("well-3km")
        model = s.string if kind == "torsional" else s.axial
        assert int(np.sum(model.cells_per_section)) == want
    assert string.travel_time_of("axial") == pytest.approx(
        sum(length for length, _, _ in SECTIONS) / math.sqrt(E / RHO), rel=1e-12)


def test_well_3km_buoyed_weight_and_hook_load():
    """docs/string.md: in mud of 1200 kg/m^3 the string weighs 833 kN (984 kN in air) and the
    hook carries 788 kN while drilling at W0 = 45 kN (the damping drag of the steady descent is
    below 0.1 kN)."""
    volume = sum(math.pi / 4 * (od**2 - id_**2) * length for length, od, id_ in SECTIONS)
    buoyed, air = (RHO - 1200.0) * G0 * volume, RHO * G0 * volume
    assert buoyed == pytest.approx(833e3, abs=500) and air == pytest.approx(984e3, abs=500)
    string = load_string_preset("well-3km").string
    assert string.buoyed_weight() == pytest.approx(buoyed, rel=1e-3)
    s = DrillingSystem.from_preset("well-3km")
    r = s.run(0.1)
    assert r["hook_load"][0] == pytest.approx(buoyed - 45e3, abs=100.0)
    assert r["hook_load"][0] == pytest.approx(788e3, abs=500)


# docs/string.md, the comparison table (60 s per run, metrics over the last 30 s): SSI of
# the entries that keep their three digits when the bit's internal step is halved; the 40 rpm
# runs (all controllers) and the stiff PI at 60 rpm change by 3-21 % (1.173 -> 1.008,
# 0.752 -> 0.771, 0.723 -> 0.568; 0.578 -> 0.497), so only their order is a claim
SSI_CONVERGED = {("stiff", 80): 1.098, ("stiff", 100): 0.402, ("softspeed", 60): 0.363,
                 ("softspeed", 80): 0.371, ("softspeed", 100): 0.162, ("ztorque", 60): 0.300,
                 ("ztorque", 80): 0.251, ("ztorque", 100): 0.090}


@pytest.fixture(scope="module")
def comparison():
    """{(controller, rpm, bit step [s]): (metrics, force on the bit min, max [N])}."""
    out = {}
    for c in ("stiff", "softspeed", "ztorque"):
        for rpm in (40, 60, 80, 100):
            for h_bit in (1e-3, 5e-4):
                s = DrillingSystem.from_preset("well-3km", controller=c, rpm=float(rpm),
                                               h_bit=h_bit)
                r = s.run(60.0)
                fb = r["force_bottom"]
                out[c, rpm, h_bit] = (drilling_metrics(r, s.bit_params.a), fb.min(), fb.max())
    return out


def test_absorbing_controllers_lower_stick_slip_severity_from_40_to_100_rpm(comparison):
    """README: on well-3km with the axial string SoftSpeed and ZTorque lower the SSI at every
    set-point from 40 to 100 rpm, at either bit step; the values that are converged in the
    step are the table's; only the stiff PI sticks (at 40 and 80 rpm: 0.30 %, 0.09 % of the
    window), and the weight on bit stays within 29-65 kN around W0 = 45 kN."""
    for rpm in (40, 60, 80, 100):
        for h_bit in (1e-3, 5e-4):
            ssi = {c: comparison[c, rpm, h_bit][0]["ssi"] for c in ("stiff", "softspeed",
                                                                   "ztorque")}
            assert ssi["softspeed"] < ssi["stiff"] and ssi["ztorque"] < ssi["stiff"], (
                rpm, h_bit, ssi)
    for (c, rpm), want in SSI_CONVERGED.items():
        a, b = (comparison[c, rpm, h][0]["ssi"] for h in (1e-3, 5e-4))
        assert abs(a - b) < 5e-4 and abs(a - want) < 5e-4, (c, rpm, a, b, want)
    for (c, rpm, _), (m, lo, hi) in comparison.items():
        stuck = m["stick_fraction"]
        if c == "stiff" and rpm in (40, 80):
            assert 0.0 < stuck < 5e-3, (c, rpm, stuck)
        else:
            assert stuck == 0.0, (c, rpm, stuck)
        assert 29e3 < lo < 45e3 < hi < 65e3, (c, rpm, lo, hi)
    assert comparison["stiff", 80, 1e-3][0]["stick_fraction"] == pytest.approx(9e-4, abs=1e-4)
