"""Breaking points of the state-dependent delay (coupled kernel): where they are stepped on, the
bounded queue, and the convergence order they restore across events.

An event at t_e leaves a derivative jump that the delayed terms carry again when sigma(t) =
t - tau_n(t) passes t_e, i.e. when the delayed bit angle theta(t) - 2 pi/n reaches theta(t_e)
(10). The kernel steps on these points (levels 1-3); without them RK4 drops to order ~3 across
events (measured before the change: orders 2.6 and 3.1 on anti-resonance, 3.1 on stick-slip,
at the same steps as below; docs/coupled-model.md section 7).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fmu_drill.numerics.coupled_kernel as K
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions
from fmu_drill.physics.coupled import DimParams, load_preset

H0 = 0.01


def _states(p: DimParams, h: float, times) -> tuple[np.ndarray, int]:
    it = CoupledIntegrator(p, CoupledOptions(h=h), record_stride=0)
    z = []
    for t in times:
        it.advance(t)
        z.append(it.state[:4].copy())
    return np.array(z), len(it.recorded()[1])


@pytest.mark.parametrize("name", ["anti-resonance", "stick-slip"])
def test_order_four_at_fixed_times_across_events(name):
    """State (u, u', phi, phi') at t = 1, 2, .., 20 under step halving, against h0/128.

    Both runs cross ~50-90 events (sliding entries and exits; anti-resonance also sticks at
    t = 13.1). Measured errors at h0/4, h0/8, h0/16: 6.9e-5, 4.7e-6, 3.0e-7 (anti-resonance),
    6.1e-6, 4.2e-7, 2.7e-8 (stick-slip): orders 3.89/3.98 and 3.86/3.94, approaching 4 from
    below. 3.7 allows for that pre-asymptotic drift and still fails the kernel without breaking
    points (2.60/3.11 and 4.09/3.09 there).
    """
    p = load_preset(name)
    times = np.arange(1.0, 20.0 + 1e-9, 1.0)
    ref, nref = _states(p, H0 / 128, times)
    errs = []
    for k in (2, 3, 4):
        z, nev = _states(p, H0 / 2 ** k, times)
        assert nev == nref > 40  # the same event sequence: the differences are the method's
        errs.append(np.abs(z - ref).max())
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert min(orders) >= 3.7, (errs, orders)


def test_period_of_the_settled_anti_resonance_cycle_converges_at_order_four():
    """Mean period over t in [1000, 1100] (86 cycles, from the V+ -> sliding events, located to
    1e-13): differences 1.65e-9, 1.18e-10, 7.1e-12 between h = 0.0025 .. 0.0003125, orders
    3.81 and 4.05 (without breaking points 4.18 and 2.52: the error then depends on where the
    jumps fall in the grid). The same grid-phase error shows as cycle-to-cycle jitter of the
    period on a settled cycle: 2.3e-9 at h = 0.0025 (1.9e-6 without breaking points)."""
    p = load_preset("anti-resonance")
    periods, jitter = [], []
    for h in (0.0025, 0.00125, 0.000625, 0.0003125):
        it = CoupledIntegrator(p, CoupledOptions(h=h), record_stride=0)
        it.advance(1100.0)
        ev = it.recorded()[1]
        te = ev[(ev[:, 1] == 0) & (ev[:, 2] == 2) & (ev[:, 0] >= 1000.0), 0]
        assert te.size > 80
        periods.append((te[-1] - te[0]) / (te.size - 1))
        jitter.append(np.ptp(np.diff(te)))
    assert periods[-1] == pytest.approx(1.15975346, abs=1e-8)
    d = np.abs(np.diff(periods))
    orders = np.log2(d[:-1] / d[1:])
    assert orders.min() >= 3.7, (d, orders)
    assert jitter[0] < 2e-8  # settled and free of grid-phase noise (2.3e-9 measured)


def test_the_kernel_steps_where_the_delayed_angle_reaches_each_event():
    """For every event inside the kept history, a node sits where theta(t) - 2 pi/n equals the
    event's bit angle theta(t_e) (to the location tolerance 1e-10 (1 + |theta|))."""
    p = load_preset("anti-resonance")
    it = CoupledIntegrator(p, record_stride=0)
    it.advance(60.0)
    n = int(it.S[K.S_N])
    th = p.omega0 * it.HT[:n] + it.HY[:n, K.C_PHI]
    ev = it.recorded()[1]
    th_e = p.omega0 * ev[:, 0] + ev[:, 7]
    target = th_e + 2 * math.pi / p.n
    inside = (target > th[0]) & (target < th[-1])
    assert inside.sum() >= 3
    gap = np.array([np.abs(th - x).min() for x in target[inside]])
    assert gap.max() < 4e-10 * (1 + np.abs(target[inside]).max())


def test_frozen_delay_steps_on_t_e_plus_k_tau_like_the_axial_kernel():
    p = load_preset("anti-resonance")
    it = CoupledIntegrator(p, CoupledOptions(frozen=True), record_stride=0,
                           span=1.2 * p.tau_n0)
    it.advance(20.0)
    n = int(it.S[K.S_N])
    ht = it.HT[:n]
    te = it.recorded()[1][:, 0]
    pts = np.concatenate([np.append(te, 0.0) + k * p.tau_n0 for k in (1, 2, 3)])
    pts = pts[(pts > ht[0]) & (pts < ht[-1])]
    assert pts.size >= 3
    assert max(np.abs(ht - x).min() for x in pts) < 1e-9


