"""The two bit-rock laws compared on one BHA (the main job's stage ``laws``; docs/laws.md,
"The two laws compared").

The field preset's BHA and operation (I, C, W0, bit radius a = R, gamma) over surface speeds
Omega0 = 20..200 rpm: the RGD bit (the field preset) against the velocity-weakening bit, whose
friction coefficients follow a stated rule from the RGD bit on the same BHA:

* mu_c: the VW bit's steady torque at the highest speed equals the RGD bit's steady torque T0
  (rate-independent: the same at every speed), W0 R gamma mu(Omega_max) = T0, solved for
  mu_c with mu_s given (mu(Omega_max) - mu_c = (mu_s - mu_c) exp(-Omega_max/omega_s));
* mu_s: the VW bit's static torque W0 R gamma mu_s is the largest torque on the RGD bit in
  its settled motion at the lowest speed (what the RGD string has to wind up to there);
* omega_s = 1 rad/s (the vw-stick-slip preset's): the friction has dropped to mu_c to 1e-6
  (exp(-Omega/omega_s) < 1e-6 above 132 rpm) inside the range, so mu_c is the high-speed
  torque, and the weakening acts over the low speeds, where both laws stick.

Per speed and law: the stuck fraction, the torsional period of the settled motion against the
string's 2 pi sqrt(I/C), the bit's peak speed against Omega0 (the RGD bit from the law's
default history, the VW bit from rest: the start-up of drilling; t = 0..300 t*, measures over
the second half). Where the steady rotation loses stability: the RGD bit's from the
characteristic equation of the coupled model (``physics.coupled.characteristic_roots``: the
delay's axial mode crosses the imaginary axis, located by bisection in Omega0; the torsional
mode's real part stated beside it; checked against the growth rate of simulations from a
small axial perturbation either side), the VW bit's from the closed form of its linearisation
(``physics.laws.velocity_weakening.steady_rotation_roots``), checked against the growth rate
of simulations from a small perturbation.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
SPEEDS_RPM = tuple(float(r) for r in range(20, 201, 10))
OMEGA_S = 1.0  # [rad/s] the VW bit's Stribeck speed (the vw-stick-slip preset's)
T_END = 300.0  # [t*] each run (measures over the second half)
GROWTH_RPM = (20.0, 30.0, 40.0)  # speeds of the growth-rate check (rates 0.19-0.033 1/s)
GROWTH_AMPLITUDE = 1e-6  # initial perturbation of the bit speed, relative to omega0
GROWTH_FACTOR = 1e3  # the perturbation is followed while it grows by this factor
AXIAL_IM = 3.0  # roots with Im s above this (torsional: about 1) are the delay's axial modes


def vw_params(si, mu_s: float, mu_c: float, omega_s: float, rpm: float):
    """The VW bit's SI parameters on the RGD set ``si``'s BHA at ``rpm``."""
    from ..physics.laws import get

    return get("velocity-weakening").si_class(
        R=si.a, gamma=si.gamma, mu_s=mu_s, mu_c=mu_c, omega_s=omega_s, I=si.I, M=si.M,
        C=si.C, W0=si.W0, Omega0=rpm * RPM)


def vw_coefficients(T0: float, T_static: float, W0R: float, omega_max: float,
                    omega_s: float) -> tuple[float, float]:
    """(mu_s, mu_c) of the rule: W0 R gamma mu_s = T_static, W0 R gamma mu(omega_max) = T0
    (torques [N m], W0R = W0 R gamma [N m], speeds [rad/s])."""
    mu_s = T_static / W0R
    e = math.exp(-omega_max / omega_s)
    return mu_s, (T0 / W0R - mu_s * e) / (1.0 - e)


def _run(dim, si, history=None) -> dict:
    from ..numerics.coupled_integrator import CoupledOptions, simulate
    from ..numerics.metrics import coupled_metrics

    tr = simulate(dim, CoupledOptions(), T_END, history=history)
    m = coupled_metrics(tr, si=si)
    return {"regime": m.regime, "stick_fraction": float(m.stick_fraction),
            "period_ratio": float(m.period_torsional) / (2.0 * math.pi),
            "peak_ratio": float(m.omega_bit_max) / dim.omega0,
            "torque_max": float(m.torque_max), "steps": int(tr.steps)}


def rgd_roots(si, rpm: float) -> tuple[float, float]:
    """(Re s of the delay's axial mode, Re s of the torsional mode) of the RGD bit's steady
    drilling at ``rpm`` [1/t*]: the rightmost root with Im s > AXIAL_IM, and the rightmost one
    below it (about s = i)."""
    from ..physics.coupled import characteristic_roots

    r = characteristic_roots(replace(si, Omega0=rpm * RPM).to_dimensionless())
    axial = [float(z.real) for z in r if z.imag > AXIAL_IM]
    tors = [float(z.real) for z in r if z.imag <= AXIAL_IM]
    return (max(axial) if axial else -math.inf), (max(tors) if tors else -math.inf)


def rgd_loses_stability(si, lo: float, hi: float, tol: float = 1e-6) -> float | None:
    """The speed [rpm] in [lo, hi] below which the RGD bit's axial (delay) mode is unstable
    (bisection on its real part to ``tol`` rpm), None when it does not change sign there."""
    f_lo, f_hi = rgd_roots(si, lo)[0], rgd_roots(si, hi)[0]
    if not (f_lo > 0.0 > f_hi):
        return None
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if rgd_roots(si, mid)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def vw_growth_closed(dim) -> float:
    """Re s of the VW bit's steady rotation [1/t*] (the closed form)."""
    from ..physics.laws.velocity_weakening import steady_rotation_roots

    return steady_rotation_roots(dim.omega0, dim.tq, dim.mu_s, dim.mu_c, dim.ws)[0].real


def peak_growth(tr, name: str, t0: float, t1: float, per_unit: int = 200) -> float:
    """The least-squares slope of log |x| at the peaks of |x| on [t0, t1] (x the
    trajectory's ``name``, sampled ``per_unit`` times per unit of time, each peak refined by a
    parabola through log |x|): the growth rate of an oscillation [1/time]."""
    s = np.linspace(t0, t1, int((t1 - t0) * per_unit) + 1)
    v = np.abs(tr(s, name))
    k = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:])) + 1
    a, b, c = np.log(v[k - 1]), np.log(v[k]), np.log(v[k + 1])
    shift = 0.5 * (a - c) / (a - 2 * b + c)
    return float(np.polyfit(s[k] + shift * (s[1] - s[0]), b - 0.25 * (a - c) * shift, 1)[0])


