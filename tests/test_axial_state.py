"""Resumable integration, exact state snapshots, bounded memory, and input validation."""

import math

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.numerics import axial_model as K
from fmu_drill.numerics.integrators import AxialIntegrator, simulate
from fmu_drill.numerics.trajectory import Trajectory
from fmu_drill.physics.axial import AxialParams, MethodOptions

PAPER = AxialParams(4.5, 10.0, 1.0)


@pytest.mark.parametrize("method", ["filippov", "switch", "smooth"])
def test_advancing_in_pieces_equals_one_call(method):
    # the step grid is global (k h), so cutting the run at grid times changes nothing
    o = MethodOptions(method=method, eps=200.0)
    a = AxialIntegrator(PAPER, o)
    a.advance(60.0)
    b = AxialIntegrator(PAPER, o)
    for t in np.arange(1.0, 61.0, 1.0):
        b.advance(t)
    assert np.array_equal(a.state, b.state)
    assert a.steps == b.steps


@pytest.mark.parametrize("method", ["filippov", "switch"])
def test_snapshot_restore_and_serialization_reproduce_a_step_bit_for_bit(method):
    integ = AxialIntegrator(PAPER, MethodOptions(method=method))
    integ.advance(37.3)
    snap = integ.get_state()
    blob = integ.to_bytes()
    integ.advance(52.9)
    ref_state, ref_tr = integ.state, integ.trajectory()
    integ.set_state(snap)
    integ.advance(52.9)
    assert np.array_equal(integ.state, ref_state)
    other = AxialIntegrator(AxialParams(2.0, 1.0, 3.0))  # any instance: state is complete
    other.from_bytes(blob)
    other.params, other.options = integ.params, integ.options
    other.advance(52.9)
    assert np.array_equal(other.state, ref_state)
    tr = other.trajectory()
    assert np.array_equal(tr.t, ref_tr.t) and np.array_equal(tr.y, ref_tr.y)
    assert np.array_equal(tr.events["t"], ref_tr.events["t"])


def test_ten_million_steps_do_not_grow_memory():
    integ = AxialIntegrator(PAPER, MethodOptions(h=0.01), record_stride=0)
    shapes = {k: getattr(integ, k).shape for k in ("HT", "HY", "FS", "OUT", "EV")}
    integ.advance(1.0e5)  # 1e7 steps (plus event steps)
    assert integ.steps >= 10_000_000
    assert {k: getattr(integ, k).shape for k in shapes} == shapes
    # the history buffer is a fixed multiple of one delay (tau/h nodes), compacted in place
    n = integ.S[K.S_N]
    assert integ.HT.shape[0] < 10 * PAPER.tau / 0.01 + 400
    assert integ.HT[n - 1] - integ.HT[0] < integ.HT.shape[0] * 0.01
    assert integ.bounded and abs(integ.invariant()) < 1e-6


def test_trajectory_save_and_load_round_trip(tmp_path):
    tr = simulate(PAPER, t_end=30.0)
    path = tmp_path / "tr.npz"
    tr.save(path)
    back = Trajectory.load(path)
    assert back.params == tr.params and back.options == tr.options
    assert np.array_equal(back.y, tr.y) and np.array_equal(back.mode, tr.mode)
    assert np.array_equal(back.events, tr.events)
    s = np.linspace(0, 30, 97)
    assert np.array_equal(back(s), tr(s))


def test_recorded_events_name_sliding_intervals():
    tr = simulate(PAPER, t_end=40.0)
    kinds = {(int(a), int(b)) for a, b in zip(tr.events["mode_from"], tr.events["mode_to"],
                                              strict=True)}
    assert kinds == {(K.VPLUS, K.SLIDE), (K.SLIDE, K.VPLUS)}
    exits = tr.events[tr.events["mode_from"] == K.SLIDE]
    assert np.allclose(exits["w1"], 0.0, atol=1e-12)  # sliding ends where T+ starts
    entries = tr.events[tr.events["mode_to"] == K.SLIDE]
    assert np.all((entries["w1"] > -PAPER.lambda_) & (entries["w1"] < 0))  # zone U
    assert np.all(entries["w2"] == -PAPER.v0)


@pytest.mark.parametrize(("kwargs", "name"), [
    (dict(tau=0.0, lambda_=1, v0=1), "tau"), (dict(tau=1, lambda_=math.nan, v0=1), "lambda"),
    (dict(tau=1, lambda_=1, v0=-2), "v0"), (dict(tau=math.inf, lambda_=1, v0=1), "tau")])