def test_breaking_point_nodes_are_not_recorded():
    """Recorded nodes are grid points k h, events and advance ends only (so a record at the
    communication points of the FMU has the nodes the core has)."""
    p = load_preset("stick-slip")
    it = CoupledIntegrator(p, record_stride=1)
    it.advance(10.0)
    out, ev = it.recorded()
    t = out[:, K.O_T]
    on_grid = np.abs(t / it.h - np.round(t / it.h)) < 1e-6
    at_event = np.isin(t, ev[:, 0])
    assert np.all(on_grid | at_event)
    assert int(it.S[K.S_BPHIT]) > 2 * len(ev)  # yet the kernel did step on them


def test_queue_is_bounded_and_keeps_the_lowest_levels():
    FS = np.zeros(K.N_FS)
    S = np.zeros(K.N_SINT, dtype=np.int64)
    for i in range(K.N_BP):
        K.push_breaking_point(FS, S, float(i), 1 + i % K.N_BP_LEVELS)
    assert S[K.S_NBP] == K.N_BP and S[K.S_BPDROP] == 0
    K.push_breaking_point(FS, S, float(K.N_BP - 1), 1)  # same phase: merged, lower level kept
    assert S[K.S_NBP] == K.N_BP and S[K.S_BPL + K.N_BP - 1] == 1
    K.push_breaking_point(FS, S, 100.0, 1)  # full: evicts the newest highest-level entry
    lv = S[K.S_BPL:K.S_BPL + K.N_BP]
    xb = FS[K.FS_BP:K.FS_BP + K.N_BP]
    assert S[K.S_NBP] == K.N_BP and S[K.S_BPDROP] == 1
    assert xb[-1] == 100.0 and lv[-1] == 1 and np.all(np.diff(xb) > 0)
    assert np.sum(lv == K.N_BP_LEVELS) == K.N_BP // K.N_BP_LEVELS - 2  # merged, evicted
    K.push_breaking_point(FS, S, 101.0, K.N_BP_LEVELS)  # nothing of a higher level: dropped
    assert FS[K.FS_BP + K.N_BP - 1] == 100.0 and S[K.S_BPDROP] == 2


@pytest.mark.parametrize("name", ["anti-resonance", "stick-slip", "bit-bouncing"])
def test_presets_never_fill_the_queue(name):
    """Pending points stay inside the delay window: at most 27 of 72 on the presets (bit
    bouncing: the level-1 points are carried along while off bottom, where the surface keeps
    their kinks; 18 before that, of 48)."""
    it = CoupledIntegrator(load_preset(name), record_stride=0)
    most = 0
    for k in range(1, 301):
        it.advance(0.5 * k)
        most = max(most, int(it.S[K.S_NBP]))
    assert it.S[K.S_BPDROP] == 0 and 0 < most <= K.N_BP // 2


def test_a_sampled_weight_input_queues_nothing_and_keeps_order_four():
    """The string's weight on bit, held over each 1 ms communication step (well-3km, 10 s, into
    stick-slip: the weight swings by 24 kN): per-step jumps of 5e-6 (median) to 4.5e-4
    (largest) in w_in, below ``W_JUMP_TRACK``, leave their delayed images untracked. Before,
    each queued a breaking point: the queue filled and dropped 9944 points in these 10 s
    (100785 in 100 s) at 1.28x the RK4 steps; tracking them all (a queue of 4096) took 3.9x the
    steps and changed the bit speed by 1.5e-12 of its scale over 2 s, against 5.2e-11 for the
    integrator's own error at the same h (docs/coupled-model.md section 7). The bit step's
    error (the string and the communication step held) against h/16 keeps order 4: measured
    3.52e-5, 1.69e-6 at h, h/2 (order 4.38; 4.37 before, with the drops); a bound of 3.7 fails
    an order-3 error from the untracked images."""
    from fmu_drill.numerics.drilling_system import DrillingSystem

    runs = {}
    for div in (1, 2, 16):
        s = DrillingSystem.from_preset("well-3km", h_bit=1e-3 / div)
        r = s.run(10.0)
        S = s.bit.integrator.S
        assert S[K.S_BPDROP] == 0 and S[K.S_BPHIT] < 100  # the events' points only (43)
        assert np.ptp(r["wob"]) > 0.4 * s.bit_params.W0  # the weight does move
        runs[div] = np.column_stack([r["omega_bit"], r["rop"], r["wob"]])
    scale = np.abs(runs[16]).max(axis=0)
    e1, e2 = (np.max(np.abs(runs[d] - runs[16]) / scale) for d in (1, 2))
    assert math.log2(e1 / e2) > 3.7, (e1, e2)


@pytest.mark.parametrize("jump, tracked", [(0.5 * K.W_JUMP_TRACK, False),
                                           (2.0 * K.W_JUMP_TRACK, True)])
def test_a_weight_step_above_the_threshold_is_a_breaking_point(jump, tracked):
    """A step input (w_in jumping by more than W_JUMP_TRACK at once) queues its breaking point
    at the current bit angle, as an event does; a smaller jump does not."""
    it = CoupledIntegrator(load_preset("anti-resonance"), record_stride=0)
    it.advance(2.0)
    nb = int(it.S[K.S_NBP])
    it.set_weight(float(it.P[K.P_WIN]) + jump)
    assert int(it.S[K.S_NBP]) == nb + (1 if tracked else 0)
    if tracked:
        n = int(it.S[K.S_N]) - 1
        xb = K.delay_phase(float(it.HT[n]), float(it.HY[n, K.C_PHI]), it.P)
        assert it.FS[K.FS_BP + nb] == pytest.approx(xb, abs=1e-12)
