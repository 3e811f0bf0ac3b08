"""The equilibrium of the axial equation (27)-(28) with (34) and its Hopf point: where the
axial branch starts (MODEL.md sections 3 and 5).

The equilibrium with I = 0 is (w1, w2) = (-g(c), c) with tau c = g(c) (c = 0 for Filippov
and the switch model, small for the smoothing (30)); its characteristic equation is
s^2 + b s + 1 - exp(-s tau) = 0 with b = -g'(c). The Hopf point is the first tau where the
rightmost complex root crosses Re s = 0: a scan in tau, Brent on the real part of the root
(followed by Newton from the previous root), then one Newton step in tau on Re s(tau) = 0
with d s/d tau = -s e^{-s tau} / (2 s + b + tau e^{-s tau}) (the last bits of the crossing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fmu_drill.physics.axial import (
    SMOOTH,
    AxialParams,
    MethodOptions,
    characteristic,
    friction,
    friction_slope,
    param_vector,
)


@dataclass
class HopfPoint:
    """Crossing of the imaginary axis by the rightmost non-zero characteristic root."""

    tau: float
    omega: float  # Im s at the crossing
    period: float  # 2 pi / omega
    dre_dtau: float  # d Re(s)/d tau at the crossing
    equilibrium_w2: float  # c: the equilibrium's w2 (0 unless smoothed)
    damping: float  # b = -g'(c) in s^2 + b s + 1 - exp(-s tau)


def equilibrium(tau: float, lambda_: float, v0: float, options: MethodOptions):
    """(c, b): the equilibrium's w2 with I = 0 (tau c = g(c)) and b = -g'(c)."""
    if options.method != "smooth":
        return 0.0, 0.0
    p = AxialParams(tau, lambda_, v0)
    P = param_vector(p, options)
    c = brentq(lambda x: tau * x - friction(SMOOTH, x, P), -v0, lambda_ / tau + 1.0,
               xtol=1e-15)
    b = -float(friction_slope(SMOOTH, c, p, options))
    return float(c), b


def _root(tau: float, b: float, s: complex) -> complex | None:
    for _ in range(60):
        e = np.exp(-s * tau)
        step = (characteristic(s, tau) + b * s) / (2.0 * s + b + tau * e)
        s -= step
        if abs(step) < 1e-14 * max(1.0, abs(s)):
            return complex(s)
        if not np.isfinite(s) or abs(s) > 1e3:
            return None
    return None


def rightmost_root(tau: float, b: float = 0.0) -> complex:
    """Rightmost root with Im > 0 of s^2 + b s + 1 - exp(-s tau) (s = 0 excluded), Newton
    from a grid of starts."""
    best = None
    for x in (-1.0, -0.3, 0.0, 0.3, 1.0):
        for y in (0.3, 0.8, 1.3, 2.0, 3.0, 5.0):
            s = _root(tau, b, complex(x, y))
            if s is None or abs(s) < 1e-6 or s.imag <= 1e-9:
                continue
            if best is None or s.real > best.real:
                best = s
    if best is None:
        raise ArithmeticError(f"no complex characteristic root found at tau = {tau:g}")
    return best


def _bracket(b_of, tau_max: float, dtau: float):
    """(tau0, s0, tau1): the equilibrium is stable at tau0 (root s0), not at tau1."""
    # small delays: the complex roots are far in the left half plane (s ~ -tau is the
    # rightmost); scan from the first delay where the grid of Newton starts finds one
    tau0, s0 = 0.0, None
    while s0 is None or s0.real >= 0:
        tau0 += dtau
        if tau0 > tau_max:
            raise ArithmeticError(f"no stable start below tau = {tau_max:g}")
        try:
            s0 = rightmost_root(tau0, b_of(tau0))
        except ArithmeticError:
            s0 = None
        if s0 is not None and s0.real >= 0:
            raise ArithmeticError("the equilibrium is unstable already at the smallest delay")
    while True:
        tau1 = tau0 + dtau
        if tau1 > tau_max:
            raise ArithmeticError(f"no Hopf point below tau = {tau_max:g}")
        s1 = rightmost_root(tau1, b_of(tau1))
        if s1.real >= 0:
            return tau0, s0, tau1
        tau0, s0 = tau1, s1


def hopf_point(lambda_: float, v0: float, options: MethodOptions, tau_max: float = 50.0,
               dtau: float = 0.1) -> HopfPoint:
    """First tau where the rightmost complex root crosses Re s = 0 (scan, Brent on the real
    part of the root, one Newton step in tau)."""
    def b_of(tau):
        return equilibrium(tau, lambda_, v0, options)[1]

    tau0, s0, tau1 = _bracket(b_of, tau_max, dtau)
    memo = {"s": s0}

    def root(tau):
        s = _root(tau, b_of(tau), memo["s"])
        if s is None:
            s = rightmost_root(tau, b_of(tau))
        memo["s"] = s
        return s

    tau_c = brentq(lambda tau: root(tau).real, tau0, tau1, xtol=1e-14, rtol=1e-15)
    s = root(tau_c)
    b = b_of(tau_c)
    e = np.exp(-s * tau_c)
    ds_dtau = -(s * e) / (2.0 * s + b + tau_c * e)
    tau_n = tau_c - s.real / ds_dtau.real  # Newton on Re s(tau) = 0
    if abs(tau_n - tau_c) < 1e-12:
        s_n = root(tau_n)
        if abs(s_n.real) <= abs(s.real):
            tau_c, s = tau_n, s_n
            b = b_of(tau_c)
            e = np.exp(-s * tau_c)
            ds_dtau = -(s * e) / (2.0 * s + b + tau_c * e)
    c, b = equilibrium(tau_c, lambda_, v0, options)
    return HopfPoint(float(tau_c), float(s.imag), float(2 * math.pi / s.imag),
                     float(ds_dtau.real), c, b)