def test_bad_parameters_raise_errors_naming_the_parameter(kwargs, name):
    with pytest.raises(ParameterError, match=rf"^{name} = .* must be"):
        AxialParams(**kwargs)


@pytest.mark.parametrize(("history", "w1_0", "name"), [
    (np.zeros((3, 2)), None, "history"), (np.array([0.0, np.nan, 1.0]), None, "history"),
    (np.array([1.0]), None, "history"), (None, math.inf, "w1_0")])
def test_bad_initial_data_raise_errors(history, w1_0, name):
    with pytest.raises(ParameterError, match=name):
        AxialIntegrator(PAPER, history=history, w1_0=w1_0)


def test_bad_method_options_raise_errors():
    for kw, name in ((dict(method="euler"), "method"), (dict(h=0.0), "h"), (dict(eps=-1), "eps"),
                     (dict(eta=math.nan), "eta"), (dict(h=2.0), "h")):
        with pytest.raises(ParameterError, match=name):
            MethodOptions(**kw)
    integ = AxialIntegrator(PAPER)
    integ.advance(2.0)
    with pytest.raises(ParameterError, match="t_end"):
        integ.advance(1.0)


def test_transversal_crossings_happen_in_their_zones():
    # lambda = 2, tau = 3: the cycle crosses Sigma downwards in T- (V+ -> V-), comes back up
    # onto Sigma in U and slides, then leaves sliding at w1 = 0 (into V+)
    tr = simulate(AxialParams(3.0, 2.0, 1.0), t_end=100.0)
    ev = tr.events
    down = ev[(ev["mode_from"] == K.VPLUS) & (ev["mode_to"] == K.VMINUS)]
    from_below = ev[(ev["mode_from"] == K.VMINUS) & (ev["mode_to"] == K.SLIDE)]
    exits = ev[ev["mode_from"] == K.SLIDE]
    assert len(down) > 5 and len(from_below) > 5
    assert np.all(down["w1"] < -2.0)
    assert np.all((from_below["w1"] > -2.0) & (from_below["w1"] < 0.0))
    assert np.allclose(exits["w1"], 0.0, atol=1e-12)
    assert np.all(np.abs(ev["w2"][ev["mode_from"] != K.SLIDE] + 1.0) < 1e-12)


def test_plain_python_kernel_matches_the_compiled_one():
    # the FMU runs the kernels without numba: both paths must agree
    import json
    import subprocess
    import sys

    code = ("from fmu_drill.numerics.integrators import simulate;"
            "from fmu_drill.physics.axial import AxialParams;"
            "import json; tr = simulate(AxialParams(3.0, 2.0, 1.0), t_end=12.0);"
            "print(json.dumps([tr.y[-1].tolist(), len(tr.events)]))")
    env = {**__import__("os").environ, "FMU_DRILL_NO_NUMBA": "1"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    y_py, n_py = json.loads(r.stdout)
    tr = simulate(AxialParams(3.0, 2.0, 1.0), t_end=12.0)
    assert n_py == len(tr.events)
    assert np.allclose(y_py, tr.y[-1], rtol=0, atol=1e-12)


def test_history_nodes_with_a_kink_schedule_its_breaking_point():
    from fmu_drill.numerics.integrators import HistoryNodes

    tau = PAPER.tau
    th = np.linspace(-tau, 0.0, 46)
    kink = th[20]
    w2 = 0.2 * np.abs(th - kink)
    left = np.where(th < kink, -0.2, 0.2)
    right = np.where(th <= kink, -0.2, 0.2)
    left[20], right[20] = -0.2, 0.2
    nodes = HistoryNodes(th, w2, left, right)
    assert np.allclose(nodes.breaks(), [kink])
    integ = AxialIntegrator(PAPER, history=nodes)
    pending = integ.FS[K.FS_BP:K.FS_BP + integ.S[K.S_NBP]]
    assert np.any(np.isclose(pending, kink + tau, atol=1e-12))
    integ.advance(2 * tau)
    tr = integ.trajectory()
    assert np.any(np.isclose(tr.t, kink + tau, atol=1e-12))  # a step lands on it
    # the piecewise-linear history is reproduced exactly by its Hermite nodes
    s = np.linspace(-tau, 0, 301)
    assert np.allclose(tr(s), 0.2 * np.abs(s - kink), atol=1e-14)
    with pytest.raises(ParameterError, match="history"):
        AxialIntegrator(PAPER, history=HistoryNodes(th[::-1], w2, left, right))
