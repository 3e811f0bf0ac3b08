"""A velocity-weakening frictional bit at a constant weight (``velocity-weakening``): the
lumped stick-slip models' bit (Navarro-Lopez and Cortes 2007 and the literature after them).

SI (MODEL.md section 1 with this bit instead of the cutting law)::

    I Phi'' = C (Phi_top - Phi) - T,   T = W R gamma mu(Phi'),
    mu(omega) = mu_c + (mu_s - mu_c) exp(-|omega| / omega_s)

with W the weight on bit (W0, or the weight input), R the bit radius, gamma the bit's
geometry number and mu_s >= mu_c the static and Coulomb friction coefficients. The bit does
not cut: it does not move axially (no rate of penetration, no delay, never off bottom).

Stiction at omega = 0 is a Filippov stick, treated exactly: the bit that reaches omega = 0
stays at rest while the string torque is inside the static friction W R gamma mu_s, and slips
(forward) when it leaves it. Modes: SLIP (turning) and STICK (held).

Dimensionless (t* = sqrt(I/C), torques over C, as the coupled model): omega0 = Omega0 t*,
tq = W0 R gamma / C, ws = omega_s t*; with phi the angle's perturbation about steady rotation
at Omega0 (steady torque T0 = W0 R gamma mu(Omega0)) and w_in = (W - W0)/W0::

    phi'' = (phi_top - phi) + tq mu(omega0) - tq (1 + w_in) mu(omega0 + phi')

This file is the whole law: its modes, forces, stick decision, events, transitions,
Jacobians, parameters and registration (docs/architecture.md, "Add a bit-rock law").
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass

import numpy as np

from ...errors import ParameterError
from ...jit import njit
from ...ranges import SI, Range
from .base import (
    P_BOUND,
    P_DELTA0,
    P_EPS,
    P_ETA,
    P_FROZEN,
    P_H,
    P_HMAX,
    P_LAW,
    P_N,
    P_OM0,
    P_OMTOP,
    P_TAUN0,
    P_TAUS,
    P_V0,
    P_WIN,
    complete,
)
from .hookspec import hookimpl

P_TQ, P_MUS, P_MUC, P_WS = P_LAW, P_LAW + 1, P_LAW + 2, P_LAW + 3
N_P = P_LAW + 4
DELAYED = False  # the forces read no delayed value (no breaking points either)

SLIP, STICK = 0, 1
MODE_NAMES = ("slip", "stick")
E_STICK, E_SLIP = 0, 1
EVENT_NAMES = ("stick (Phi'=0)", "slip (string torque > static friction)")

PARAMETERS = {
    "R": Range("R", "m", 1e-3, 1.0, 0.108, "bit radius"),
    "gamma": Range("gamma", "1", 0.0, 5.0, 1.0, "bit geometry number (T = W R gamma mu)"),
    "mu_s": Range("mu_s", "1", 0.0, 5.0, 0.8, "static friction coefficient (>= mu_c)"),
    "mu_c": Range("mu_c", "1", 0.0, 5.0, 0.5, "Coulomb (kinetic) friction coefficient"),
    "omega_s": Range("omega_s", "rad/s", 0.0, 1e3, 1.0, "Stribeck decay speed",
                     lo_open=True),
}


# -- forces ---------------------------------------------------------------------------------
@njit
def mu(omega, P):
    """mu(omega) = mu_c + (mu_s - mu_c) exp(-|omega|/omega_s) (dimensionless speeds)."""
    return P[P_MUC] + (P[P_MUS] - P[P_MUC]) * math.exp(-abs(omega) / P[P_WS])


@njit
def accelerations(mode, up, phip, phi, phit, D, P):
    """(u'', phi''): no axial motion; the torsional balance above (zero while stuck)."""
    if mode == STICK:
        return 0.0, 0.0
    om0 = P[P_OM0]
    return 0.0, (phit - phi) + P[P_TQ] * mu(om0, P) - P[P_TQ] * (1.0 + P[P_WIN]) * mu(
        om0 + phip, P)


@njit
def net_torque(phi, phit, P):
    """String torque minus the static friction torque, over C (the stick decision)."""
    return (phit - phi) + P[P_TQ] * mu(P[P_OM0], P) - P[P_TQ] * (1.0 + P[P_WIN]) * P[P_MUS]


@njit
def bit_forces(mode, up, phip, D, phi, phit, P):
    """(W, T) over (W0, C): the weight, and the friction torque (held: the string torque)."""
    w = 1.0 + P[P_WIN]
    if mode == STICK:
        return w, P[P_TQ] * mu(P[P_OM0], P) + phit - phi
    return w, P[P_TQ] * w * mu(P[P_OM0] + phip, P)


# -- the kernel interface -------------------------------------------------------------------
@njit(inline=True)
def held(mode):
    return 1 if mode == STICK else 0


@njit(inline=True)
def off_bottom(mode):
    return False


@njit(inline=True)
def mode_event(mode, method, j, P):
    if j > 0 or P[P_FROZEN] != 0.0:
        return -1
    return E_STICK if mode == SLIP else E_SLIP


@njit(inline=True)
def event_value(et, mode, method, up, phip, phi, phit, D, P):
    """Stick when the speed reaches 0 (a hair past it, as the RGD law's); slip when the
    string torque leaves the static friction."""
    if et == E_STICK:
        return phip + P[P_OM0] + 1e-12 * (1.0 + P[P_OM0])
    return 1e-12 * (1.0 + P[P_TQ] * P[P_MUS]) - net_torque(phi, phit, P)


@njit(inline=True)
def event_tol(P):
    return 1e-13 * (1.0 + P[P_OM0] + P[P_TQ])


@njit
def transition(et, mode, method, up, D, P):
    if et == E_STICK:
        return STICK, -P[P_V0]
    return SLIP, math.nan


@njit
def initial_mode(method, up, phip, D, P):
    if P[P_OM0] + phip <= 0.0 and P[P_FROZEN] == 0.0:
        return STICK
    return SLIP


@njit(inline=True)
def max_step(mode, up, P):
    return math.inf


# -- parameters -----------------------------------------------------------------------------
@dataclass(frozen=True)
class VWDimParams:
    """Dimensionless parameters: omega0 = Omega0 t*, tq = W0 R gamma / C [rad], mu_s, mu_c,
    ws = omega_s t*. The bit neither cuts nor penetrates (v0 = delta0 = 0); the delay of the
    coupled model is one revolution (n = 1), which this law does not use."""

    omega0: float
    tq: float
    mu_s: float
    mu_c: float
    ws: float

    def __post_init__(self):
        for name, lo in (("omega0", 1e-3), ("tq", 0.0), ("ws", 0.0)):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > lo):
                raise ParameterError(name, v, f"a finite number > {lo:g}")
        check_mu(self.mu_s, self.mu_c)

    n = 1
    v0 = 0.0
    delta0 = 0.0

    @property
    def tau_n0(self) -> float:
        return 2.0 * math.pi / self.omega0

    def to_dict(self) -> dict:
        return asdict(self)


def check_mu(mu_s: float, mu_c: float) -> None:
    PARAMETERS["mu_s"].check(mu_s)
    PARAMETERS["mu_c"].check(mu_c)
    if mu_c > mu_s:
        raise ParameterError("mu_c", mu_c, f"<= mu_s = {mu_s:g} (velocity weakening: the "
                             "static coefficient is the larger)")


@dataclass(frozen=True)
class VWSIParams:
    """SI parameters: R [m], gamma [-], mu_s, mu_c [-], omega_s [rad/s] (the law's), and the
    BHA's I [kg m2], M [kg], C [N m/rad], W0 [N], Omega0 [rad/s]."""

    R: float
    gamma: float
    mu_s: float
    mu_c: float
    omega_s: float
    I: float
    M: float
    C: float
    W0: float
    Omega0: float

    def __post_init__(self):
        for name, r in {**PARAMETERS, **{k: SI[k] for k in ("I", "M", "C", "W0",
                                                            "Omega0")}}.items():
            object.__setattr__(self, name, r.check(getattr(self, name)))
        check_mu(self.mu_s, self.mu_c)

    n = 1

    @property
    def t_star(self) -> float:
        return math.sqrt(self.I / self.C)

    L_star = 1.0  # [m] (no cutting: the length scale of the axial outputs)

    @property
    def a(self) -> float:
        """Bit radius [m] (the area of the specific energy)."""
        return self.R
    V0 = 0.0  # [m/s] (no penetration)

    @property
    def T0(self) -> float:
        """Steady torque W0 R gamma mu(Omega0) [N m]."""
        return self.W0 * self.R * self.gamma * (
            self.mu_c + (self.mu_s - self.mu_c) * math.exp(-self.Omega0 / self.omega_s))

    @property
    def W_scale(self) -> float:
        return self.W0

    def to_dimensionless(self) -> VWDimParams:
        ts = self.t_star
        return VWDimParams(omega0=self.Omega0 * ts, tq=self.W0 * self.R * self.gamma / self.C,
                           mu_s=self.mu_s, mu_c=self.mu_c, ws=self.omega_s * ts)

    def to_dict(self) -> dict:
        return asdict(self)


def param_vector(p: VWDimParams, h: float, bound: float, eps: float = 1e3, eta: float = 1e-4,
                 tau_s: float = 1e-3, frozen: bool = False) -> np.ndarray:
    P = np.zeros(N_P)
    P[P_OM0], P[P_V0], P[P_N], P[P_TAUN0], P[P_DELTA0] = p.omega0, 0.0, 1.0, p.tau_n0, 0.0
    P[P_H], P[P_BOUND], P[P_EPS], P[P_ETA], P[P_TAUS] = h, bound, eps, eta, tau_s
    P[P_FROZEN] = 1.0 if frozen else 0.0
    P[P_OMTOP], P[P_WIN], P[P_HMAX] = p.omega0, 0.0, h
    P[P_TQ], P[P_MUS], P[P_MUC], P[P_WS] = p.tq, p.mu_s, p.mu_c, p.ws
    return complete(P)


def default_step(p: VWDimParams) -> float:
    """About 600 steps per torsional period 2 pi, at most tau_n0/8 and a tenth of the
    Stribeck speed's time at the steady speed."""
    return min(0.01, p.tau_n0 / 8.0, 0.1 * p.ws / p.omega0)


def default_history(p: VWDimParams, axial: float = 0.1, torsional: float = 0.05):
    """Steady rotation perturbed by a sine of the torsional time scale (no axial motion)."""
    af = torsional * p.omega0

    def hist(s):
        s = np.asarray(s, dtype=float)
        z = np.zeros_like(s)
        return z, z, af * np.sin(s), af * np.cos(s)

    return hist


def fast_rate(p: VWDimParams) -> float:
    return 1.0  # the torsional frequency (the time scale t*)


def default_bound(p: VWDimParams) -> float:
    return 1e6 * max(1.0, p.omega0, p.tq)


# -- the omega_s -> 0 limit --------------------------------------------------------------------
def coulomb_cycle(omega0: float, dT: float) -> dict:
    """The stick-slip cycle of the limit omega_s -> 0 (Coulomb friction with stiction: mu_c
    while turning, mu_s at rest), dimensionless (t* = sqrt(I/C), torques over C), drive speed
    omega0, static excess dT = tq (mu_s - mu_c) over the kinetic torque.

    Slip starts from rest at the static torque: with y the string torque minus the kinetic
    one, y'' = -y, y(0) = dT, y'(0) = omega0, the bit speed omega0 - y' = omega0 (1 - cos t)
    + dT sin t returns to 0 after pi + 2 atan(omega0/dT), at y = -dT; stuck, the spring winds
    back up to +dT at the drive speed in 2 dT/omega0. Returns period, slip, stick (times),
    stick_fraction and peak_speed = omega0 + sqrt(omega0^2 + dT^2) (the bit's largest
    speed)."""
    slip = math.pi + 2.0 * math.atan(omega0 / dT)
    stick = 2.0 * dT / omega0
    return {"period": slip + stick, "slip": slip, "stick": stick,
            "stick_fraction": stick / (slip + stick),
            "peak_speed": omega0 + math.hypot(omega0, dT)}


def steady_rotation_roots(omega0: float, tq: float, mu_s: float, mu_c: float,
                          ws: float) -> tuple[complex, complex]:
    """The two roots s of the steady rotation at omega0 linearised (dimensionless, t* =
    sqrt(I/C), the top drive at constant speed, w_in = 0): with phi the angle's perturbation,
    phi'' + c phi' + phi = 0, c = tq mu'(omega0) = -tq (mu_s - mu_c)/ws exp(-omega0/ws) <= 0
    (the friction slope: negative damping), so s = -c/2 +- sqrt(c^2/4 - 1). For mu_s > mu_c
    the growth rate Re s = -c/2 > 0 (|c| < 2): the steady rotation of this bit is unstable at
    every speed, with a rate that falls like exp(-omega0/ws). Roots ordered by real part."""
    c = -tq * (mu_s - mu_c) / ws * math.exp(-abs(omega0) / ws)
    disc = complex(0.25 * c * c - 1.0) ** 0.5
    return -0.5 * c + disc, -0.5 * c - disc


# -- Jacobians and saltation ------------------------------------------------------------------
def jacobians(mode: int, up: float, phip: float, D: float, omega_d: float, vel_d: float,
              P: np.ndarray):
    """(A, B, Bu), z = (u, u', phi, phi', phi_top): no delay (B = 0); in slip d phi''/d phi'
    = -tq (1 + w_in) mu'(omega) > 0 (the negative damping of velocity weakening)."""
    A = np.zeros((5, 5))
    B = np.zeros((5, 5))
    Bu = np.zeros((5, 2))
    Bu[4, 0] = 1.0
    A[0, 1] = 1.0
    if mode == STICK:
        return A * 0.0, B, Bu * 0.0
    A[2, 3] = 1.0
    om = P[P_OM0] + phip
    dmu = -(P[P_MUS] - P[P_MUC]) / P[P_WS] * math.exp(-abs(om) / P[P_WS]) * math.copysign(
        1.0, om)
    A[3, 2] = -1.0
    A[3, 4] = 1.0
    A[3, 3] = -P[P_TQ] * (1.0 + P[P_WIN]) * dmu
    Bu[3, 1] = -P[P_TQ] * mu(om, P)
    return A, B, Bu


def saltation(mode_from: int, mode_to: int, p) -> np.ndarray:
    """The coupled Floquet analysis integrates through slip only: a stick or slip event has
    no saltation here (ParameterError naming it)."""
    raise ParameterError("event", f"{MODE_NAMES[mode_from]} -> {MODE_NAMES[mode_to]}",
                         "none: the velocity-weakening law's orbits that stick are analysed "
                         "by shooting (finite-difference monodromy), not by coupled-floquet")


def _law():
    from .base import BitLaw

    return BitLaw(
        name="velocity-weakening", summary="frictional bit at a constant weight, T = W R gamma "
        "mu(omega) with mu = mu_c + (mu_s - mu_c) exp(-|omega|/omega_s), exact Filippov stick",
        kernel=sys.modules[__name__], parameters=PARAMETERS, methods=("filippov",),
        si_class=VWSIParams, dim_class=VWDimParams, param_vector=param_vector,
        default_step=default_step, default_history=default_history,
        default_bound=default_bound, fast_rate=fast_rate, jacobians=jacobians, saltation=saltation,
        mode_names=MODE_NAMES, event_names=EVENT_NAMES, stuck_modes=(STICK,),
        off_bottom_modes=(), slip_modes=(SLIP,),
        sources=("physics/laws/velocity_weakening.py", "physics/laws/base.py"))


@hookimpl
def fmu_drill_bit_laws():
    return [_law()]
