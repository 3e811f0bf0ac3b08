"""The axial and the torsional loop of steady drilling, their Nyquist diagrams and margins
(issue 17 item 3).

With the bit's axial mobility g_a(s) = 1/(M s + Z_a(s)) (velocity per force: its mass on the
axial string's bottom impedance) and its torsional one g_t(s) = 1/(I s + Y_t(s)) (its inertia
on the spring C and the torsional string), the cutting closes two loops through the delay:

    G_a(s) = g_a(s) (K_a/s) (1 - exp(-t_N s)),   K_a = k_c = n a zeta eps      (Aarsnes and
    G_t(s) = -g_t(s) (K_t/s) (1 - exp(-t_N s)),  K_t = k_t rho = (n a^2 eps/2) V0/Omega
                                                                    van de Wouw 2019)

and the characteristic functions of :mod:`.stability` are 1 + G_a (axial, rotation
prescribed), 1 + G_t (torsional, axial motion held) and 1 + G_a + G_t (coupled: A B (1 + e
(k_c/A - k_t rho/B))). g_a and g_t have no pole in Re s >= 0 (the strings are passive), so
the open loops are stable and the Nyquist criterion counts the unstable roots as the
encirclements of -1. Margins over 0 < f <= fmax (:func:`margins`): the gain margin
-1/G(i w) at each phase crossover (Im G = 0, Re G < 0; the smallest is reported: below 1 the
loop has crossed -1) and the phase margin |180 deg + arg G| at each gain crossover
(|G| = 1; the smallest: the phase change that would put the curve through -1, unsigned,
since a loop with many crossovers has no single sign convention).
"""

from __future__ import annotations

import math

import numpy as np

from .stability import LinearDrilling, _delay_factor

LOOPS = ("axial", "torsional", "coupled")


def loop_gain(lin: LinearDrilling, s, loop: str = "axial") -> np.ndarray:
    """G_a, G_t or G_a + G_t at s (complex array)."""
    s = np.asarray(s, dtype=complex)
    e = _delay_factor(s, lin.t_n)
    out = np.zeros(s.shape, dtype=complex)
    if loop in ("axial", "coupled"):
        a, u = lin._axial(s)
        out = out + lin.k_c * e * u / a
    if loop in ("torsional", "coupled"):
        b, d = lin._torsional(s)
        out = out - lin.k_t * lin.rho * e * d / b
    return out


def _crossings(w: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices i with a sign change of y between w[i] and w[i+1]."""
    return np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]


def _refine(fn, a: float, b: float) -> float:
    from scipy.optimize import brentq

    return float(brentq(fn, a, b, xtol=1e-12, rtol=1e-12))


def margins(lin: LinearDrilling, fmax_hz: float, loop: str = "axial",
            n: int | None = None) -> dict:
    """Nyquist samples and margins of the loop over (0, fmax] (module docstring): freq_hz,
    value (G(i w)), gain_margin [-] (with its frequency), phase_margin_deg (with its
    frequency), the crossings' counts."""
    tt = lin.travel_time + lin.t_n
    if n is None:  # resolve the resonances: 10 samples over a width k/2 (at least 4000)
        kmin = max(lin.damping_min, 1e-3)
        n = int(min(400_000, max(4000, 40 * fmax_hz * tt * 2 * math.pi,
                                 20 * 2 * math.pi * fmax_hz / kmin)))
    w = np.linspace(2 * math.pi * fmax_hz / n, 2 * math.pi * fmax_hz, n)
    g = loop_gain(lin, 1j * w, loop)
    def im_g(x):
        return float(loop_gain(lin, np.array([1j * x]), loop)[0].imag)

    def mag_g(x):
        return float(abs(loop_gain(lin, np.array([1j * x]), loop)[0])) - 1.0

    gm, f_gm, n_pc = math.inf, None, 0
    for i in _crossings(w, g.imag):
        x = _refine(im_g, w[i], w[i + 1])
        v = complex(loop_gain(lin, np.array([1j * x]), loop)[0])
        if v.real < 0:
            n_pc += 1
            if -1.0 / v.real < gm:
                gm, f_gm = -1.0 / v.real, x / (2 * math.pi)
    pm, f_pm, n_gc = None, None, 0
    for i in _crossings(w, np.abs(g) - 1.0):
        x = _refine(mag_g, w[i], w[i + 1])
        v = complex(loop_gain(lin, np.array([1j * x]), loop)[0])
        n_gc += 1
        p = math.degrees(math.pi + math.atan2(v.imag, v.real))
        p = abs((p + 180.0) % 360.0 - 180.0)
        if pm is None or p < pm:
            pm, f_pm = p, x / (2 * math.pi)
    label = {"axial": "G_a = g_a (K_a/s)(1 - exp(-t_N s))",
             "torsional": "G_t = -g_t (K_t/s)(1 - exp(-t_N s))",
             "coupled": "G_a + G_t"}[loop]
    return {"freq_hz": w / (2 * math.pi), "value": g, "label": label,
            "margins": {"gain_margin": gm, "gain_margin_freq_hz": f_gm,
                        "phase_margin_deg": pm, "phase_margin_freq_hz": f_pm,
                        "phase_crossovers": n_pc, "gain_crossovers": n_gc}}


def loop_gains(lin: LinearDrilling, fmax_hz: float) -> dict:
    """The axial and the torsional loop (:func:`margins`) of the same linearized system."""
    from dataclasses import replace

    return {name: margins(replace(lin, family="coupled"), fmax_hz, name)
            for name in ("axial", "torsional")}


__all__ = ["loop_gain", "margins", "loop_gains", "LOOPS"]
