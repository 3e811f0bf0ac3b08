"""The fmpy master: DrillBit alone reproduces the core model; Gauss-Seidel and Jacobi
converge together; rejection by rollback equals halved steps; the exported Jacobian equals
the core's, and probing it with rollback leaves no trace."""

from __future__ import annotations

import numpy as np
import pytest
from test_fmu_build import built_fmus

from fmu_drill.cosim.jacobian_check import check_jacobian
from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.system import CONNECTIONS, RECORD, metrics

H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = built_fmus(tmp_path_factory)
    return d["DrillBit"].parent


def _system(d, algorithm="gauss-seidel", controller=0):
    return Master([FmuSpec("topdrive", d / "TopDrive.fmu", {"controller": controller}),
                   FmuSpec("drillbit", d / "DrillBit.fmu", {"perturbation": 1.0})],
                  CONNECTIONS, algorithm=algorithm, record=RECORD)


def test_drillbit_at_constant_speed_reproduces_the_core_model(fmus):
    """Issue item 8: same model, same communication points. The FMU runs the kernel compiled
    ahead of time, the host the JIT-compiled one (the same source, no fast-math): they agree
    to round-off, 1e-14 relative measured (README: 1e-14)."""
    from fmu_drill.numerics.drillbit_model import DrillBitModel
    from fmu_drill.physics.coupled import load_preset

    p = load_preset("field")
    core = DrillBitModel(p, perturbation=1.0)
    keys = ("omega_bit", "torque_string", "rop", "depth", "t_n")
    ref = []
    for k in range(1, 2001):
        core.set_inputs(7.0)
        core.advance(k * H)
        ref.append([core.outputs()[x] for x in keys])
    ref = np.array(ref)
    with Master([FmuSpec("drillbit", fmus / "DrillBit.fmu",
                         {"perturbation": 1.0, "omega_top": 7.0})], [],
                record=[f"drillbit.{k}" for k in keys]) as m:
        r = m.run(2.0, H)
    got = np.column_stack([r[f"drillbit.{k}"][1:] for k in keys])
    scale = np.max(np.abs(ref), axis=0)
    assert np.max(np.abs(got - ref) / scale) < 1e-13  # 1.1e-14 (rop), others 1e-15


def test_gauss_seidel_and_jacobi_converge_at_first_order(fmus):
    """Both are first-order splittings: their difference at t = 1 s halves with the step."""
    diffs = []
    for h in (4e-3, 2e-3, 1e-3):
        out = []
        for alg in ("gauss-seidel", "jacobi"):
            with _system(fmus, alg) as m:
                r = m.run(1.0, h)
            out.append(r["drillbit.omega_bit"][-1])
        diffs.append(abs(out[0] - out[1]))
    assert diffs[0] > 0
    for a, b in zip(diffs, diffs[1:], strict=False):
        assert 1.6 < a / b < 2.5, diffs


def test_rejected_steps_are_redone_as_half_steps_by_rollback(fmus):
    with _system(fmus) as m:
        plain = m.run(0.4, 2 * H)
    with _system(fmus) as m:
        same = m.run(0.4, 2 * H, reject=lambda a, b, c: False)
    assert same.rejected == 0
    for k in plain.data:
        assert np.array_equal(plain[k], same[k])
    with _system(fmus) as m:
        halved = m.run(0.4, 2 * H, reject=lambda a, b, c: True, max_halvings=1)
    with _system(fmus) as m:
        fine = m.run(0.4, H)
    assert halved.rejected == 200
    for k in ("drillbit.omega_bit", "drillbit.torque_string", "topdrive.omega_top"):
        np.testing.assert_allclose(halved[k], fine[k][::2], rtol=1e-12, atol=1e-9)


def test_exported_jacobian_matches_master_finite_differences_with_rollback(fmus):
    """Issue item 7: J_A_i_j is entry (i, j) of d xdot/d x, x = (phi_bit, omega_bit, depth,
    rop); J_B of d xdot/d x(t - t_n); J_Bu of d xdot/d omega_top. The master takes central
    differences of the FMU's probe around a saved state, at several communication points,
    and restores the state: the next step equals one from a never-probed copy, bit for bit."""
    with _system(fmus) as m:
        for t_check in (1.5, 2.7, 4.1):
            m.run(t_check, H)
            chk = check_jacobian(m)
            assert chk.outputs_unchanged
            assert chk.max_error < 1e-6, chk.error
            A = chk.exported["A"]
            assert A[0].tolist() == [0.0, 1.0, 0.0, 0.0]
            assert A[2].tolist() == [0.0, 0.0, 0.0, 1.0]
            assert np.abs(chk.exported["B"]).max() > 0
            assert np.all(chk.exported["Bu"] == 0.0)  # the speed acts through the top angle


