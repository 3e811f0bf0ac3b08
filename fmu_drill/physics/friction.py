"""Friction treatments of the set-valued contact law (11)/(28) and the smoothed law (30).

The kernel codes of the friction treatments (indices in the one list ``FRICTIONS`` of
:mod:`fmu_drill.ranges`, which also gives the CLI ``--method`` choices and the FMU parameter
``friction``) and the one definition of the arctan law (30) and of its slope. Both kernels (axial
and coupled) and the analyzers call these functions; the argument ``x`` is the velocity
relative to the switching surface in the law's own scaling (axial: w2 + v0; coupled:
(u' + v0)/sqrt(n psi), i.e. the same w2 + v0 of MODEL.md section 3).

    g(x) = (lambda/2) (1 - sign(x))                          (28), (11)
    g_eps(x) = (lambda/2) (1 - (2/pi) arctan(eps x))         (30)

Scalar functions are numba-compiled (``fmu_drill.jit``); ``*_array`` apply them elementwise
to numpy arrays (same arithmetic, so results agree with the kernels to the last bit).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from ..ranges import FRICTIONS  # noqa: F401 (the one list; base layer, importable without numba)

# kernel codes of the treatments (indices in FRICTIONS)
METHOD_FILIPPOV = FRICTIONS.index("filippov")
METHOD_SWITCH = FRICTIONS.index("switch")
METHOD_SMOOTH = FRICTIONS.index("smooth")


@njit
def arctan_g(lam, eps, x):
    """Smoothed friction deficit (30): (lambda/2) (1 - (2/pi) arctan(eps x))."""
    return 0.5 * lam * (1.0 - (2.0 / math.pi) * math.atan(eps * x))


@njit
def arctan_slope(lam, eps, x):
    """d g_eps / d x of (30): -(lambda/pi) eps / (1 + (eps x)^2)."""
    r = eps * x
    return -(lam / math.pi) * eps / (1.0 + r * r)


def arctan_g_array(lam: float, eps: float, x) -> np.ndarray:
    """:func:`arctan_g` elementwise on an array."""
    x = np.asarray(x, dtype=float)
    return np.array([arctan_g(lam, eps, float(v)) for v in x.ravel()]).reshape(x.shape)


def arctan_slope_array(lam: float, eps: float, x) -> np.ndarray:
    """:func:`arctan_slope` elementwise on an array."""
    x = np.asarray(x, dtype=float)
    return np.array([arctan_slope(lam, eps, float(v)) for v in x.ravel()]).reshape(x.shape)
