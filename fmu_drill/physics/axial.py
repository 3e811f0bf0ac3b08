"""The decoupled axial equation (27)-(28) (MODEL.md section 3): parameters, zones, Jacobians.

All quantities are dimensionless (time tbar = tau sqrt(n psi), see MODEL.md section 3):

    w1' = w2(t - taubar) - w2(t)                                              (27)
    w2' = w1 + gbar(w2),   gbar(w2) = (lambda/2) (1 - sign(w2 + vbar0))      (28)

The modes (``AxialMode``), the kernel's parameter vector layout (``P_*``) and the vector
field of each mode (:func:`field`, numba-compiled; used by the kernel
:mod:`fmu_drill.numerics.axial_kernel` for its stages, node derivatives and mode decisions)
are defined once, here, with the pieces the analyzers consume: the Jacobians with respect to
the current and the delayed state, and the saltation matrices at the switching events.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import IntEnum

import numpy as np

from ..errors import ParameterError, check_positive
from ..jit import njit
from ..ranges import AXIAL, METHOD
from .friction import (
    FRICTIONS,
    METHOD_FILIPPOV,
    METHOD_SMOOTH,
    METHOD_SWITCH,
    arctan_g,
    arctan_slope_array,
)


class AxialMode(IntEnum):
    """Modes of the axial equation (27)-(28) (the kernel's ``mode`` codes)."""

    VPLUS = 0  # w2 > -v0 (contact off, g = 0)
    VMINUS = 1  # w2 < -v0 (contact on, g = lambda)
    SLIDE = 2  # Filippov sliding on Sigma (w2 = -v0)
    STICK_BAND = 3  # switch model: stick band, w2 relaxes to -v0 with time constant tau_s
    BAND_UP = 4  # switch model: in the band, slipping with g = 0
    BAND_DOWN = 5  # switch model: in the band, slipping with g = lambda
    SMOOTH = 6  # arctan smoothing (30)


MODE_NAMES = ("V+", "V-", "sliding", "stick-band", "band-slip+", "band-slip-", "smooth")
# plain-int copies of AxialMode for the numba kernels (numba folds int globals to constants)
VPLUS = int(AxialMode.VPLUS)
VMINUS = int(AxialMode.VMINUS)
SLIDE = int(AxialMode.SLIDE)
STICK = int(AxialMode.STICK_BAND)
BANDUP = int(AxialMode.BAND_UP)
BANDDOWN = int(AxialMode.BAND_DOWN)
SMOOTH = int(AxialMode.SMOOTH)

# parameter vector P of the axial kernel
P_TAU, P_LAM, P_V0, P_EPS, P_ETA, P_TAUS, P_H, P_BOUND = range(8)

METHODS = {name: i for i, name in enumerate(FRICTIONS)}
assert METHODS == {"filippov": METHOD_FILIPPOV, "switch": METHOD_SWITCH, "smooth": METHOD_SMOOTH}


@njit
def friction(mode, w2, P):
    """g in mode ``mode``: the friction term of (28), or of its smoothing (30)."""
    if mode == VPLUS or mode == BANDUP:
        return 0.0
    if mode == VMINUS or mode == BANDDOWN:
        return P[P_LAM]
    if mode == SMOOTH:
        return arctan_g(P[P_LAM], P[P_EPS], w2 + P[P_V0])
    return 0.0


@njit
def field(mode, w1, w2, w2d, P):
    """Vector field (w1', w2') of mode ``mode`` given the delayed value w2d = w2(t - tau)."""
    f1 = w2d - w2
    if mode == SLIDE:
        return f1, 0.0
    if mode == STICK:
        return f1, -(w2 + P[P_V0]) / P[P_TAUS]
    return f1, w1 + friction(mode, w2, P)


@njit
def field_array(mode, w1, w2, w2d, P):
    """:func:`field` of one mode at every sample of the arrays w1, w2, w2d (same arithmetic)."""
    f1 = np.empty(w1.size)
    f2 = np.empty(w1.size)
    for i in range(w1.size):
        f1[i], f2[i] = field(mode, w1[i], w2[i], w2d[i], P)
    return f1, f2


TAU_HOPF = math.pi / math.sqrt(2.0)  # first purely imaginary pair of s^2 + 1 - exp(-s tau)
OMEGA_HOPF = math.sqrt(2.0)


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
        for name, r in AXIAL.items():
            object.__setattr__(self, name, r.check(getattr(self, name)))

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
            raise ParameterError("method", self.method, "one of " + ", ".join(FRICTIONS))
        for name, r in METHOD.items():
            r.check(getattr(self, name))


def zone(w1: np.ndarray, lambda_: float) -> np.ndarray:
    """Zone of the switching surface at w1: -1 for T- (w1 < -lambda), 0 for U, +1 for T+."""
    w1 = np.asarray(w1, dtype=float)
    return np.where(w1 < -lambda_, -1, np.where(w1 > 0.0, 1, 0))


def friction_slope(mode: np.ndarray, w2: np.ndarray, p: AxialParams, o: MethodOptions):
    """d g / d w2 of the mode (non-zero only for the smoothed law (30))."""
    mode = np.asarray(mode)
    slope = arctan_slope_array(p.lambda_, o.eps, np.asarray(w2, dtype=float) + p.v0)
    return np.where(mode == SMOOTH, slope, 0.0)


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
    free = np.isin(mode, (VPLUS, VMINUS, BANDUP, BANDDOWN, SMOOTH))
    A[free, 1, 0] = 1.0
    A[:, 1, 1] = friction_slope(mode, np.broadcast_to(w2, mode.shape), p, o)
    stick = mode == STICK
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
    f_minus = np.array(field(mode_from, w1, w2, w2d, param_vector(p, o)))
    f_plus = np.array(field(mode_to, w1, w2, w2d, param_vector(p, o)))
    on_w2_surface = mode_from in (VPLUS, VMINUS) or (
        mode_from in (BANDUP, BANDDOWN) and mode_to in (VPLUS, VMINUS))
    normal = np.array([0.0, 1.0]) if on_w2_surface else np.array([1.0, 0.0])
    denom = float(normal @ f_minus)
    if abs(denom) < 1e-300:
        return np.eye(2)
    return np.eye(2) + np.outer(f_plus - f_minus, normal) / denom


def param_vector(p: AxialParams, o: MethodOptions, bound: float = 1e8) -> np.ndarray:
    """The axial kernel's parameter vector P (layout ``P_*``); the step is capped at tau/2."""
    h = min(o.h, 0.5 * p.tau)
    return np.array([p.tau, p.lambda_, p.v0, o.eps, o.eta, o.tau_s, h, bound], dtype=float)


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
