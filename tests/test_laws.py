"""Bit-rock laws as units, found through a pluggy hook: the built-ins (rgd, velocity-weakening)
and a third-party law of tests/plugins registered through its entry point, run through the
coupled model, the CLI and the DrillBit FMU; the velocity-weakening law against closed forms."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fmu_drill.cli import main
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions, simulate
from fmu_drill.physics.coupled import load_preset
from fmu_drill.physics.laws import get, law_of, laws
from fmu_drill.physics.laws.velocity_weakening import coulomb_cycle


def _stuck(om0):
    """A history in which the bit has not turned (stuck): theta constant, phi(0) = 0."""
    def hist(s):
        s = np.asarray(s, dtype=float)
        z = np.zeros_like(s)
        return z, z, -om0 * s, -om0 + z
    return hist


def coulomb_period(om0: float, dT: float) -> float:
    """Stick-slip period of a spring-driven inertia with static and kinetic friction (torque
    excess dT = tq (mu_s - mu_c) over the kinetic torque, drive speed om0; t* and C units):
    the closed form of physics.laws.velocity_weakening.coulomb_cycle."""
    return coulomb_cycle(om0, dT)["period"]


# -- the registry -----------------------------------------------------------------------------
def test_builtin_laws_are_found_through_their_entry_points(capsys):
    found = laws()
    assert {"rgd", "velocity-weakening"} <= set(found)
    for name in ("rgd", "velocity-weakening"):
        assert found[name].origin.startswith(name + " (fmu_drill.physics.laws.")
    assert main(["laws", "--json"]) == 0
    listed = {d["name"]: d for d in json.loads(capsys.readouterr().out)}
    rgd = {p["name"]: p for p in listed["rgd"]["parameters"]}
    assert rgd["eps"]["unit"] == "Pa" and rgd["eps"]["min"] == 1e3 and rgd["eps"]["max"] == 1e11
    assert rgd["n"]["integer"] and {"I", "M", "C", "W0", "Omega0"} <= set(rgd)
    vw = {p["name"]: p for p in listed["velocity-weakening"]["parameters"]}
    assert vw["omega_s"]["unit"] == "rad/s" and vw["omega_s"]["min_open"]
    assert listed["velocity-weakening"]["methods"] == ["filippov"]
    assert all(d["origin"] for d in listed.values())


def test_rgd_is_the_default_law():
    p = load_preset("anti-resonance")
    assert law_of(p).name == "rgd"
    assert CoupledIntegrator(p).law is get("rgd")
    assert law_of(load_preset("vw-stick-slip")).name == "velocity-weakening"


@pytest.mark.parametrize("argv, needle", [
    (["coupled", "simulate", "--law", "nosuch"], "--law"),
    (["coupled", "simulate", "--law", "velocity-weakening", "--method", "smooth"], "method"),
    (["coupled", "simulate", "--law", "velocity-weakening", "--set", "mu_c=0.95"], "mu_c"),
    (["coupled", "simulate", "--law", "velocity-weakening", "--set", "omega_s=0"], "omega_s"),
    (["coupled", "simulate", "--law", "velocity-weakening", "--set", "nosuch=1"], "--set"),
    (["coupled", "simulate", "--preset", "anti-resonance", "--law", "velocity-weakening"],
     "--law"),
    (["coupled", "simulate", "--preset", "anti-resonance", "--set", "I=1"], "--preset"),
    (["build", "--law", "nosuch"], "--law"),
])
def test_bad_law_input_is_one_line_and_exit_2(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not list(tmp_path.iterdir())


def test_a_preset_of_an_unknown_law_is_refused(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('[preset]\nkind = "si"\nlaw = "nosuch"\n[params]\n')
    assert main(["coupled", "simulate", "--preset", str(f)]) == 2
    assert "law" in capsys.readouterr().err


# -- the velocity-weakening law ---------------------------------------------------------------
def test_velocity_weakening_breaks_away_exactly_at_the_static_torque():
    """A bit at rest stays at rest while the string torque is inside the static friction:
    from rest at the kinetic torque it breaks away when the spring has wound up dT, at t =
    dT/omega0; the torque at every break-away is the static one; the stuck bit does not creep."""
    law = get("velocity-weakening")
    om0, tq, mus, muc = 1.0, 5.0, 0.8, 0.5
    d = law.dim_class(omega0=om0, tq=tq, mu_s=mus, mu_c=muc, ws=1e-2)
    tr = simulate(d, CoupledOptions(), t_end=40.0, history=_stuck(om0))
    ev = tr.events
    slips = ev[ev["mode_to"] == 0]
    assert abs(slips["t"][0] - tq * (mus - muc) / om0) < 1e-10
    # the string torque at break-away, over C: T0/C + phi_top - phi = tq mu_s
    torque = tq * (muc + (mus - muc) * math.exp(-om0 / 1e-2)) + slips["phi_top"] - slips["phi"]
    assert np.max(np.abs(torque - tq * mus)) < 1e-9
    stuck = tr.mode == 1
    theta = om0 * tr.t + tr.phi
    for a, b in zip(*_runs(stuck), strict=True):
        # at rest: theta = omega0 t + phi constant to the round-off of the sum (no creep)
        assert np.ptp(theta[a:b]) < 4 * np.spacing(np.max(np.abs(theta[a:b])) + 1.0)
        assert np.all(tr.phip[a:b] == -om0)


def _runs(mask):
    """(starts, ends) of the runs of True in mask (ends exclusive)."""
    m = np.concatenate([[False], mask, [False]])
    d = np.diff(m.astype(int))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def test_velocity_weakening_period_tends_to_the_coulomb_closed_form():
    """As omega_s -> 0 mu(omega) becomes mu_c for omega > 0 and mu_s at rest: the stick-slip
    period tends to the closed form (error about linear in omega_s, measured 0.050, 0.0071
    at omega_s t* = 1e-2, 1e-3)."""
    law = get("velocity-weakening")
    om0, tq, mus, muc = 1.0, 5.0, 0.8, 0.5
    exact = coulomb_period(om0, tq * (mus - muc))
    err = []
    for ws in (1e-2, 1e-3):
        d = law.dim_class(omega0=om0, tq=tq, mu_s=mus, mu_c=muc, ws=ws)
        tr = simulate(d, CoupledOptions(), t_end=50.0, history=_stuck(om0))
        ts = tr.events["t"][tr.events["mode_to"] == 1]
        period = np.diff(ts)
        assert period.size >= 4 and np.ptp(period[1:]) < 1e-8  # a periodic cycle
        err.append(period[-1] - exact)
    assert 0.0 < err[1] < 0.01 and err[0] / err[1] > 5.0


def test_velocity_weakening_preset_sticks_and_slips(capsys):
    assert main(["coupled", "simulate", "--preset", "vw-stick-slip", "--json",
                 "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["law"] == "velocity-weakening" and out["regime"] == "stick-slip"
    si = load_preset("vw-stick-slip")
    assert abs(out["torque_max"] - si.W0 * si.R * si.gamma * si.mu_s) < 1e-6 * out["torque_max"]
    assert out["rop"] is None  # no cutting: no rate of penetration


# -- a third-party law ------------------------------------------------------------------------
def test_third_party_law_found_through_its_entry_point(third_party):
    found = laws()
    assert found["coulomb-viscous"].origin == "coulomb-viscous (fmu_drill_example_law)"
    assert {"rgd", "velocity-weakening"} <= set(found)


def test_third_party_law_runs_the_closed_form_stick_slip(third_party):
    """With c_v = 0 the law is Coulomb friction with stiction: the cycle's period is the
    closed form, to the integrator's accuracy (RK4 on the slip's harmonic motion, events
    located on full steps)."""
    law = get("coulomb-viscous")
    om0, tq, mus, muc = 0.8, 4.0, 0.9, 0.6
    d = law.dim_class(omega0=om0, tq=tq, mu_s=mus, mu_c=muc, cv=0.0)
    tr = simulate(d, CoupledOptions(), t_end=60.0, history=_stuck(om0))
    ts = tr.events["t"][tr.events["mode_to"] == 1]
    assert ts.size >= 5
    assert np.max(np.abs(np.diff(ts) - coulomb_period(om0, tq * (mus - muc)))) < 1e-9


def test_third_party_law_runs_through_coupled_simulate(third_party, capsys):
    """Through the CLI with its SI parameters: positive viscous friction (c_v > 0) damps the
    small initial perturbation away, the steady rotation is stable."""
    assert main(["coupled", "simulate", "--law", "coulomb-viscous", "--set", "Omega0=1.0",
                 "--set", "c_v=0.05", "--t-end", "100", "--json", "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["law"] == "coulomb-viscous" and out["regime"] == "equilibrium"
    assert out["stick_fraction"] == 0.0 and out["ssi"] < 1e-3


def test_third_party_law_runs_in_the_drillbit_fmu(third_party, tmp_path):
    """The DrillBit FMU built for the third-party law (its parameters in the model
    description) runs in fmpy in a fresh host and equals the in-process model."""
    from fmu_drill.cosim.build import build_fmus

    out = tmp_path / "fmus"
    build_fmus(out, names=("DrillBit",), law="coulomb-viscous", compiled_kernel=False)
    script = f"""
