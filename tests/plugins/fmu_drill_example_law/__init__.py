"""A third-party bit-rock law (tests the law plugin interface): a Coulomb-viscous frictional
bit with stiction, ``coulomb-viscous``, registered through the entry-point group
``fmu_drill.laws`` of the example plugins (tests/plugins/pyproject.toml). A law imports only
what the DrillBit FMU carries (numpy, math, fmu_drill's base modules and physics.laws): inside
the FMU ``fmu_drill`` may be the FMU's own bundled copy.

    I Phi'' = C (Phi_top - Phi) - T,  T = W R gamma (mu_c + c_v Phi') while slipping,
    stuck while |C (Phi_top - Phi)| <= W R gamma mu_s

Dimensionless (t* = sqrt(I/C), torques over C): tq = W0 R gamma / C, cv = c_v / t*. With
c_v = 0 the slip phase is a harmonic oscillation about the kinetic torque and the stick-slip
cycle has the closed-form period pi + 2 atan(omega0/dT) + 2 dT/omega0, dT = tq (mu_s - mu_c).

It uses only what fmu_drill offers a law (fmu_drill.jit.njit, the common parameter slots, the
BitLaw record and the hook marker): nothing in fmu_drill knows it.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass

import numpy as np

from fmu_drill.errors import ParameterError
from fmu_drill.jit import njit
from fmu_drill.physics.laws import BHA, BitLaw
from fmu_drill.physics.laws.base import (
    P_BOUND,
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
    P_WIN,
)
from fmu_drill.physics.laws.hookspec import hookimpl
from fmu_drill.ranges import Range

P_TQ, P_MUS, P_MUC, P_CV = P_LAW, P_LAW + 1, P_LAW + 2, P_LAW + 3
N_P = P_LAW + 4
DELAYED = False
SLIP, STICK = 0, 1

PARAMETERS = {
    "R": Range("R", "m", 1e-3, 1.0, 0.108, "bit radius"),
    "gamma": Range("gamma", "1", 0.0, 5.0, 1.0, "bit geometry number"),
    "mu_s": Range("mu_s", "1", 0.0, 5.0, 0.8, "static friction coefficient (>= mu_c)"),
    "mu_c": Range("mu_c", "1", 0.0, 5.0, 0.5, "Coulomb friction coefficient"),
    "c_v": Range("c_v", "s/rad", 0.0, 10.0, 0.0, "viscous friction coefficient per rad/s"),
}


@njit
def friction(om, P):
    return P[P_MUC] + P[P_CV] * om


@njit
def accelerations(mode, up, phip, phi, phit, D, P):
    if mode == STICK:
        return 0.0, 0.0
    om0 = P[P_OM0]
    return 0.0, (phit - phi) + P[P_TQ] * friction(om0, P) - P[P_TQ] * (1.0 + P[P_WIN]) * (
        friction(om0 + phip, P))


@njit
def bit_forces(mode, up, phip, D, phi, phit, P):
    w = 1.0 + P[P_WIN]
    if mode == STICK:
        return w, P[P_TQ] * friction(P[P_OM0], P) + phit - phi
    return w, P[P_TQ] * w * friction(P[P_OM0] + phip, P)


@njit
def held(mode):
    return 1 if mode == STICK else 0


@njit
def off_bottom(mode):
    return False


@njit
def mode_event(mode, method, j, P):
    if j > 0 or P[P_FROZEN] != 0.0:
        return -1
    return 0 if mode == SLIP else 1


@njit
def event_value(et, mode, method, up, phip, phi, phit, D, P):
    if et == 0:  # stick: the speed reaches 0
        return phip + P[P_OM0] + 1e-12 * (1.0 + P[P_OM0])
    net = (phit - phi) + P[P_TQ] * friction(P[P_OM0], P) - P[P_TQ] * (1.0 + P[P_WIN]) * P[P_MUS]
    return 1e-12 * (1.0 + P[P_TQ]) - net


@njit
def event_tol(P):
    return 1e-13 * (1.0 + P[P_OM0] + P[P_TQ])


@njit
def transition(et, mode, method, up, D, P):
    return (STICK, 0.0) if et == 0 else (SLIP, math.nan)


@njit
def initial_mode(method, up, phip, D, P):
    return STICK if P[P_OM0] + phip <= 0.0 else SLIP


@njit
def max_step(mode, up, P):
    return math.inf


@dataclass(frozen=True)
class CVDim:
    omega0: float
    tq: float
    mu_s: float
    mu_c: float
    cv: float
    n = 1
    v0 = 0.0
    delta0 = 0.0

    def __post_init__(self):
        if not (self.omega0 > 0 and self.tq >= 0 and self.cv >= 0 and self.mu_c <= self.mu_s):
            raise ParameterError("coulomb-viscous", asdict(self), "omega0 > 0, tq >= 0, cv >= 0, "
                                 "mu_c <= mu_s")

    @property
    def tau_n0(self) -> float:
        return 2.0 * math.pi / self.omega0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class CVSI:
    R: float
    gamma: float
    mu_s: float
    mu_c: float
    c_v: float
    I: float
    M: float
    C: float
    W0: float
    Omega0: float
    n = 1
    L_star = 1.0
    V0 = 0.0

    def __post_init__(self):
        for name, r in {**PARAMETERS, **BHA}.items():
            object.__setattr__(self, name, r.check(getattr(self, name)))

    @property
    def t_star(self) -> float:
        return math.sqrt(self.I / self.C)

    @property
    def a(self) -> float:
        return self.R

    @property
    def T0(self) -> float:
        return self.W0 * self.R * self.gamma * (self.mu_c + self.c_v * self.Omega0)

    @property
    def W_scale(self) -> float:
        return self.W0

    def to_dimensionless(self) -> CVDim:
        ts = self.t_star
        return CVDim(omega0=self.Omega0 * ts, tq=self.W0 * self.R * self.gamma / self.C,
                     mu_s=self.mu_s, mu_c=self.mu_c, cv=self.c_v / ts)

    def to_dict(self) -> dict:
        return asdict(self)


def param_vector(p, h, bound, eps=1e3, eta=1e-4, tau_s=1e-3, frozen=False):
    P = np.zeros(N_P)
    P[P_OM0], P[P_N], P[P_TAUN0] = p.omega0, 1.0, p.tau_n0
    P[P_H], P[P_BOUND], P[P_EPS], P[P_ETA], P[P_TAUS] = h, bound, eps, eta, tau_s
    P[P_FROZEN] = 1.0 if frozen else 0.0
    P[P_OMTOP], P[P_WIN], P[P_HMAX] = p.omega0, 0.0, h
    P[P_TQ], P[P_MUS], P[P_MUC], P[P_CV] = p.tq, p.mu_s, p.mu_c, p.cv
    return P


def default_history(p, axial=0.1, torsional=0.05):
    af = torsional * p.omega0

    def hist(s):
        s = np.asarray(s, dtype=float)
        z = np.zeros_like(s)
        return z, z, af * np.sin(s), af * np.cos(s)

    return hist


def jacobians(mode, up, phip, D, omega_d, vel_d, P):
    A = np.zeros((5, 5))
    B = np.zeros((5, 5))
    Bu = np.zeros((5, 2))
    Bu[4, 0] = 1.0
    A[0, 1] = 1.0
    if mode == STICK:
        return A * 0.0, B, Bu * 0.0
    A[2, 3] = 1.0
    A[3, 2] = -1.0
    A[3, 4] = 1.0
    A[3, 3] = -P[P_TQ] * (1.0 + P[P_WIN]) * P[P_CV]
    Bu[3, 1] = -P[P_TQ] * friction(P[P_OM0] + phip, P)
    return A, B, Bu


def saltation(mode_from, mode_to, p):
    raise ParameterError("event", (mode_from, mode_to), "no saltation (shooting only)")


LAW = BitLaw(
    name="coulomb-viscous", summary="third-party example: Coulomb-viscous friction with "
    "stiction at a constant weight", kernel=sys.modules[__name__], parameters=PARAMETERS,
    methods=("filippov",), si_class=CVSI, dim_class=CVDim, param_vector=param_vector,
    default_step=lambda p: min(0.01, p.tau_n0 / 8.0), default_history=default_history,
    default_bound=lambda p: 1e6 * max(1.0, p.omega0, p.tq), fast_rate=lambda p: 1.0,
    jacobians=jacobians, saltation=saltation, mode_names=("slip", "stick"),
    event_names=("stick", "slip"), stuck_modes=(STICK,), off_bottom_modes=(),
    slip_modes=(SLIP,))


@hookimpl
def fmu_drill_bit_laws():
    return [LAW]
