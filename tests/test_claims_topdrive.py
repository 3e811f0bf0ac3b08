"""Top-drive controllers of MODEL.md section 6 against their analytic closed-loop responses.

The drive J omega' = tau_m - tau_string with a PI speed loop is the linear system
J_eff e'' + Kp e' + Ki e = -tau_string' (e = Omega_sp - omega, J_eff = J - Jc with SoftSpeed's
inertia compensation), i.e. the impedance Zc(s) = -tau_string/omega = Kp + Ki/s + J_eff s.
The discrete drive (implicit Euler, tau_string held over each step) is first order in h.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_drill.physics.topdrive import TopDrive, TopDriveParams


def _closed_form_error(J, Kp, Ki, e0, t):
    """e(t) of J e'' + Kp e' + Ki e = 0, e(0) = e0, e'(0) = -Kp e0/J (a set-point step)."""
    r1, r2 = np.roots([J, Kp, Ki]).astype(complex)
    de0 = -Kp * e0 / J
    c2 = (de0 - r1 * e0) / (r2 - r1)
    c1 = e0 - c2
    return (c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)).real


TOL = {50.0: 8e-3, 0.5: 1.7e-3}  # 1.5x the errors measured at h = 1e-3


@pytest.mark.parametrize("kp_stiff", [50.0, 0.5])  # overdamped (zeta 6.6), underdamped (0.066)
def test_pi_speed_loop_step_response_is_the_second_order_closed_form(kp_stiff):
    """Known inertia J = 500, constant load 10 kN m held by the preloaded integrator, set-point
    step of 0.5 rad/s. Measured max |omega - closed form| / step at h = 2e-3, 1e-3: first order,
    as implicit Euler: 1.08e-2, 5.4e-3 (kp_stiff 50, fast root Kp/J = 30/s); 2.2e-3, 1.1e-3
    (kp_stiff 0.5)."""
    load, step = 1e4, 0.5
    errs = []
    for h in (2e-3, 1e-3):
        td = TopDrive(TopDriveParams("stiff", kp_stiff=kp_stiff, ki_stiff=5.0),
                      omega0=6.283 - step)
        td.preload(load)
        Kp, Ki = td.kp, td.ki
        n = int(round(8.0 / h))
        w = np.empty(n)
        for k in range(n):
            td.step(h, load)
            w[k] = td.omega
        t = h * np.arange(1, n + 1)
        exact = 6.283 - _closed_form_error(500.0, Kp, Ki, step, t)
        errs.append(np.abs(w - exact).max() / step)
    assert errs[1] < TOL[kp_stiff], errs
    assert 1.7 < errs[0] / errs[1] < 2.3, errs  # first order in h


def _frequency_response(params: TopDriveParams, f: float, h: float, cycles: int = 12):
    """omega/tau_string at frequency f [Hz] from a simulation (complex, last 4 cycles)."""
    td = TopDrive(params)
    td.preload(1e4)
    amp = 500.0
    n = int(round(cycles / f / h))
    t = h * np.arange(n)
    tau = 1e4 + amp * np.sin(2 * math.pi * f * (t + 0.5 * h))  # held: value at mid-step
    w = np.empty(n)
    for k in range(n):
        td.step(h, tau[k])
        w[k] = td.omega
    te = t + h
    sel = te > (cycles - 4) / f
    basis = np.column_stack([np.sin(2 * math.pi * f * te[sel]), np.cos(2 * math.pi * f * te[sel]),
                             np.ones(sel.sum())])
    a, b, _ = np.linalg.lstsq(basis, w[sel], rcond=None)[0]
    return complex(a, b) / amp  # omega = Im-part convention: sin -> 1, cos -> i


def test_softspeed_cancels_the_drive_inertia_at_its_tuning_frequency():
    """SoftSpeed: Ki = (2 pi f_t)^2 (J - Jc), plus Jc omega'. At f_t the impedance Kp + Ki/s +
    (J - Jc) s is real, Zc = Kp: the drive absorbs the torsional wave like a damper Kp. Off f_t
    the analytic Zc holds too; without the compensation (J in place of J - Jc) it does not.
    Measured relative errors 5.7e-4 (f_t), 7.5e-4 (3 f_t) at h = 1e-3, halved at h = 5e-4 (first
    order); the uncompensated impedance is 41-45 % off."""
    p = TopDriveParams("softspeed", J=500.0, Jc=200.0, k_soft=1.5, f_t=0.18)
    Kp, Ki, Jc = p.gains()
    for f in (p.f_t, 3 * p.f_t):
        s = 2j * math.pi * f
        zc = Kp + Ki / s + (p.J - Jc) * s
        got = _frequency_response(p, f, 1e-3)
        assert abs(got - (-1 / zc)) < 1.5e-3 * abs(1 / zc), (f, got, -1 / zc)
        wrong = Kp + Ki / s + p.J * s  # the uncompensated inertia
        assert abs(got - (-1 / wrong)) > 0.3 * abs(1 / zc)
    assert abs(_frequency_response(p, p.f_t, 1e-3) * Kp + 1) < 1.5e-3  # Zc(f_t) = Kp


def test_ztorque_high_pass_and_its_closed_loop_impedance():
    """ZTorque: tau0 = tau_m - J omega' (= tau_string), HP(s) = s/(s + 2 pi f_hp), e = Omega_sp -
    omega - k_zt HP(tau0)/Z into the stiff PI, hence
    omega/tau_string = -(1 + k_zt (Kp + Ki/s) HP/Z)/(J s + Kp + Ki/s): in the band (f >> f_hp)
    the drive moves like a damper of impedance Z/k_zt. First a torque step: HP(tau0) decays
    as exp(-2 pi f_hp t). Measured relative errors of the response 4.7e-3 (0.5 Hz) and 1.8e-2
    (2 Hz) at h = 1e-3, halved at h = 5e-4: O(h omega) of the held torque and the lag."""
    p = TopDriveParams("ztorque", k_zt=1.0, f_hp=0.05)
    td = TopDrive(p)
    td.preload(1e4)
    h = 1e-3
    for _ in range(100):
        td.step(h, 1e4)
    hp = []
    for _ in range(4000):
        td.step(h, 1.2e4)
        hp.append(td.hp)
    t = h * np.arange(1, 4001)
    # one-step lag of the estimate, backward-Euler filter: O(h) relative (measured 7e-4)
    ref = 2e3 * np.exp(-2 * math.pi * p.f_hp * (t - h))
    assert np.abs(np.array(hp[1:]) - ref[1:]).max() < 3e-3 * 2e3
    Kp, Ki, _ = p.gains()
    for f, tol in ((0.5, 7e-3), (2.0, 2.7e-2)):
        s = 2j * math.pi * f
        H = s / (s + 2 * math.pi * p.f_hp)
        want = -(1 + p.k_zt * (Kp + Ki / s) * H / p.Z) / (p.J * s + Kp + Ki / s)
        got = _frequency_response(p, f, 1e-3, cycles=max(12, int(3 * f / p.f_hp)))
        assert abs(got - want) < tol * abs(want), (f, got, want)
    # in the band the drive is the matched damper: omega = -tau/Z (1.9 % off at 0.5 Hz; at
    # 2 Hz the inertia J s is no longer small against Kp and it is 39 % off)
    assert abs(_frequency_response(p, 0.5, 1e-3, cycles=30) * p.Z + 1) < 0.03
