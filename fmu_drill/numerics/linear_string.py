"""The drill string linearized in the Laplace domain: the sections' exact transfer matrices.

The string model the simulator steps (:mod:`.string_stepper`, docs/string.md) is, per section
and per wave family, the damped wave equation (the damping acts on the velocity, as the
stepper's exp(-k dt) per cell)::

    rho A v_t = -F_x - k rho A v,   F_t = -E A v_x      (axial: v, F = -E A u_x; E A, rho A)
    rho J w_t = -T_x - k rho J w,   T_t = -G J w_x      (torsion: w, T = -G J phi_x)

For exponential solutions exp(s t) of the displacement u (angle phi), u_xx = gamma^2 u with
gamma = q/c, q = sqrt(s (s + k)); over a section of travel time tau = L/c and impedance
Z = A sqrt(E rho) (J sqrt(G rho)), with x = q tau,

    u(L) = cosh x u(0) - (tau/Z) shc(x) F(0),      shc(x) = sinh(x)/x
    F(L) = -Z tau s (s + k) shc(x) u(0) + cosh x F(0).

Every entry is an entire function of s (cosh and shc are even in x, so either branch of q
gives the same value): the characteristic functions built from them have no poles, which the
argument principle needs (:mod:`.stability`). The state carried here is (u, G) with
G = F/s (a force impulse): then a top that holds the force (the hook load) is (1, 0) and
the shift u -> u + const. (a root s = 0 of the displacement form) drops out; the transfer in
(u, G) is [[cosh x, -(s tau/Z) shc x], [-Z tau (s + k) shc x, cosh x]].

Scaling: every matrix is multiplied by exp(-s tau) (entire, never zero), so that the values
stay of order one on the imaginary axis and do not overflow to the right: a product over the
sections is the true product times exp(-s sum tau).

Top boundaries (``top``): ``"velocity"`` the top held (u(0) = 0: the hook's velocity held, or
a top speed prescribed), ``"load"`` the force held (F(0) = 0: the hook load held), or a
:class:`~fmu_drill.physics.topdrive.TopDriveParams`: the top drive's boundary impedance
Zc(s) (T(0) = -Zc(s) w_top), read from the controller's law (:func:`controller_polynomials`,
the same law as :func:`fmu_drill.physics.string.controller_impedance`, torque limit off).

numpy only; s may be an array (complex). SI units.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..physics.string import WaveLine
from ..physics.topdrive import TopDriveParams

TOP_KINDS = ("velocity", "load")


def _cosh_shc_scaled(x: np.ndarray, ls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cosh x, sinh(x)/x) times exp(ls) (ls = -s tau), for x = tau sqrt(s (s + k)) with the
    principal root (Re x >= 0): from exp(x + ls) and exp(-x + ls), which stay bounded where
    exp(x) alone would overflow (x - s tau = O(k tau) for large s); the series of shc for
    |x| < 1e-2 (no cancellation)."""
    ep = np.exp(x + ls)
    em = np.exp(-x + ls)
    ch = 0.5 * (ep + em)
    small = np.abs(x) < 1e-2
    if np.any(small):
        xq = np.where(small, 1.0, x)
        x2 = x * x
        ser = (1.0 + x2 / 6.0 * (1.0 + x2 / 20.0 * (1.0 + x2 / 42.0))) * np.exp(ls)
        sh = np.where(small, ser, 0.5 * (ep - em) / xq)
    else:
        sh = 0.5 * (ep - em) / x
    return ch, sh


def section_matrix(s, line: WaveLine) -> tuple[np.ndarray, ...]:
    """(m11, m12, m21, m22): the transfer matrix of ``line`` for (u, G = F/s), times
    exp(-s tau) (module docstring)."""
    s = np.asarray(s, dtype=complex)
    tau, z, k = line.travel_time, line.Z, line.damping
    x = tau * np.sqrt(s * (s + k))
    ch, sh = _cosh_shc_scaled(x, -s * tau)
    return ch, -(s * tau / z) * sh, -z * tau * (s + k) * sh, ch


def travel_time(lines) -> float:
    """sum L/c of the lines [s] (the exponent of the scaling)."""
    return float(sum(ln.travel_time for ln in lines))


def controller_polynomials(p: TopDriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (highest power first) of N(s), D(s) with Zc(s) = N(s)/(s D(s)), the top
    drive's boundary impedance [N m s/rad] with its controller, torque limit off:

    stiff PI and SoftSpeed: s Zc = (J - Jc) s^2 + Kp s + Ki, D = 1;
    ZTorque: N = (J s^2 + Kp s + Ki)(s + w_hp) Z, D = (s + w_hp) Z + (Kp s + Ki) k_zt
    (w_hp = 2 pi f_hp), from Zc = (Kp + Ki/s + J s)/(1 + (Kp + Ki/s) k_zt HP/Z),
    HP = s/(s + w_hp): the law of :class:`~fmu_drill.physics.topdrive.TopDrive`
    (:func:`fmu_drill.physics.string.controller_impedance` is the same, tested equal).
    """
    kp, ki, jc = p.gains()
    if p.controller != "ztorque":
        return np.array([p.J - jc, kp, ki]), np.array([1.0])
    whp = 2 * math.pi * p.f_hp
    num = np.polymul([p.J, kp, ki], [p.Z, p.Z * whp])
    den = np.polyadd([p.Z, p.Z * whp], [kp * p.k_zt, ki * p.k_zt])
    return num, den


def top_vector(s, top) -> tuple[np.ndarray, np.ndarray]:
    """(u(0), G(0)) of the top boundary ``top`` (module docstring), entire in s."""
    s = np.asarray(s, dtype=complex)
    one, zero = np.ones_like(s), np.zeros_like(s)
    if isinstance(top, TopDriveParams):
        num, den = controller_polynomials(top)
        return s * np.polyval(den, s), -np.polyval(num, s)
    if top == "velocity":
        return zero, one
    if top == "load":
        return one, zero
    raise ParameterError("top", top, "'velocity', 'load' or a TopDriveParams")


def propagate(s, lines, top) -> tuple[np.ndarray, np.ndarray]:
    """(u(L), G(L)) at the bottom of ``lines`` (top first) from the top boundary ``top``,
    times exp(-s sum tau)."""
    u, g = top_vector(s, top)
    for ln in lines:
        m11, m12, m21, m22 = section_matrix(s, ln)
        u, g = m11 * u + m12 * g, m21 * u + m22 * g
    return u, g


def bottom_impedance(s, lines, top) -> np.ndarray:
    """The string's impedance at its bottom, -F(L)/(s u(L)) [N s/m or N m s/rad]: the force
    (torque) the string puts on what is below per unit of its velocity (angular velocity)."""
    u, g = propagate(s, lines, top)
    return -g / u


__all__ = ["section_matrix", "propagate", "top_vector", "bottom_impedance",
           "controller_polynomials", "travel_time", "TOP_KINDS"]
