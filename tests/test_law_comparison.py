"""The two bit-rock laws compared (studies/law_comparison.py, the main job's stage ``laws``;
docs/laws.md, "The two laws compared"): the closed form of the velocity-weakening bit's
linearised steady rotation against the law's own Jacobian and against simulated growth
rates, the coefficient rule against the RGD torques it is built from, the stage's stick-slip
numbers against Newton shooting (an independent method), the RGD crossing against simulated
rates either side, and the stage's summary line, report section and claims. Measured numbers
in the comments are from runs on this machine (deterministic)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmu_drill_analyzers.coupled_shooting import CoupledShooting, start_from_simulation

from fmu_drill.physics.coupled import load_preset
from fmu_drill.physics.laws import get
from fmu_drill.physics.laws.base import rest_history
from fmu_drill.physics.laws.velocity_weakening import SLIP, steady_rotation_roots
from fmu_drill.studies import law_comparison as L
from fmu_drill.studies.pipeline import write_job
from fmu_drill.studies.report import REPRODUCED, claims_table
from fmu_drill.studies.results import LawComparisonResult, MainJob, StageRecord

VW = get("velocity-weakening")
FIELD = load_preset("field")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The stage's comparison with its figure (about 8 s)."""
    out = tmp_path_factory.mktemp("laws")
    return out, L.compare_laws(out)


@pytest.mark.parametrize("omega0, tq, mu_s, mu_c, ws", [
    (1.862, 10.27, 0.708, 0.465, 0.889),  # the stage's BHA at 20 rpm (|c| < 2: a pair)
    (3.0, 4.0, 0.9, 0.3, 2.0),
    (0.5, 10.0, 1.5, 0.5, 0.5),  # c = -7.4: two real roots, both positive
])
def test_closed_form_roots_are_the_eigenvalues_of_the_laws_jacobian(omega0, tq, mu_s, mu_c,
                                                                     ws):
    """The law's slip Jacobian (physics.laws.velocity_weakening.jacobians, the Floquet
    analysis's) at steady rotation, its (phi, phi') block with phi_top held: its
    eigenvalues are the closed form (measured 1e-15)."""
    d = VW.dim_class(omega0=omega0, tq=tq, mu_s=mu_s, mu_c=mu_c, ws=ws)
    A, _, _ = VW.jacobians(SLIP, 0.0, 0.0, 0.0, 0.0, 0.0, VW.param_vector(d, 0.01, 1e6))
    eig = np.sort_complex(np.linalg.eigvals(A[2:4, 2:4]))
    closed = np.sort_complex(np.array(steady_rotation_roots(omega0, tq, mu_s, mu_c, ws)))
    assert np.max(np.abs(eig - closed)) < 1e-12 * (1.0 + np.max(np.abs(closed)))
    assert min(z.real for z in closed) > 0.0  # velocity weakening: unstable at every speed


@pytest.mark.parametrize("rpm", [20.0, 35.0])
def test_vw_growth_rate_in_simulation_is_the_closed_form(rpm):
    """A perturbation of 1e-6 omega0 followed while it grows 1000-fold: the slope of log |phi'|
    at its peaks is the closed form's Re s (measured 2.2e-6 relative at 20 rpm)."""
    d = L.vw_params(FIELD, 0.708, 0.465, L.OMEGA_S, rpm).to_dimensionless()
    closed = L.vw_growth_closed(d)
    assert abs(L.vw_growth_measured(d) / closed - 1.0) < 1e-5


def test_coefficient_rule_reproduces_the_rgd_torques(study):
    """mu_c: the VW bit's steady torque at the highest speed is the RGD bit's T0; mu_s: its
    static torque is the RGD bit's largest torque at the lowest speed (to round-off)."""
    _, res = study
    assert res["T_static"] == res["rgd"]["torque_max"][0]
    W0R = FIELD.W0 * FIELD.a * FIELD.gamma
    assert abs(W0R * res["mu_s"] / res["T_static"] - 1.0) < 1e-14
    top = L.vw_params(FIELD, res["mu_s"], res["mu_c"], L.OMEGA_S, res["speeds_rpm"][-1])
    assert abs(top.T0 / FIELD.T0 - 1.0) < 1e-13
    assert res["mu_s"] > res["mu_c"] > 0.0 and FIELD.T0 == res["T0_rgd"]