import json, sys
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmu_drill.numerics.drillbit_model import DrillBitModel
from fmu_drill.physics.laws import get
path = {str(out / "DrillBit.fmu")!r}
md = read_model_description(path)
vr = {{v.name: v.valueReference for v in md.modelVariables}}
params = [v.name for v in md.modelVariables if v.causality == "parameter"]
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName="bit",
              modelIdentifier=md.coSimulation.modelIdentifier)
f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode()
f.setReal([vr["Omega0"], vr["c_v"], vr["perturbation"]], [1.5, 0.02, 1.0])
f.exitInitializationMode()
law = get("coulomb-viscous")
si = law.si_class(**{{r: law.parameters[r].default for r in law.parameters}},
                  I=374.0, M=20000.0, C=473.0, W0=45000.0, Omega0=1.5)
si = type(si)(**{{**si.to_dict(), "c_v": 0.02}})
core = DrillBitModel(si, perturbation=1.0)
diff, law_err = 0.0, 0.0
for k in range(1, 3001):
    f.setReal([vr["omega_top"]], [1.5]); f.doStep((k - 1) * 1e-3, 1e-3)
    core.set_inputs(1.5); core.advance(k * 1e-3)
    w = f.getReal([vr["omega_bit"], vr["torque_bit"]])
    o = core.outputs()
    diff = max(diff, abs(w[0] - o["omega_bit"]), abs(w[1] - o["torque_bit"]) / 1e4)
    # the law's torque W0 R gamma (mu_c + c_v omega) while slipping
    law_err = max(law_err, abs(w[1] - 45000.0 * si.R * si.gamma * (si.mu_c + 0.02 * w[0])))