def vw_growth_measured(dim) -> float:
    """The growth rate [1/t*] of a small perturbation of the VW bit's steady rotation in a
    simulation (:func:`peak_growth` of phi') while it grows by GROWTH_FACTOR from
    GROWTH_AMPLITUDE (the law's default history scaled down)."""
    from ..numerics.coupled_integrator import CoupledOptions, simulate
    from ..physics.laws import get

    sigma = vw_growth_closed(dim)
    t_end = min(math.log(GROWTH_FACTOR) / max(sigma, 1e-9), 600.0)
    hist = get("velocity-weakening").default_history(dim, torsional=GROWTH_AMPLITUDE)
    return peak_growth(simulate(dim, CoupledOptions(), t_end, history=hist), "phip", 0.0,
                       t_end)


def rgd_axial_rate_measured(si, rpm: float, t_end: float = 12.0) -> float:
    """The growth (decay) rate [1/t*] of a small axial perturbation (1e-6 v0) of the RGD
    bit's steady drilling at ``rpm`` in a simulation (:func:`peak_growth` of u' on [1,
    t_end]: about 35 periods of the axial mode; the bit stays in V+, the linear regime)."""
    from ..numerics.coupled_integrator import CoupledOptions, simulate
    from ..physics.laws import get

    d = replace(si, Omega0=rpm * RPM).to_dimensionless()
    hist = get("rgd").default_history(d, axial=1e-6, torsional=0.0)
    return peak_growth(simulate(d, CoupledOptions(), t_end, history=hist), "up", 1.0, t_end,
                       per_unit=20000)