@pytest.mark.parametrize("rpm", [20.0, 60.0, 200.0])
def test_stage_vw_cycle_is_the_shooting_cycle(study, rpm):
    """The stage measures the settled run's fundamental period and the stuck fraction of the
    second half (not a whole number of cycles); Newton shooting (m = 40) on the same cycle:
    measured period differences 1.4e-4, 8.5e-6, 8.7e-5 relative and stuck fractions 6.6e-3,
    7.3e-4, 5.8e-4 at 20, 60, 200 rpm."""
    _, res = study
    i = res["speeds_rpm"].index(rpm)
    d = L.vw_params(FIELD, res["mu_s"], res["mu_c"], L.OMEGA_S, rpm).to_dimensionless()
    sh = CoupledShooting(d, m=40)
    z, T, mesh, dphi = start_from_simulation(sh, d.omega0, 60.0, rest_history(d))
    pt = sh.solve(z, T, d.omega0, mesh, dphi=dphi).point
    assert pt.residual < 1e-9 and pt.stable
    assert abs(res["vw"]["period_ratio"][i] / (pt.period / (2 * math.pi)) - 1.0) < 3e-4
    assert abs(res["vw"]["stick_fraction"][i] - pt.measures["stick_fraction"]) < 1e-2


def test_stage_numbers(study):
    """What the report states: the VW bit sticks at every speed, falling from 40 % to 7.4 %,
    its period from 1.236 to 1.0026 x 2 pi sqrt(I/C); the RGD bit sticks only in 40-110 rpm
    (<= 11.6 %), its period within 2.5 %; RGD's axial mode crosses at 188.035 rpm (its rates
    either side equal simulated ones: measured 3.1e-4), VW is unstable everywhere."""
    out, res = study
    assert (out / "law_comparison.png").stat().st_size > 30_000
    vw, rgd = res["vw"], res["rgd"]
    assert all(r == "stick-slip" for r in vw["regime"])
    assert np.all(np.diff(vw["stick_fraction"]) < 0) and np.all(np.diff(vw["period_ratio"]) < 0)
    assert np.all(np.array(vw["stick_fraction"]) > np.array(rgd["stick_fraction"]))
    assert vw["period_ratio"][0] > 1.2 and 0.0 < vw["period_ratio"][-1] - 1.0 < 5e-3
    stuck = [r for r, f in zip(res["speeds_rpm"], rgd["stick_fraction"], strict=True) if f > 0]
    assert stuck == [40.0 + 10.0 * k for k in range(8)]
    assert max(abs(x - 1.0) for x in rgd["period_ratio"]) < 0.03
    assert abs(res["rgd_loses_stability_rpm"] - 188.0350) < 1e-3
    assert res["rgd_growth_max_rel_error"] < 1e-3 and res["vw_growth_max_rel_error"] < 1e-5
    assert min(res["vw_growth_closed"]) > 0.0
    axial = np.array(res["rgd_axial_growth"])
    assert np.all(axial[np.array(res["speeds_rpm"]) < 188.0] > 0)
    assert np.all(axial[np.array(res["speeds_rpm"]) > 188.1] < 0)


def test_stage_line_report_and_claims(study, tmp_path):
    """The typed result round-trips through summary.json; summary.md and index.html carry
    its line; the report evaluates its three claims, all reproduced."""
    _, res = study
    job = MainJob(str(tmp_path), {"laws": StageRecord("laws", True, res["wall_s"])},
                  {"laws": LawComparisonResult(**res)})
    write_job(job)
    back = MainJob.load(json.loads((tmp_path / "summary.json").read_text()))
    assert isinstance(back.laws, LawComparisonResult) and back.laws.mu_s == res["mu_s"]
    line = back.laws.headline()
    assert "sticks at every speed" in line and "188.04 rpm" in line
    assert line in (tmp_path / "summary.md").read_text()
    assert 'id="laws"' in (tmp_path / "index.html").read_text()
    rows = [r for r in claims_table(back) if r["stages"] == ["laws"]]
    assert len(rows) == 3 and all(r["status"] == REPRODUCED for r in rows), rows
