"""Claims of MODEL.md sections 1 and 7 about the coupled model, checked against independent
computations: the rock surface after a bounce, t_n during stick, the drilling metrics at steady
drilling, and the switch model converging to the Filippov solution."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_drill.numerics.coupled_integrator import (
    CoupledIntegrator,
    CoupledOptions,
    default_history,
    simulate,
    steady_history,
)
from fmu_drill.numerics.metrics import coupled_metrics
from fmu_drill.physics.coupled import AIR, AIRSTICK, STICK, SIParams, load_preset

# torsional-oscillation preset started with a violent axial history (u' = 30 v0 cos(...)): the
# bit lifts off 22 times in t = 0..3 (26 % of t = 0..20 off bottom), never sticks, and the
# motion is not chaotic on that window (order-4 convergence under step halving, below)
KICK = 30.0


def _kicked(h: float, t_end: float):
    p = load_preset("torsional-oscillation")
    it = CoupledIntegrator(p, CoupledOptions(h=h), history=default_history(p, KICK, 0.0))
    it.advance(t_end)
    return p, it, it.trajectory()


def deepest_cut_depth(tr, p, samples: int = 17) -> np.ndarray:
    """Depth of cut over L* at every recorded node, computed from the bit path alone.

    The rock surface at bit angle theta is the deepest point the bit ever reached at an angle
    theta - 2 pi k/n (k = 1, 2, ..; the blades are identical), and the initial history's path
    is its surface. Bit path: absolute depth U/L* = v0 t + u and angle omega0 t + phi, sampled
    on the trajectory's dense output and interpolated linearly in the angle (error O(dt^2)).
    """
    hs, hy, _ = tr.history
    t = tr.t
    sub = np.linspace(0.0, 1.0, samples)[1:-1]
    fine = np.unique(np.concatenate([t, (t[:-1, None] + np.diff(t)[:, None] * sub).ravel()]))
    th = np.concatenate([p.omega0 * hs[:-1] + hy[2, :-1], p.omega0 * fine + tr(fine, "phi")])
    ua = np.concatenate([p.v0 * hs[:-1] + hy[0, :-1], p.v0 * fine + tr(fine, "u")])
    keep = np.concatenate([[True], np.diff(th) > 1e-13])
    th, ua = th[keep], ua[keep]
    th_run = p.omega0 * t[0] + tr.phi[0]
    step = 2 * math.pi / p.n
    out = np.empty(t.size)
    for i in range(t.size):
        target = p.omega0 * t[i] + tr.phi[i] - step
        surface = -math.inf
        while True:
            surface = max(surface, float(np.interp(target, th, ua)))
            if target < th_run:  # reached the initial history: its path is the surface
                break
            target -= step
        out[i] = p.v0 * t[i] + tr.u[i] - surface
    return out


def test_rock_surface_after_a_bounce_is_the_deepest_cut_at_that_angle():
    p, _, tr = _kicked(0.001, 6.0)
    assert len(tr.events) > 50 and tr.mode_fraction([AIR, AIRSTICK]) > 0.1
    err = np.abs(tr.delta - deepest_cut_depth(tr, p))
    # measured at h = 0.002, 0.001, 0.0005: every node within 1.5e-4, 3.7e-5, 9.4e-6 (second
    # order: the linear interpolation of deepest_cut_depth). Before the kernel took the
    # one-sided surface slopes at a kink carried over from an earlier blade, a few isolated
    # nodes were off by up to 2.3e-2, 5.9e-3, 3.4e-3 (99.5 % within the figures above)
    assert err.max() < 1e-4
    # the test can tell: measuring from the airborne path one blade earlier is off by 6.2
    sig = tr.t - tr.tau_n
    ok = sig > 0.0
    airborne = p.v0 * tr.tau_n[ok] + tr.u[ok] - tr(sig[ok], "u")
    assert np.abs(airborne - tr.delta[ok]).max() > 1.0


def test_rock_surface_after_a_bounce_converges_at_every_node():
    """Where a blade passes a surface carried over from an earlier blade while the bit was off
    bottom, the surface has a kink at the old lift-off or landing angle, which the copy does
    not smooth. The kernel steps there (the breaking point is carried along while off bottom)
    and takes each side's slope; before, the node got one slope and the next segment's
    Hermite interpolant spanned the kink: errors 2.3e-2, 5.9e-3, 3.4e-3 at h = 0.002, 0.001,
    0.0005 (under first order) at isolated nodes. Now 9.4e-6 at h = 0.0005 at every node."""
    p, _, tr = _kicked(0.0005, 6.0)
    err = np.abs(tr.delta - deepest_cut_depth(tr, p, 33))
    assert err.max() < 2e-5


def _rop_and_state(h: float, t_end: float):
    p, it, tr = _kicked(h, t_end)
    return p.v0 + (tr.u[-1] - tr.u[0]) / t_end, it.state[:4].copy(), tr


def test_rate_of_penetration_after_bounces_is_positive_and_independent_of_the_step():
    """t = 0..4: 6 lift-offs and landings among 34 events, no stick. Measured differences under
    halving h = 0.002 .. 0.00025: ROP 2.4e-7, 1.5e-8, 9.3e-10; state 6.5e-5, 4.0e-6, 2.3e-7
    (orders 4.0, 4.1)."""
    runs = [_rop_and_state(h, 4.0) for h in (0.002, 0.001, 0.0005)]
    tr = runs[-1][2]
    assert np.count_nonzero(tr.events["mode_to"] == AIR) >= 6  # 6 lift-offs, 34 events
    rops = np.array([r[0] for r in runs])
    assert rops.min() > 0.5  # 1.287 V0
    d = np.abs(np.diff(rops))
    e = np.abs(np.diff(np.array([r[1] for r in runs]), axis=0)).max(axis=1)
    assert d[1] < 5e-8 and np.log2(e[0] / e[1]) > 3.5, (d, e)


@pytest.mark.parametrize("t_end", [6.0, 20.0])
def test_rate_of_penetration_after_bounces_converges_over_longer_runs(t_end):
    """Before the fix of the carried-over surface the kicked run stopped converging between
    t = 4 and 6: state differences 1.7e-3, 7.4e-4, 7.8e-4 at t = 6 under halving h = 0.002 ..
    0.00025. Measured now: 8.7e-5, 5.6e-6, 4.0e-7 at t = 6 (orders 3.95, 3.80) and 3.1e-3,
    2.0e-4, 1.3e-5 at t = 20 (orders 3.99, 3.95; 31 lift-offs by then); ROP differences at
    t = 20 1.6e-4, 9.8e-6, 6.3e-7."""
    runs = [_rop_and_state(h, t_end) for h in (0.002, 0.001, 0.0005)]
    e = np.abs(np.diff(np.array([r[1] for r in runs]), axis=0)).max(axis=1)
    d = np.abs(np.diff([r[0] for r in runs]))
    assert np.log2(e[0] / e[1]) > 3.5 and np.log2(d[0] / d[1]) > 3.5, (e, d)


@pytest.mark.xfail(strict=True, reason="defect (reduced, not removed): on the bit-bouncing "
                   "preset the ROP over the run is not a statistic of an attractor. With the "
                   "stuck-interval slope fix and the re-chosen preset (psi 300, lambda 0.2, "
                   "beta 0.2, v0 1.5): ROP +2.82, +58.8, +1.59 V0 at h = default, 0.001, "
                   "0.0005 (bounce heights 996, 11408, 1673 L*; the h = 0.001 run is labelled "
                   "stick-slip), and +1.38, -0.02 V0 under +-1e-9 history perturbations at the "
                   "default h (the +1e-9 run stays stuck from t = 83). Before: carried "
                   "surface under-sampled in fast airborne passes (docs/coupled-model.md "
                   "section 8); old set ROP +7.80, +2.70, +0.16 V0, +259, +26.8, 0.0 with "
                   "the stuck-interval fix")
def test_bit_bouncing_preset_drills_at_a_step_independent_positive_rate():
    p = load_preset("bit-bouncing")
    rops = [coupled_metrics(simulate(p, CoupledOptions(h=h), t_end=150.0)).rop_ratio
            for h in (None, 0.001, 0.0005)]
    # chaotic: trajectories differ, but a statistic of the attractor must not (20 %)
    assert min(rops) > 0.0 and max(rops) < 1.2 * min(rops), rops


def test_t_n_grows_at_rate_one_during_stick_and_the_bit_does_not_move():
    p = load_preset("anti-resonance")  # sticks once, t = 13.14 .. 14.13
    it = CoupledIntegrator(p, record_stride=1)
    it.advance(20.0)
    tr = it.trajectory()
    ev = tr.events
    (t_in,), (t_out,) = ev[ev["mode_to"] == STICK]["t"], ev[ev["mode_from"] == STICK]["t"]
    sel = (tr.t >= t_in) & (tr.t <= t_out) & (tr.mode == STICK)
    assert sel.sum() > 100 and t_out - t_in > 0.5
    t = tr.t[sel]
    # Phi(t) - Phi(t - t_n) = 2 pi/n with Phi frozen: t - t_n stays, t_n grows like t
    # (measured spread of t_n - t 3.6e-15 over 200 nodes)
    assert np.ptp(tr.tau_n[sel] - t) < 1e-12
    assert tr.tau_n[sel][-1] - tr.tau_n[sel][0] == pytest.approx(t[-1] - t[0], abs=1e-12)
    theta = p.omega0 * t + tr.phi[sel]
    assert np.ptp(theta) < 1e-12 and np.ptp(p.v0 * t + tr.u[sel]) < 1e-12  # Phi, U frozen
    sig = t - tr.tau_n[sel]
    back = p.omega0 * sig + tr(sig, "phi")
    assert np.abs(theta - back - 2 * math.pi / p.n).max() < 1e-9  # dense output: O(h^4)


def _steady_si():
    """Closed forms of MODEL.md section 1 from the raw SI fields of the field preset."""
    # the equilibrium preset's dimensionless set on the field preset's bit, rock and string
    # (linearly stable, so a steady start stays steady), with a 20x lighter BHA inertia so
    # that the mass M = a zeta eps I / (psi C) stays in its range (<= 1e8 kg)
    base = load_preset("field")
    base = SIParams(**(base.to_dict() | {"I": base.I / 20}))
    s = load_preset("equilibrium").to_si(base)
    d0 = (s.W0 - s.n * s.a * s.l * s.sigma) / (s.n * s.a * s.zeta * s.eps)
    V0 = d0 * s.n * s.Omega0 / (2 * math.pi)
    T0 = s.n * s.a**2 * s.eps * d0 / 2 + s.mu * s.gamma * s.a / 2 * s.n * s.a * s.l * s.sigma
    mse = (T0 * s.Omega0 + s.W0 * V0) / (math.pi * s.a**2 * V0)
    return s, d0, V0, T0, mse


def test_section_7_metrics_at_steady_drilling_are_their_closed_forms():
    s, _, V0, _, mse = _steady_si()
    p = s.to_dimensionless()
    tr = simulate(p, t_end=100.0, history=steady_history)
    m = coupled_metrics(tr, si=s)
    assert m.ssi < 1e-9 and m.stick_fraction == 0.0 and m.bounce_fraction == 0.0
    assert m.rop == pytest.approx(V0, rel=1e-9)
    assert m.mse == pytest.approx(mse, rel=1e-9)
    assert m.omega_bit_mean == pytest.approx(p.omega0, rel=1e-12)  # units of sqrt(C/I)


def test_cosim_metrics_at_steady_drilling_are_their_closed_forms():
    from fmu_drill.cosim.master import CosimResult
    from fmu_drill.cosim.system import metrics
    from fmu_drill.numerics.drillbit_model import DrillBitModel

    s, _, V0, _, mse = _steady_si()
    core = DrillBitModel(s)
    keys = ("omega_bit", "rop", "torque_bit", "wob", "torque_string", "mode")
    t = np.arange(0, 201) * 1e-2
    rows = []
    for tk in t:
        core.advance(tk)
        rows.append([core.outputs()[k] for k in keys])
    data = {f"drillbit.{k}": np.array(c) for k, c in zip(keys, np.array(rows).T, strict=True)}
    out = metrics(CosimResult(t, data, {}, 0, 0, 0.0, "", 1e-2), a=s.a)
    assert out["ssi"] < 1e-9 and out["stick_fraction"] == 0.0 and out["bounce_fraction"] == 0.0
    assert out["rop"] == pytest.approx(V0, rel=1e-9)
    assert out["mse"] == pytest.approx(mse, rel=1e-9)


def _state_at(p, o, t_end=5.0):
    it = CoupledIntegrator(p, o, record_stride=0)
    it.advance(t_end)
    return it.state[:4].copy(), len(it.recorded()[1])


def test_coupled_switch_model_converges_to_filippov_as_the_band_shrinks():
    """State at t = 5 (anti-resonance, 23 Filippov events) with band half-width eta and
    relaxation time tau_s = eta, against the Filippov run at the same step (whose own step
    error there is 7e-8). Measured: 8.9e-2, 1.1e-4, 1.3e-5 for eta = 1e-2, 1e-3, 1e-4."""
    p = load_preset("anti-resonance")
    h = 0.0025
    ref, _ = _state_at(p, CoupledOptions(h=h))
    errs = [np.abs(_state_at(p, CoupledOptions("switch", h=h, eta=e, tau_s=e))[0] - ref).max()
            for e in (1e-2, 1e-3, 1e-4)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 3e-5 and errs[1] / errs[2] > 5.0, errs  # first order in eta


def test_coupled_smoothing_converges_to_filippov_as_eps_grows():
    """Same comparison for the arctan (30) with slope eps; the step resolves the smoothed layer
    (h = 0.05/eps: step error < 1e-9). Measured 0.32, 0.24, 0.082 at eps = 1e2, 1e3, 1e4:
    slow (eps^-0.47 at the end), like the axial equation's eps^-0.65."""
    p = load_preset("anti-resonance")
    ref, _ = _state_at(p, CoupledOptions(h=0.0025))
    errs = [np.abs(_state_at(p, CoupledOptions("smooth", h=min(0.0025, 0.05 / e), eps=e))[0]
                   - ref).max() for e in (1e2, 1e3, 3e3)]
    assert errs[0] > errs[1] > errs[2], errs
    rate = math.log(errs[1] / errs[2]) / math.log(3.0)
    assert rate > 0.3, (errs, rate)