def test_metrics_of_a_short_run(fmus):
    with _system(fmus, controller=1) as m:
        r = m.run(2.0, H)
    s = metrics(r, a=0.108)
    assert s["rop"] > 0 and s["mse"] > 0
    assert 0.0 <= s["stick_fraction"] <= 1.0
    assert s["ssi"] >= 0.0


def test_flags_derived_from_the_recorded_mode_equal_the_boolean_outputs(fmus):
    """The system records drillbit.mode (one Real read) instead of the two Boolean outputs;
    the flags derived from it must equal the Booleans the FMU exports."""
    from fmu_drill.cosim.master import CosimResult
    from fmu_drill.cosim.system import drillbit_flags

    rec = RECORD + ["drillbit.stuck", "drillbit.off_bottom"]
    # a top drive slowed to 1 rad/s makes the field-preset bit stick
    with Master([FmuSpec("topdrive", fmus / "TopDrive.fmu", {"controller": 0,
                                                             "omega_sp": 1.0}),
                 FmuSpec("drillbit", fmus / "DrillBit.fmu", {"perturbation": 1.0})],
                CONNECTIONS, record=rec) as m:
        r = m.run(12.0, H)
    assert r["drillbit.stuck"].sum() > 100
    derived = drillbit_flags(CosimResult(r.t, {"drillbit.mode": r["drillbit.mode"]}, {}, 0, 0,
                                         0.0, "", H))
    assert np.array_equal(derived["drillbit.stuck"], r["drillbit.stuck"])
    assert np.array_equal(derived["drillbit.off_bottom"], r["drillbit.off_bottom"])


# -- statuses: a generic FMU that reports a warning or an error in a chosen call ---------------
NOISY = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Status, Fmi2Variability


class Noisy(Fmi2Slave):
    """y = u + 1; at its third step it logs a warning (mode 0) or an error in doStep (1),
    getReal (2) or setReal (3)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u, self.y, self.mode, self.k = 0.0, 0.0, 0, 0
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed, start=0))

    def do_step(self, current_time, step_size):
        self.k += 1
        self.y = self.u + 1.0
        if self.k == 3 and self.mode == 0:
            self.log("something odd", Fmi2Status.warning)
        if self.k == 3 and self.mode == 1:
            self.log("the step failed", Fmi2Status.error)
            return False
        return True

    def get_real(self, vrs):
        if self.k == 3 and self.mode == 2:
            self.log("cannot read", Fmi2Status.error)
        return super().get_real(vrs)

    def set_real(self, vrs, values):
        if self.k == 3 and self.mode == 3:
            self.log("cannot set", Fmi2Status.error)
        super().set_real(vrs, values)
'''


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    import subprocess
    import sys

    from fmu_drill.cosim.build import guard_library, install_guard

    guard = guard_library()
    if guard is None:
        pytest.skip("no C compiler: the FMI status guard cannot be built")
    d = tmp_path_factory.mktemp("noisy")
    (d / "fmu_drill_test_noisy.py").write_text(NOISY)
    subprocess.run([sys.executable, "-c", "from pythonfmu.builder import FmuBuilder; "
                    "FmuBuilder.build_FMU('fmu_drill_test_noisy.py', dest='.')"],
                   cwd=d, check=True, capture_output=True, timeout=300)
    install_guard(d / "Noisy.fmu", guard)
    return d / "Noisy.fmu"


def _pair(path, mode_a, mode_b=0):
    return Master([FmuSpec("a", path, {"mode": mode_a}), FmuSpec("b", path, {"mode": mode_b})],
                  [("a.y", "b.u"), ("b.y", "a.u")], order=["a", "b"])


def test_a_warning_is_logged_not_fatal(noisy, caplog):
    import logging

    with caplog.at_level(logging.WARNING, logger="fmu_drill.cosim.master"), \
            _pair(noisy, 0) as m:
        res = m.run(6 * H, H)
    assert res.steps == 6
    np.testing.assert_array_equal(res["b.y"][1:], res["a.y"][1:] + 1.0)  # the run went on
    texts = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("a: fmi2DoStep returned warning" in t and "something odd" in t for t in texts)


@pytest.mark.parametrize("mode,call", [(1, "fmi2DoStep"), (2, "fmi2GetReal"),
                                       (3, "fmi2SetReal")])
def test_an_error_status_of_any_call_stops_the_run(noisy, mode, call):
    from fmu_drill.cosim.master import CosimError

    with _pair(noisy, mode) as m, pytest.raises(CosimError) as e:
        m.run(6 * H, H)
    assert f"a: {call} returned error" in str(e.value)


def test_a_refused_parameter_stops_at_initialization_naming_it(fmus):
    from fmu_drill.cosim.master import CosimError

    with pytest.raises(CosimError) as e:
        Master([FmuSpec("drillbit", fmus / "DrillBit.fmu", {"a": -0.1})], [])
    msg = str(e.value)
    assert "fmi2ExitInitializationMode returned error" in msg and "parameter a" in msg, msg
