"""Top drive: rotary inertia, motor torque limit and the three speed controllers of MODEL.md 6.

    J omega' = tau_m - tau_string,   |tau_m| <= tau_max,   phi_top' = omega       (MODEL.md 6)

Controllers (e = Omega_sp - omega, Z = J_p sqrt(G rho) the torsional impedance of the pipe):

* ``stiff``: PI, tau_m = Kp e + Ki int e with Kp = kp_stiff Z, Ki = ki_stiff J;
* ``softspeed``: tuned PI (SoftSpeed/SoftTorque), Kp = k Z, Ki = (2 pi f_t)^2 (J - Jc), plus the
  inertia compensation Jc omega' (the apparent inertia of the drive becomes J - Jc);
* ``ztorque``: the string torque is estimated as tau0 = tau_m - J omega', high-passed (first
  order, corner f_hp) and fed back as e = Omega_sp - omega - k_zt HP(tau0)/Z into the stiff PI.

Discretisation (one step of length h): implicit Euler in omega for the linear part of the
controller, so the stiff PI stays stable at any h; with the motor saturated the torque is the
limit and the integrator is frozen (anti-windup). The ZTorque estimate uses the torque and
acceleration of the previous step (one step lag). SI units throughout.

The laws are njit functions of scalars (:func:`ztorque_setpoint`, :func:`pi_drive_step`, and
:func:`topdrive_step` which combines them): the :class:`TopDrive` class (and so the TopDrive
FMU, numba off) and the fused in-process loop of
:mod:`fmu_drill.numerics.drilling_system` (numba on) call the same definitions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..errors import ParameterError, check_positive, check_range
from ..jit import njit

CONTROLLERS = ("stiff", "softspeed", "ztorque")
CTRL_STIFF, CTRL_SOFTSPEED, CTRL_ZTORQUE = range(3)  # codes: index in CONTROLLERS


def pipe_impedance(outer_diameter: float = 0.127, inner_diameter: float = 0.1086,
                   shear_modulus: float = 79.3e9, density: float = 7850.0) -> float:
    """Torsional impedance Z = J_p sqrt(G rho) [N m s/rad] of a pipe (5 in drill pipe default)."""
    jp = math.pi / 32.0 * (outer_diameter**4 - inner_diameter**4)
    return jp * math.sqrt(shear_modulus * density)


@dataclass(frozen=True)
class TopDriveParams:
    """Top drive and controller settings (SI).

    J [kg m^2] drive inertia; omega_sp [rad/s] speed set-point; tau_max [N m] motor torque limit;
    Z [N m s/rad] pipe impedance; kp_stiff [-], ki_stiff [1/s^2] stiff PI gains (Kp = kp_stiff Z,
    Ki = ki_stiff J); k_soft [-] SoftSpeed gain (Kp = k_soft Z); f_t [Hz] SoftSpeed tuning
    frequency (the stick-slip frequency); Jc [kg m^2] inertia compensation (< J); k_zt [-]
    ZTorque feedback gain in [0, 1]; f_hp [Hz] ZTorque high-pass corner.
    """

    controller: str = "softspeed"
    J: float = 500.0
    omega_sp: float = 6.283
    tau_max: float = 40e3
    Z: float = pipe_impedance()
    kp_stiff: float = 50.0
    ki_stiff: float = 5.0
    k_soft: float = 2.0
    f_t: float = 0.18
    Jc: float = 0.0
    k_zt: float = 0.5
    f_hp: float = 0.05

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise ParameterError("controller", self.controller, "one of " + ", ".join(CONTROLLERS))
        for name in ("J", "tau_max", "Z", "kp_stiff", "k_soft", "f_t", "f_hp"):
            check_positive(name, getattr(self, name))
        check_range("omega_sp", self.omega_sp, -1e3, 1e3, unit="rad/s")
        check_range("ki_stiff", self.ki_stiff, 0.0, 1e6)
        check_range("Jc", self.Jc, 0.0, self.J, hi_open=True, unit="kg m^2 (< J)")
        check_range("k_zt", self.k_zt, 0.0, 1.0)

    def gains(self) -> tuple[float, float, float]:
        """(Kp [N m s/rad], Ki [N m/rad], Jc [kg m^2]) of the selected controller."""
        if self.controller == "softspeed":
            return self.k_soft * self.Z, (2 * math.pi * self.f_t) ** 2 * (self.J - self.Jc), self.Jc
        return self.kp_stiff * self.Z, self.ki_stiff * self.J, 0.0

    def with_(self, **kw) -> TopDriveParams:
        return replace(self, **kw)


@njit
def ztorque_setpoint(sp, tau_m, accel, hp, tau0_prev, J, Z, k_zt, f_hp, h):
    """ZTorque: the string-torque estimate tau0 = tau_m - J omega' (of the previous step),
    high-passed (implicit first order, corner f_hp [Hz]) and fed back into the set-point.

    Returns (sp - k_zt HP(tau0)/Z, hp, tau0); a NaN ``tau0_prev`` (no previous estimate)
    starts the filter at tau0.
    """
    tau0 = tau_m - J * accel  # string-torque estimate, one step lag
    if math.isnan(tau0_prev):
        tau0_prev = tau0
    a = 1.0 / (1.0 + 2 * math.pi * f_hp * h)
    hp = a * (hp + tau0 - tau0_prev)
    return sp - k_zt * hp / Z, hp, tau0


@njit
def pi_drive_step(w, int_e, sp, tau_string, h, J, jc, kp, ki, tau_max):
    """One step of the drive J omega' = tau_m - tau_string under the PI law
    tau_m = Kp e + Ki int e + Jc omega' (e = sp - omega): implicit Euler in omega on the
    apparent inertia J - Jc; a saturated motor gives |tau_m| = tau_max and freezes the
    integrator (anti-windup). Returns (omega_new, int_e, tau_m)."""
    j_eff = J - jc
    w_new = (j_eff * w + h * (kp * sp + ki * int_e - tau_string)) / (j_eff + h * kp)
    tau_m = kp * (sp - w_new) + ki * int_e + jc * (w_new - w) / h
    if abs(tau_m) > tau_max:
        tau_m = math.copysign(tau_max, tau_m)
        w_new = w + h * (tau_m - tau_string) / J
    else:
        int_e += h * (sp - w_new)
    return w_new, int_e, tau_m


@njit
def topdrive_step(ctrl, h, tau_string, omega, phi, int_e, hp, tau0_prev, tau_m, accel,
                  omega_sp, J, jc, kp, ki, tau_max, Z, k_zt, f_hp):
    """One step of length h [s] of the top drive (MODEL.md 6) with ``tau_string`` [N m] held:
    controller ``ctrl`` (``CTRL_*``), gains kp, ki, jc of :meth:`TopDriveParams.gains`.
    Returns the new (omega, phi, int_e, hp, tau0_prev, tau_m, accel)."""
    sp = omega_sp
    if ctrl == CTRL_ZTORQUE:
        sp, hp, tau0_prev = ztorque_setpoint(sp, tau_m, accel, hp, tau0_prev, J, Z, k_zt,
                                             f_hp, h)
    w_new, int_e, tau_m = pi_drive_step(omega, int_e, sp, tau_string, h, J, jc, kp, ki,
                                        tau_max)
    accel = (w_new - omega) / h
    phi += 0.5 * h * (omega + w_new)
    return w_new, phi, int_e, hp, tau0_prev, tau_m, accel


class TopDrive:
    """State (omega, phi_top, int e, ZTorque filter) and the step of MODEL.md section 6."""

    state_names = ("omega", "phi_top", "int_e", "hp", "tau0_prev", "tau_m", "accel")

    def __init__(self, params: TopDriveParams, omega0: float | None = None):
        self.p = params
        self.kp, self.ki, self.jc = params.gains()
        self.ctrl = CONTROLLERS.index(params.controller)
        self.omega = params.omega_sp if omega0 is None else float(omega0)
        self.phi = 0.0
        self.int_e = 0.0
        self.hp = 0.0  # high-passed torque estimate (ZTorque)
        self.tau0_prev = math.nan  # torque estimate of the previous step (ZTorque)
        self.tau_m = 0.0
        self.accel = 0.0
        self.t = 0.0

    def preload(self, tau_string: float) -> None:
        """Start in steady state against ``tau_string``: the integrator holds the torque."""
        self.int_e = tau_string / self.ki if self.ki > 0 else 0.0
        self.tau_m = tau_string
        self.tau0_prev = tau_string

    def step(self, h: float, tau_string: float) -> None:
        """Advance by ``h`` [s] with the string torque ``tau_string`` [N m] held constant."""
        p = self.p
        (self.omega, self.phi, self.int_e, self.hp, self.tau0_prev, self.tau_m,
         self.accel) = topdrive_step(self.ctrl, h, tau_string, self.omega, self.phi,
                                     self.int_e, self.hp, self.tau0_prev, self.tau_m,
                                     self.accel, p.omega_sp, p.J, self.jc, self.kp, self.ki,
                                     p.tau_max, p.Z, p.k_zt, p.f_hp)
        self.t += h

    def get_state(self) -> tuple:
        return (self.omega, self.phi, self.int_e, self.hp, self.tau0_prev, self.tau_m,
                self.accel, self.t)

    def set_state(self, s: tuple) -> None:
        (self.omega, self.phi, self.int_e, self.hp, self.tau0_prev, self.tau_m, self.accel,
         self.t) = (float(x) for x in s)