def _equilibrium_states(h: float, times) -> tuple[np.ndarray, np.ndarray]:
    """State (u, u', phi, phi') at ``times`` and the event kinds of the equilibrium preset
    started from default_history(p, 5.0, 0.5) (docs/coupled-model.md section 7: stick at
    t = 0.76-2.42, lift-off at 5.77, stuck off bottom from 8.04, landing while stuck at 10.22,
    slip at 10.93)."""
    p = load_preset("equilibrium")
    it = CoupledIntegrator(p, CoupledOptions(h=h), history=default_history(p, 5.0, 0.5),
                           record_stride=0)
    z = []
    for t in times:
        it.advance(t)
        z.append(it.state[:4].copy())
    ev = it.recorded()[1]
    return np.array(z), ev


H_EQ = 0.02


def test_order_four_through_a_stick_phase_and_a_lift_off():
    """State at t = 0.5, 1, .., 7 against h0/128 (h0 = 0.02): through the stick phase
    (0.76-2.42, entered from V+, left to V-) and the lift-off at 5.77 the errors are 3.7e-9,
    3.2e-10, 2.0e-11, 1.3e-12 at h0/2 .. h0/16: orders 3.57, 3.99, 3.94."""
    times = np.arange(0.5, 7.0 + 1e-9, 0.5)
    ref, ev = _equilibrium_states(H_EQ / 128, times)
    assert len(ev) == 3  # stick, slip, lift-off
    errs = [np.abs(_equilibrium_states(H_EQ / 2**k, times)[0] - ref).max() for k in (1, 2, 3, 4)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(3)]
    assert errs[-1] < 5e-12 and min(orders[1:]) > 3.7 and orders[0] > 3.3, (errs, orders)


