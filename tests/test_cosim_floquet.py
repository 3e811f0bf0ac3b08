"""Floquet multipliers of the anti-resonance cycle (coupled model (8)-(11), constant top speed):
the analyzer on a co-simulation record of the DrillBit FMU equals the analyzer on the core
trajectory, and the core multipliers agree with finite differences of the period map."""

from __future__ import annotations

import numpy as np
import pytest
from fmu_drill_analyzers.coupled_floquet import (
    coupled_floquet,
    monodromy,
    monodromy_finite_difference,
    orbit_from_trajectory,
    saltation,
)

from fmu_drill.errors import ParameterError
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions
from fmu_drill.numerics.drillbit_model import field_like_params
from fmu_drill.physics.coupled import STICK, VPLUS, load_preset

H = 0.005  # internal step (dimensionless), also the communication step of the record
M = 53  # history mesh (hs = r/M ~ 0.022)
T_SETTLE = 600.0  # the period spread is ~3e-6 from t ~ 600 on


def _core(h: float):
    p = load_preset("anti-resonance")
    integ = CoupledIntegrator(p, CoupledOptions(h=h), record_stride=1)
    integ.advance(T_SETTLE)
    clean = integ.get_state()
    integ.advance(T_SETTLE + 3.5)
    orb = orbit_from_trajectory(integ.trajectory())
    return p, integ, clean, orb, coupled_floquet(orb, m=M)


@pytest.fixture(scope="module")
def core():
    return _core(H)


def _sorted(mu):
    return mu[np.lexsort((mu.imag, -np.round(np.abs(mu), 6)))]


def test_core_cycle_has_the_two_trivial_multipliers(core):
    _, _, _, _, res = core
    mu = res.multipliers
    err = np.sort(np.abs(mu - 1.0))
    assert res.converged and res.period == pytest.approx(1.15975, abs=1e-4)
    assert err[0] < 1e-12  # depth translation u -> u + c: exact in the scheme
    assert err[1] < 1e-4  # time shift: O(h^2)-accurate (6.7e-5 at h = 0.005)
    pair = mu[np.abs(mu.imag) > 1e-3]
    assert pair.size == 2 and 0.9 < abs(pair[0]) < 1.0  # weakly damped torsional pair
    assert np.sort(np.abs(mu))[-5] < 0.2  # the rest are strongly contracting


def test_core_multipliers_agree_with_finite_differences_of_the_period_map():
    p, integ, clean, orb, res = _core(H / 2)
    d = res.diagnostics
    integ.set_state(clean)
    integ.advance(d["t0"])
    mono = monodromy(orb, d["t0"], res.period, M)
    Mfd = monodromy_finite_difference(integ, res.period, M, mono["r"], mono["breaks"])
    fd = np.linalg.eigvals(Mfd)
    fd = fd[np.argsort(-np.abs(fd))]
    # two multipliers at 1 in the nonlinear period map too
    assert np.sort(np.abs(fd - 1.0))[1] < 5e-4  # 2.2e-4 measured (mesh hs = 0.022)
    # dominant nontrivial multipliers: the torsional pair (|mu| = 0.964) and the real one near
    # -0.119. Measured before the kernel stepped on the breaking points of the delay (where
    # the delayed time crosses past events), their difference depended on the grid phase of
    # the cycle: over six consecutive periods 1.4e-3 to 7.4e-3 at h = 0.005 and 3e-4 to
    # 1.7e-3 at h = 0.0025 (pair), 0.6e-3 to 1e-3 (real); 3e-3 bounds them at h = 0.0025.
    for mu in (res.multipliers, fd):
        assert np.sum(np.abs(mu.imag) > 1e-3) >= 2
    pa = res.multipliers[res.multipliers.imag > 1e-3][0]
    pf = fd[fd.imag > 1e-3][0]
    assert abs(pa - pf) < 3e-3
    ra = res.multipliers[(np.abs(res.multipliers.imag) < 1e-9) & (res.multipliers.real < -0.05)]
    rf = fd[(np.abs(fd.imag) < 1e-9) & (fd.real < -0.05)]
    assert abs(ra[0] - rf[0]) < 3e-3


def test_cosim_record_gives_the_core_multipliers(core):
    from fmu_drill.cosim.master import FmuSpec, Master
    from fmu_drill.cosim.system import SI_NAMES, fmu_dir
    from fmu_drill.cosim.trajectory import orbit_from_cosim, record_names

    p, _, _, orb_c, res_c = core
    si = p.to_si(field_like_params())
    ts = si.t_star
    start = {k: getattr(si, k) for k in SI_NAMES}
    start.update(h_internal=H * ts, perturbation=1.0, omega_top=si.Omega0)
    with Master([FmuSpec("drillbit", fmu_dir() / "DrillBit.fmu", start)], [],
                record=record_names()) as m:
        m.run((T_SETTLE - 2.0) * ts, 10 * H * ts)  # internal steps stay on the grid k h
        rec = m.run((T_SETTLE + 3.5) * ts, H * ts)
    orb_f = orbit_from_cosim(rec, si)
    res_f = coupled_floquet(orb_f, m=M)
    assert res_f.diagnostics["t0"] == pytest.approx(res_c.diagnostics["t0"], abs=1e-11)
    assert res_f.period == pytest.approx(res_c.period, abs=1e-11)  # 2e-12 measured
    # Same nodes (communication step = internal step), same kernel (compiled ahead of time in
    # the FMU, numba here): the inputs differ by the SI round trip (docs/analyzers.md: the
    # multipliers to 1.1e-11 measured)
    mf, mc = _sorted(res_f.multipliers), _sorted(res_c.multipliers)
    assert np.max(np.abs(mf[:6] - mc[:6])) < 5e-11
    assert np.sort(np.abs(res_f.multipliers - 1.0))[0] < 1e-12


def test_saltation_of_sliding_entry_and_refusal_of_other_events():
    p = load_preset("anti-resonance")
    S = saltation(VPLUS, 2, p)
    assert S[1, 1] == 0.0 and S[3, 1] == pytest.approx(-p.beta / p.psi)
    assert np.array_equal(saltation(2, VPLUS, p), np.eye(4))
    with pytest.raises(ParameterError, match="event"):
        saltation(VPLUS, STICK, p)


def test_plugin_is_registered():
    from fmu_drill_analyzers.manager import analyzers, default_manager

    assert "coupled-floquet" in analyzers(default_manager())
