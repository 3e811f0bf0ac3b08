"""Each regime preset gives its regime; the paper's descriptions of Fig 2 and of stick-slip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_drill.numerics.coupled_integrator import (
    CoupledOptions,
    default_history,
    default_step,
    simulate,
)
from fmu_drill.numerics.metrics import classify, coupled_metrics, fundamental_period
from fmu_drill.physics.coupled import (
    DimParams,
    as_dimensionless,
    characteristic_roots,
    list_presets,
    load_preset,
    preset_info,
)

REGIME_PRESETS = ("anti-resonance", "stick-slip", "bit-bouncing", "torsional-oscillation",
                  "equilibrium")


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in REGIME_PRESETS:
        p = load_preset(name)
        tr = simulate(p, t_end=preset_info(name)["run"]["t_end"])
        out[name] = (tr, coupled_metrics(tr))
    return out


@pytest.mark.parametrize("name", [n for n in REGIME_PRESETS if n != "bit-bouncing"])
def test_each_regime_preset_gives_its_regime(runs, name):
    assert runs[name][1].regime == name


BOUNCE_MARGIN = 0.2  # off-bottom fraction of the settled window, well above BOUNCE_MIN


@pytest.mark.xfail(strict=True, reason="no robust bit-bouncing set found with the corrected "
                   "carried surface (docs/coupled-model.md section 5): on the preset, t = "
                   "150, off bottom / stuck 71.5 / 16.2 % at the default h, 39.9 / 19.8 % at "
                   "h/2, but 0.1 / 98.9 % with the initial history perturbed by +1e-9 (the "
                   "bit sticks at t = 83 with a 382 L* depth of cut and stays stuck)")
def test_bit_bouncing_preset_bounces_at_both_steps_and_under_perturbation():
    """A chaotic run's label is a property of the parameter set only if it survives step
    halving and a 1e-9 perturbation of the initial history."""
    p = load_preset("bit-bouncing")
    t_end = preset_info("bit-bouncing")["run"]["t_end"]
    h = default_step(p)
    for hh, pert in ((h, 0.0), (h / 2, 0.0), (h, 1e-9)):
        hist = default_history(p, 0.1 * (1.0 + pert), 0.05)
        m = coupled_metrics(simulate(p, CoupledOptions(h=hh), t_end=t_end, history=hist))
        assert m.regime == "bit-bouncing" and m.bounce_fraction > BOUNCE_MARGIN, (hh, pert, m)


def test_anti_resonance_matches_fig2(runs):
    """Small oscillation of phi', one common frequency above the torsional natural one,
    axial period close to 1, and the torsional time scale 2 pi visible in the transient."""
    tr, m = runs["anti-resonance"]
    assert m.ssi < 0.25 and m.stick_fraction == 0.0
    assert m.freq_axial == pytest.approx(m.freq_torsional, rel=1e-3)
    assert m.freq_torsional > 3.0  # well above the natural frequency 1
    assert 0.8 < m.period_axial < 1.5
    s = np.linspace(0.0, 60.0, 6001)
    P = fundamental_period(tr(s, "phip"), s[1] - s[0])
    assert 4.0 < P < 9.0  # slow torsional oscillation (~2 pi) in the transient


def test_stick_slip_torsion_at_natural_frequency_axial_much_faster(runs):
    tr, m = runs["stick-slip"]
    assert m.freq_torsional == pytest.approx(1.0, abs=0.05)
    assert m.ssi > 1.0 and m.stick_fraction > 0.01
    # axial lunges (u' + v0 rising through v0) per torsional period
    sel = tr.t > m.t_settle
    up = tr.up[sel] + tr.params.v0
    lunges = np.count_nonzero((up[:-1] < tr.params.v0) & (up[1:] >= tr.params.v0))
    cycles = (m.t_end - m.t_settle) / m.period_torsional
    assert lunges / cycles > 5
    # the metric counts the same lunges (on the dense output, not on the nodes)
    assert m.freq_axial_lunges > 5 * m.freq_torsional
    assert m.freq_axial_lunges == pytest.approx(2 * np.pi * lunges / (m.t_end - m.t_settle),
                                                rel=0.05)


# docs/coupled-model.md section 5, the preset table (and the stick-slip lunges of the same
# section), to the digits stated: metric -> value
PRESET_TABLE = {
    "anti-resonance": {"ssi": 0.18, "rop_ratio": 1.70, "freq_torsional": 5.418},
    "stick-slip": {"freq_torsional": 0.999, "stick_fraction": 0.0385, "ssi": 1.02,
                   "freq_axial": 0.499, "freq_axial_lunges": 13.5},
    "torsional-oscillation": {"ssi": 0.72, "freq_torsional": 0.988},
}


@pytest.mark.parametrize("name", sorted(PRESET_TABLE))
def test_preset_table_values_are_converged_in_the_step(runs, name):
    """Each number of the table at the default step, and the same at half the step: the
    settled metrics change by less than 1e-3 of their value (measured: at most 5e-4, SSI of
    anti-resonance), so the digits stated are the model's, not the step's."""
    p = load_preset(name)
    fine = coupled_metrics(simulate(p, CoupledOptions(h=default_step(p) / 2),
                                    t_end=preset_info(name)["run"]["t_end"]))
    m = runs[name][1]
    for key, want in PRESET_TABLE[name].items():
        a, b = getattr(m, key), getattr(fine, key)
        assert abs(a - b) <= 1e-3 * abs(b), (key, a, b)
        digits = len(repr(want).split(".")[1])
        assert abs(a - want) <= 0.5 * 10.0 ** -digits + 1e-12, (key, a, want)


def test_anti_resonance_frequency_is_converged_in_the_step():
    """README: the anti-resonance preset's common frequency is 5.418 x natural (axial period
    1.16); over t = 0..1000 the fundamental frequencies change by less than 1e-7 when the step
    is halved (measured 1.4e-8 axial, 1.3e-8 torsional; docs/coupled-model.md section 7,
    benchmarks/bench_coupled.py times the same two runs)."""
    p = load_preset("anti-resonance")
    h = default_step(p)
    m = [coupled_metrics(simulate(p, CoupledOptions(h=hh), t_end=1000.0)) for hh in (h, h / 2)]
    for name in ("freq_axial", "freq_torsional"):
        a, b = getattr(m[0], name), getattr(m[1], name)
        assert abs(a - b) < 1e-7 * b, (name, a, b)
        assert b == pytest.approx(5.418, abs=5e-4)
    assert m[1].period_axial == pytest.approx(1.160, abs=5e-4)  # 1.15975
    assert m[0].regime == m[1].regime == "anti-resonance"


def test_equilibrium_preset_is_linearly_stable_and_others_are_not():
    # docs/coupled-model.md section 4: rightmost roots -0.056 +- 0.972i (the decay of small
    # perturbations at this rate is test_small_perturbations_grow_at_the_rate_of_the_rightmost_
    # root in tests/test_coupled_model.py)
    root = characteristic_roots(load_preset("equilibrium"))[0]
    assert root.real == pytest.approx(-0.056, abs=5e-4)
    assert abs(root.imag) == pytest.approx(0.972, abs=5e-4)
    for name in ("anti-resonance", "stick-slip", "torsional-oscillation"):
        assert characteristic_roots(load_preset(name))[0].real > 0


def test_anti_resonance_drills_faster_than_steady(runs):
    # intermittent loss of frictional contact lowers the mean friction: ROP above V0
    assert runs["anti-resonance"][1].rop_ratio > 1.2


def test_fundamental_period_ignores_strong_harmonics():
    dt = 0.001
    t = np.arange(0, 50, dt)
    x = np.cos(2 * np.pi * t / 1.3) + 0.95 * np.cos(2 * np.pi * 3 * t / 1.3)
    # parabolic peak interpolation on the dt grid: error well below dt/P = 1e-3
    assert fundamental_period(x, dt) == pytest.approx(1.3, rel=1e-4)
    pulses = np.exp(-((t % 1.7) - 0.2) ** 2 / 0.001)  # short lunges: harmonics ~ fundamental
    assert fundamental_period(pulses, dt) == pytest.approx(1.7, rel=1e-4)


def test_classify_criteria():
    assert classify(False, 0, 0, 0.1, 0.1, 1, 1)[0] == "unbounded"
    assert classify(True, 0.1, 0.0, 1.0, 1.0, 1, 1)[0] == "stick-slip"
    assert classify(True, 0.1, 0.2, 1.0, 1.0, 1, 1)[0] == "bit-bouncing"
    assert classify(True, 0.0, 0.0, 1e-4, 1e-4, 1, 1)[0] == "equilibrium"
    assert classify(True, 0.0, 0.0, 0.1, 1.0, 5.0, 5.01)[0] == "anti-resonance"
    assert classify(True, 0.0, 0.0, 0.1, 1.0, 5.0, 1.0)[0] == "torsional-oscillation"
    assert classify(True, 0.0, 0.0, 0.6, 1.0, 1.0, 1.0)[0] == "torsional-oscillation"


def test_presets_are_listed_and_valid():
    names = [n for n, _ in list_presets()]
    assert set(REGIME_PRESETS) | {"field"} <= set(names)
    for n in names:
        p = load_preset(n)
        d = as_dimensionless(p)
        assert math.isfinite(d.tau_n0) and d.omega0 > 0
        if isinstance(d, DimParams):
            assert math.isfinite(d.psi)
