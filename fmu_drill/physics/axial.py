"""The decoupled axial equation (27)-(28) (MODEL.md section 3): parameters, zones, Jacobians.

All quantities are dimensionless (time tbar = tau sqrt(n psi), see MODEL.md section 3):

    w1' = w2(t - taubar) - w2(t)                                              (27)
    w2' = w1 + gbar(w2),   gbar(w2) = (lambda/2) (1 - sign(w2 + vbar0))      (28)

The vector field of each mode is defined once, in :mod:`fmu_drill.numerics.axial_kernel`
(``field``); this module gives the pieces the analyzers consume: the Jacobians with respect
to the current and the delayed state, and the saltation matrices at the switching events.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import ParameterError, check_positive
from ..numerics import axial_kernel as K

TAU_HOPF = math.pi / math.sqrt(2.0)  # first purely imaginary pair of s^2 + 1 - exp(-s tau)
OMEGA_HOPF = math.sqrt(2.0)

METHODS = {"filippov": K.METHOD_FILIPPOV, "switch": K.METHOD_SWITCH, "smooth": K.METHOD_SMOOTH}


@dataclass(frozen=True)
class AxialParams:
    """Parameters of (27)-(28).

    tau: frozen dimensionless delay taubar > 0; lambda_: bluntness number > 0;
    v0: scaled steady axial velocity vbar0 > 0 (the switching surface is w2 = -v0).
    """

    tau: float
    lambda_: float
    v0: float

    def __post_init__(self):
        for name, label in (("tau", "tau"), ("lambda_", "lambda"), ("v0", "v0")):
            v = check_positive(label, getattr(self, name))
            if v > 1e6:
                raise ParameterError(label, v, "in (0, 1e6]")
            object.__setattr__(self, name, v)

    def to_dict(self) -> dict:
        return asdict(self)

    def scaled(self, c: float) -> AxialParams:
        """Parameters of the scaled system: (w, v0, lambda) -> c (w, v0, lambda) (MODEL.md 3)."""
        return AxialParams(self.tau, c * self.lambda_, c * self.v0)


@dataclass(frozen=True)
class MethodOptions:
    """Friction treatment and numerical settings.

    method: 'filippov' (exact, event-driven), 'switch' (Leine-Nijmeijer stick band of
    half-width eta, relaxation time tau_s) or 'smooth' (arctan smoothing (30) with eps).
    h: nominal step (dimensionless time); it is capped at tau/2.
    """

    method: str = "filippov"
    h: float = 0.01
    eps: float = 1e3
    eta: float = 1e-4
    tau_s: float = 1e-3

    def __post_init__(self):
        if self.method not in METHODS:
            raise ParameterError("method", self.method, "one of " + ", ".join(METHODS))
        check_positive("h", self.h)
        if self.h > 1.0:
            raise ParameterError("h", self.h, "in (0, 1]")
        check_positive("eps", self.eps)
        check_positive("eta", self.eta)
        check_positive("tau_s", self.tau_s)


def zone(w1: np.ndarray, lambda_: float) -> np.ndarray:
    """Zone of the switching surface at w1: -1 for T- (w1 < -lambda), 0 for U, +1 for T+."""
    w1 = np.asarray(w1, dtype=float)
    return np.where(w1 < -lambda_, -1, np.where(w1 > 0.0, 1, 0))


def friction_slope(mode: np.ndarray, w2: np.ndarray, p: AxialParams, o: MethodOptions):
    """d g / d w2 of the mode (non-zero only for the smoothed law (30))."""
    mode = np.asarray(mode)
    r = o.eps * (np.asarray(w2, dtype=float) + p.v0)
    slope = -(p.lambda_ / math.pi) * o.eps / (1.0 + r * r)
    return np.where(mode == K.SMOOTH, slope, 0.0)


def jacobians(mode, w2, p: AxialParams, o: MethodOptions):
    """Jacobians of the vector field of each sample's mode.

    Returns (A, B), arrays of shape (N, 2, 2): A = d f / d x(t), B = d f / d x(t - tau),
    with x = (w1, w2). On the sliding mode the field is the Filippov sliding field
    (w1' = w2d + v0, w2' = 0); in the stick band of the switch model w2' = -(w2 + v0)/tau_s.
    """
    mode = np.atleast_1d(np.asarray(mode, dtype=int))
    n = mode.size
    A = np.zeros((n, 2, 2))
    B = np.zeros((n, 2, 2))
    A[:, 0, 1] = -1.0
    B[:, 0, 1] = 1.0
    free = np.isin(mode, (K.VPLUS, K.VMINUS, K.BANDUP, K.BANDDOWN, K.SMOOTH))
    A[free, 1, 0] = 1.0
    A[:, 1, 1] = friction_slope(mode, np.broadcast_to(w2, mode.shape), p, o)
    stick = mode == K.STICK
    A[stick, 1, 1] = -1.0 / o.tau_s
    return A, B


def saltation(mode_from: int, mode_to: int, w1: float, w2: float, w2d: float,
              p: AxialParams, o: MethodOptions) -> np.ndarray:
    """Saltation matrix S (x+ perturbation = S x- perturbation) of one event.

    For a surface h(x) = 0 with normal n, S = I + (f+ - f-) n^T / (n^T f-). Crossings of Sigma
    (n = (0, 1)) give diag(1, f2+/f2-); entering sliding annihilates the w2 perturbation,
    S = diag(1, 0); leaving it at w1 = 0 or -lambda (n = (1, 0)) the field is continuous and
    S = I. The delayed argument is continuous (w2 is), so no delayed saltation term arises.
    """
    f_minus = np.array(K.field(mode_from, w1, w2, w2d, _pvec(p, o)))
    f_plus = np.array(K.field(mode_to, w1, w2, w2d, _pvec(p, o)))
    on_w2_surface = mode_from in (K.VPLUS, K.VMINUS) or (
        mode_from in (K.BANDUP, K.BANDDOWN) and mode_to in (K.VPLUS, K.VMINUS))
    normal = np.array([0.0, 1.0]) if on_w2_surface else np.array([1.0, 0.0])
    denom = float(normal @ f_minus)
    if abs(denom) < 1e-300:
        return np.eye(2)
    return np.eye(2) + np.outer(f_plus - f_minus, normal) / denom


def _pvec(p: AxialParams, o: MethodOptions, bound: float = 1e8) -> np.ndarray:
    h = min(o.h, 0.5 * p.tau)
    return np.array([p.tau, p.lambda_, p.v0, o.eps, o.eta, o.tau_s, h, bound], dtype=float)


param_vector = _pvec


def characteristic(s: complex, tau: float) -> complex:
    """Characteristic function of (27)-(28) linearized off Sigma: s^2 + 1 - exp(-s tau)."""
    return s * s + 1.0 - np.exp(-s * tau)


def characteristic_root(tau: float, guess: complex | None = None, tol: float = 1e-14) -> complex:
    """Root of s^2 + 1 - exp(-s tau) = 0 by Newton, from ``guess``.

    The default guess follows the branch through the Hopf pair s = i sqrt(2) at
    tau = pi/sqrt(2), whose real part grows at d Re(s)/d tau = 4/(8 + tau_c^2) there; for
    delays near the Hopf point this branch is the rightmost non-zero root.
    """
    tau = check_positive("tau", tau)
    s = complex(guess) if guess is not None else complex(
        4.0 / (8.0 + TAU_HOPF**2) * (tau - TAU_HOPF), OMEGA_HOPF)
    for _ in range(100):
        e = np.exp(-s * tau)
        step = (s * s + 1.0 - e) / (2.0 * s + tau * e)
        s -= step
        if abs(step) < tol * max(1.0, abs(s)):
            return s
    raise ArithmeticError(f"Newton for the characteristic root did not converge at tau={tau}")