def rgd_check(si, rpm_c: float) -> dict:
    """The axial mode's rate from the roots and from simulations 8 and 2 rpm below the
    crossing and 2 rpm above it [1/s]: rpm -> closed, measured."""
    out = {}
    for r in (rpm_c - 8.0, rpm_c - 2.0, rpm_c + 2.0):
        out[f"{r:.2f}"] = {"closed": rgd_roots(si, r)[0] / si.t_star,
                           "measured": rgd_axial_rate_measured(si, r) / si.t_star}
    return out


def compare_laws(out: Path | None = None, speeds=SPEEDS_RPM, preset: str = "field") -> dict:
    """The comparison (every number; speeds in rpm, rates in 1/s, torques in N m) and, with
    ``out``, its figure ``law_comparison.png``."""
    from ..physics.coupled import load_preset
    from ..physics.laws.base import rest_history

    t0 = time.perf_counter()
    si = load_preset(preset)
    ts = si.t_star
    speeds = [float(r) for r in speeds]
    rgd = [_run(replace(si, Omega0=r * RPM).to_dimensionless(), replace(si, Omega0=r * RPM))
           for r in speeds]
    W0R = si.W0 * si.a * si.gamma
    mu_s, mu_c = vw_coefficients(si.T0, rgd[0]["torque_max"], W0R, speeds[-1] * RPM, OMEGA_S)
    vw = []
    for r in speeds:
        vsi = vw_params(si, mu_s, mu_c, OMEGA_S, r)
        d = vsi.to_dimensionless()
        vw.append(_run(d, vsi, history=rest_history(d)))
    roots = [rgd_roots(si, r) for r in speeds]
    vw_dims = {r: vw_params(si, mu_s, mu_c, OMEGA_S, r).to_dimensionless() for r in speeds}
    growth = {r: {"closed": vw_growth_closed(vw_dims[r]) / ts,
                  "measured": vw_growth_measured(vw_dims[r]) / ts} for r in GROWTH_RPM}
    rpm_c = rgd_loses_stability(si, speeds[0], speeds[-1])
    res = {
        "preset": preset, "speeds_rpm": speeds, "t_star_s": ts,
        "torsional_period_s": 2.0 * math.pi * ts, "mu_s": mu_s, "mu_c": mu_c,
        "omega_s": OMEGA_S, "T0_rgd": si.T0, "T_static": rgd[0]["torque_max"],
        "rgd": _columns(rgd), "vw": _columns(vw),
        "rgd_axial_growth": [a / ts for a, _ in roots],
        "rgd_torsional_growth": [b / ts for _, b in roots],
        "rgd_loses_stability_rpm": rpm_c,
        "rgd_growth_check": rgd_check(si, rpm_c) if rpm_c is not None else {},
        "vw_growth_closed": [vw_growth_closed(vw_dims[r]) / ts for r in speeds],
        "vw_growth_check": {f"{r:g}": g for r, g in growth.items()},
        "vw_growth_max_rel_error": max(abs(g["measured"] / g["closed"] - 1.0)
                                       for g in growth.values()),
    }
    chk = res["rgd_growth_check"].values()
    res["rgd_growth_max_rel_error"] = (max(abs(g["measured"] / g["closed"] - 1.0) for g in chk)
                                       if chk else None)
    if out is not None:
        from ..plotting.laws import plot_law_comparison

        plot_law_comparison(res, str(Path(out) / "law_comparison.png"))
    res["wall_s"] = time.perf_counter() - t0
    return res


def _columns(rows: list[dict]) -> dict:
    return {k: [r[k] for r in rows] for k in rows[0]}


__all__ = ["GROWTH_RPM", "OMEGA_S", "SPEEDS_RPM", "compare_laws", "peak_growth",
           "rgd_axial_rate_measured", "rgd_check", "rgd_loses_stability", "rgd_roots",
           "vw_coefficients", "vw_growth_closed", "vw_growth_measured", "vw_params"]
