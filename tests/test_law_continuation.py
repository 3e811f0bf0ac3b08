"""Continuation in omega0 of a cycle of any bit-rock law (docs/laws.md, "Continuation of the
velocity-weakening cycle"): the law comes from the registry (its modes, stuck and slip
modes, parameter classes, events), not from RGD's names.

The velocity-weakening stick-slip cycle of the vw-stick-slip preset by Newton shooting and
by settled simulations, against long simulations (an independent result: the break-away
intervals and the stuck time of a 600-unit run) and, as omega_s -> 0, against the Coulomb
closed form; the third-party law of tests/plugins (Coulomb friction with stiction at c_v =
0) through its entry point and the CLI, against the closed form itself. Measured numbers in
the comments are from runs on this machine (deterministic)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from fmu_drill_analyzers.coupled_continuation import continue_coupled, settled_summary
from fmu_drill_analyzers.coupled_section import stuck_fraction, trajectory_section
from fmu_drill_analyzers.coupled_shooting import (
    CoupledShooting,
    continue_shooting,
    coupled_summary,
    start_from_simulation,
)

from fmu_drill.cli import main
from fmu_drill.numerics.coupled_integrator import CoupledOptions, simulate
from fmu_drill.physics.coupled import as_dimensionless, load_preset
from fmu_drill.physics.laws import get
from fmu_drill.physics.laws.base import rest_history
from fmu_drill.physics.laws.velocity_weakening import coulomb_cycle

VW = as_dimensionless(load_preset("vw-stick-slip"))  # omega0 1.778, tq 10.27, ws 0.889


@pytest.fixture(scope="module")
def vw_branch():
    """The preset's stick-slip cycle by shooting (m = 40: the window's knots do not act on a
    law without delay) on [1.2, 2.6]: 35 points, 3.3 s measured."""
    return continue_shooting("vw-stick-slip", 1.2, 2.6, m=40, ds=0.1, dw_max=0.2, ds_max=0.5)


def _settled_cycle(p, t_end: float = 600.0):
    """(period, stuck fraction) of a long simulation from the law's default history: the
    last break-away interval, the stuck time over the last ten periods."""
    tr = simulate(p, CoupledOptions(), t_end)
    times, _ = trajectory_section(tr, True)
    assert times.size > 12 and np.ptp(np.diff(times)[-10:]) < 1e-9  # settled (2.6e-10)
    return float(np.diff(times)[-1]), stuck_fraction(tr.t, tr.mode, tr.law, times[-11],
                                                     times[-1])


def test_vw_cycle_by_shooting_is_the_long_simulations_cycle(vw_branch):
    """Every point converged and superstable (the stick collapses every perturbation but the
    trivial ones: the others are 0 to the finite differences' noise, <= 6.4e-7); period and
    stuck fraction of every third point against 600-unit simulations: measured |dT| <=
    2.3e-10, |d fraction| <= 1.2e-11 (both runs have the integrator's RK4 error, h = 0.01;
    the difference is the grid's phase at the events)."""
    pts = vw_branch.points
    w = np.array([q.value for q in pts])
    assert w.min() < 1.25 and w.max() > 2.5 and np.all(np.diff(w) > 0)
    assert "omega0 left" in vw_branch.ends[0].reason and "omega0 left" in vw_branch.ends[1].reason
    for q in pts:
        assert q.residual < 1e-9 and q.stable and q.max_multiplier < 1e-5
        assert q.measures["events"] == ["slip->stick", "stick->slip"]
        assert q.measures["min_bit_speed"] == 0.0  # at rest while stuck, never backwards
    T = np.array([q.period for q in pts])
    frac = np.array([q.measures["stick_fraction"] for q in pts])
    assert np.all(np.diff(T) < 0) and np.all(np.diff(frac) < 0)  # both fall with omega0
    for q in pts[::3]:
        T_sim, f_sim = _settled_cycle(replace(VW, omega0=q.value))
        assert abs(q.period - T_sim) < 5e-10  # measured <= 2.3e-10
        assert abs(q.measures["stick_fraction"] - f_sim) < 5e-11  # measured <= 1.2e-11
    s = coupled_summary(vw_branch, VW.omega0)
    assert s["loses_stability"] is None and s["lower_end"] is None and s["n_unstable"] == 0


def test_vw_cycle_by_settled_simulations_is_the_shooting_cycle():
    """The settled corrector on the same cycle (section: the break-aways; no Floquet
    multipliers through stick): three points 0.3 apart, each against shooting at its
    omega0 (measured |dT| <= 4e-10, |d fraction| <= 2e-11)."""
    br = continue_coupled("vw-stick-slip", 1.4, 2.1, dw=0.3)
    assert [round(q.value, 6) for q in br.points] == [round(VW.omega0 + k * 0.3, 6)
                                                      for k in (-1, 0, 1)]
    sh = CoupledShooting(VW, m=40)
    for q in br.points:
        assert q.stable and q.measures["settled"] and math.isnan(q.max_multiplier)
        z, T, mesh, dphi = start_from_simulation(sh, q.value, 100.0)
        sol = sh.solve(z, T, q.value, mesh, dphi=dphi)
        assert abs(q.period - sol.point.period) < 1e-9  # measured <= 4e-10
        d_frac = q.measures["stick_fraction"] - sol.point.measures["stick_fraction"]
        assert abs(d_frac) < 5e-11  # measured <= 2e-11
    s = settled_summary(br, VW.omega0)
    assert s["starts_to_stick"] is None and s["stops_sticking"] is None
    assert s["loses_stability"] is None


def test_vw_cycle_tends_to_the_coulomb_closed_form_as_omega_s_falls():
    """omega_s -> 0 is Coulomb friction with stiction: period pi + 2 atan(omega0/dT) + 2
    dT/omega0 and stuck time 2 dT/omega0 (physics.laws.velocity_weakening.coulomb_cycle).
    The shot cycle at omega0 = 1, tq = 5, mu_s = 0.8, mu_c = 0.5: measured errors 0.0498,
    0.0183 (period) and 0.0400, 0.0145 (stuck time) at omega_s t* = 1e-2, 3e-3, falling
    about like omega_s^0.85."""
    law = get("velocity-weakening")
    om0, tq, mus, muc = 1.0, 5.0, 0.8, 0.5
    exact = coulomb_cycle(om0, tq * (mus - muc))
    err_T, err_stick = [], []
    for ws in (1e-2, 3e-3):
        d = law.dim_class(omega0=om0, tq=tq, mu_s=mus, mu_c=muc, ws=ws)
        sh = CoupledShooting(d, m=40)
        z, T, mesh, dphi = start_from_simulation(sh, om0, 40.0, rest_history(d))
        pt = sh.solve(z, T, om0, mesh, dphi=dphi).point
        assert pt.residual < 1e-9 and pt.max_multiplier < 1e-5
        err_T.append(pt.period - exact["period"])
        err_stick.append(pt.measures["stick_fraction"] * pt.period - exact["stick"])
    assert 0.0 < err_T[1] < 0.02 and 0.0 < err_stick[1] < 0.016
    assert err_T[0] / err_T[1] > 2.4 and err_stick[0] / err_stick[1] > 2.4


def _coulomb_preset(folder):
    path = folder / "coulomb.toml"
    path.write_text('[preset]\nkind = "dimensionless"\nlaw = "coulomb-viscous"\n'
                    'description = "Coulomb friction with stiction (c_v = 0)"\n[params]\n'
                    "omega0 = 0.8\ntq = 4.0\nmu_s = 0.9\nmu_c = 0.6\ncv = 0.0\n")
    return path


def test_third_party_law_continued_through_the_cli_is_the_closed_form(third_party, capsys):
    """The third-party law (registered through its entry point; nothing in fmu_drill names
    it) at c_v = 0 is Coulomb friction with stiction: its steady rotation is a centre that
    small perturbations never leave, so the branch starts from the bit at rest
    (``--from-rest``). Both correctors through ``fmu-drill continuation``: every point's
    period and stuck fraction are the closed form (measured 4.2e-10 and 2.6e-11: the
    integrator's error)."""
    preset = str(_coulomb_preset(third_party))
    argv = ["continuation", "--model", "coupled", "--preset", preset, "--omega-min", "0.8",
            "--omega-max", "1.6", "--m", "40", "--dw", "0.2", "--from-rest", "--json",
            "--no-progress"]
    dT = 4.0 * (0.9 - 0.6)
    for corrector in ("shooting", "simulation"):
        assert main(argv + ["--corrector", corrector]) == 0
        out = json.loads(capsys.readouterr().out)
        pts = out["points"]
        assert len(pts) >= 4 and pts[0]["value"] <= 0.8 + 1e-9 and pts[-1]["value"] > 1.55
        for q in pts:
            exact = coulomb_cycle(q["value"], dT)
            assert abs(q["period"] - exact["period"]) < 1e-9  # measured 4.2e-10
            assert abs(q["measures"]["stick_fraction"] - exact["stick_fraction"]) < 5e-11  # 2.6e-11
            assert q["stable"]
    # without --from-rest the small perturbation stays on the centre: no cycle, one line
    assert main(argv[:-3] + ["--json", "--no-progress"]) != 0
    assert "no cycle" in capsys.readouterr().err


def test_cli_continues_the_vw_cycle_with_both_correctors(capsys):
    for corrector in ("shooting", "simulation"):
        assert main(["continuation", "--model", "coupled", "--preset", "vw-stick-slip",
                     "--omega-min", "1.7", "--omega-max", "1.9", "--m", "40", "--dw", "0.05",
                     "--corrector", corrector, "--json", "--no-progress"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["base"]["tq"] == pytest.approx(VW.tq) and out["loses_stability"] is None
        assert all(q["measures"]["stick_fraction"] > 0.4 for q in out["points"])


def test_from_rest_is_refused_for_a_law_with_delay(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["continuation", "--model", "coupled", "--preset", "anti-resonance",
                 "--from-rest"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "from-rest" in err[0] and "rgd" in err[0]
    assert not list(tmp_path.iterdir())