@pytest.mark.xfail(strict=True, reason="defect (numerics, not fixed here): a grazing landing is "
                   "missed at some steps. In the airborne phase of this run the bit touches "
                   "the rock for 1.2e-4 to 4.4e-4 at t = 7.3246 (off bottom -> V+ -> off "
                   "bottom); the kernel finds that contact at h0/2, h0/32 and h0/128 but not "
                   "at h0/4, h0/8, h0/16, h0/64 (both ends of the step are off bottom), "
                   "so the states differ by 6.6e-5 from t = 7.5 on whatever the step: the "
                   "claimed order 4 through the landing while stuck (t <= 14.5: errors "
                   "2.6e-9 .. 4.8e-13, docs/coupled-model.md section 7) does not hold. "
                   "Cause: a carried-over surface feature (where the bit stopped while "
                   "moving axially at t = 0.76, two blades earlier) narrower than a step, "
                   "represented between two nodes of the airborne pass in between; its "
                   "height depends on that pass's nodes (contact 1.2e-3, 4.4e-4, 1.1e-4 at "
                   "h0/2, h0/32, h0/128)")
def test_every_step_finds_the_same_events_through_the_landing_while_stuck():
    times = np.arange(0.5, 14.5 + 1e-9, 0.5)
    ref, ev_ref = _equilibrium_states(H_EQ / 128, times)
    errs = []
    for k in (1, 2, 3, 4):
        z, ev = _equilibrium_states(H_EQ / 2**k, times)
        assert len(ev) == len(ev_ref), (k, len(ev), len(ev_ref))
        errs.append(np.abs(z - ref).max())
    assert errs[-1] < 1e-10, errs
