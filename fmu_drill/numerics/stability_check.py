"""The linear roots checked in the time domain (issue 17 item 4).

A small perturbation of steady drilling in the in-process system
(:class:`~fmu_drill.numerics.drilling_system.DrillingSystem`, ``start="steady"``, the bit
model's initial history perturbed by ``perturbation``) is run, and a window of one signal
(the bit's axial velocity minus V0, or its angular velocity minus Omega) is fitted by
least squares with y = exp(sigma t) (A cos w t + B sin w t) + c (:func:`fit_mode`), started
from the root it is compared with. The window must be where the mode dominates: after the
faster-decaying or slower-growing modes have faded and before the nonlinearity takes over
(the bit leaves the V+ mode: sliding, off bottom or stuck).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

SIGNALS = ("rop", "omega_bit", "force_bottom", "torque_string")


def fit_mode(t: np.ndarray, y: np.ndarray, s0: complex) -> tuple[complex, float]:
    """(sigma + i w, rms of the residual over the rms of y): the damped sinusoid fitted to
    (t, y) from the start s0 [1/s] (scipy's least_squares)."""
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float) - float(t[0])
    y = np.asarray(y, dtype=float)
    sc = float(np.max(np.abs(y - np.mean(y)))) or 1.0
    yy = (y - np.mean(y)) / sc

    def res(p):
        s, w, a, b, c = p
        return np.exp(s * t) * (a * np.cos(w * t) + b * np.sin(w * t)) + c - yy

    # linear least squares for (a, b, c) at s0 as the start
    e = np.exp(s0.real * t)
    X = np.column_stack([e * np.cos(s0.imag * t), e * np.sin(s0.imag * t), np.ones_like(t)])
    abc = np.linalg.lstsq(X, yy, rcond=None)[0]
    r = least_squares(res, [s0.real, s0.imag, *abc], x_scale="jac", xtol=1e-12, ftol=1e-12)
    rms = float(np.sqrt(np.mean(r.fun ** 2)) / max(np.sqrt(np.mean(yy ** 2)), 1e-300))
    return complex(r.x[0], r.x[1]), rms


def time_domain_check(preset, s0: complex, window: tuple[float, float],
                      controller: str = "softspeed", rpm: float | None = None,
                      wob: float | None = None, signal: str = "rop", step: float = 1e-3,
                      perturbation: float = 1e-7, hook: str = "load") -> dict:
    """Run the in-process system from a perturbed steady drilling to window[1] [s] and fit
    ``signal`` over ``window`` from the root s0: a dict with the fitted root, the relative
    errors of its real part and frequency against s0, the fit's residual and whether the
    bit stayed in V+ (on bottom, slipping, in contact) through the window."""
    from .drilling_system import DrillingSystem

    if signal not in SIGNALS:
        raise ParameterError("signal", signal, "one of " + ", ".join(SIGNALS))
    a, b = (float(x) for x in window)
    if not 0.0 <= a < b <= 1e3:
        raise ParameterError("window", window, "0 <= start < end <= 1000 s")
    system = DrillingSystem.from_preset(preset, controller, rpm, wob, step=step,
                                        perturbation=perturbation, hook=hook)
    res = system.run(round(b / step) * step)
    k = (res.t >= a - 1e-12) & (res.t <= b + 1e-12)
    ref = {"rop": system.bit_params.V0, "omega_bit": system.bit_params.Omega0}.get(signal, 0.0)
    y = res[signal][k] - ref
    s, rms = fit_mode(res.t[k], y, s0)
    s0 = complex(s0)
    return {"fitted": {"re": s.real, "freq_hz": s.imag / (2 * math.pi)},
            "linear": {"re": s0.real, "freq_hz": s0.imag / (2 * math.pi)},
            "re_error": float(abs(s.real - s0.real) / abs(s0.real)),
            "freq_error": float(abs(s.imag - s0.imag) / abs(s0.imag)),
            "residual": rms, "window": [a, b], "signal": signal, "step": step,
            "vplus": bool(np.all(res["mode"][k] == 0)),
            "amplitude": [float(np.max(np.abs(y[:max(1, y.size // 10)]))),
                          float(np.max(np.abs(y[-max(1, y.size // 10):])))]}


__all__ = ["fit_mode", "time_domain_check", "SIGNALS"]