f.terminate(); f.freeInstance()
print(json.dumps({{"params": params, "diff": diff, "law_err": law_err}}))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"R", "gamma", "mu_s", "mu_c", "c_v", "I", "C", "W0", "Omega0"} <= set(res["params"])
    assert "eps" not in res["params"]
    assert res["diff"] < 1e-9 and res["law_err"] < 1e-9 * 45000.0


def test_third_party_law_runs_through_shooting(third_party):
    """Newton shooting (the coupled shooting point type, anchored where u' = -v0: for a law
    without axial motion, a slip stretch) on the third-party law's stick-slip cycle: the
    closed-form period, and the cycle is superstable (the stick phase collapses every
    perturbation but the two trivial ones: the multipliers other than those are 0 up to the
    finite differences' noise)."""
    from fmu_drill_analyzers.coupled_shooting import CoupledShooting, start_from_simulation

    law = get("coulomb-viscous")
    om0, tq, mus, muc = 0.8, 4.0, 0.9, 0.6
    d = law.dim_class(omega0=om0, tq=tq, mu_s=mus, mu_c=muc, cv=0.0)
    sh = CoupledShooting(d, m=40)
    z, T, mesh, dphi = start_from_simulation(sh, om0, t_settle=60.0, history=_stuck(om0))
    sol = sh.solve(z, T, om0, mesh, dphi=dphi)
    exact = coulomb_period(om0, tq * (mus - muc))
    assert sol.point.residual < 1e-9
    assert abs(sol.point.period - exact) < 1e-8
    assert sol.point.stable and sol.point.max_multiplier < 1e-5
    assert sol.point.measures["events"] == ["slip->stick", "stick->slip"]
