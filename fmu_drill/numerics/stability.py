"""Linear stability of steady drilling of the simulated system (issue 17, MODEL.md section 10).

The model is the one :class:`~fmu_drill.numerics.drilling_system.DrillingSystem` steps, read
through the same definition (:func:`~fmu_drill.numerics.drilling_system.preset_system`): the
string's sections of both wave families with their distributed viscous damping
(:mod:`.linear_string`), the bit model's lumped spring C, inertia I and mass M, the string's
end inertia J_B, the RGD law (cutting stiffness k_c = n a zeta eps [N/m] and k_t = n a^2 eps/2
[N m/m] on the depth of cut per blade, delay t_N = 2 pi/(n Omega)), and at the top the hook
(``"load"`` held or ``"velocity"`` held, axially) and the top drive's controller impedance
(torsion; or ``"velocity"``: the top speed prescribed, the paper's lumped model).

Linearization (slip on bottom, mode V+): the contact force stays at n a l sigma (full contact
while the bit moves down), so only the cutting terms vary: with u, phi the bit's perturbed
axial displacement and angle, E = exp(-s t_N) and rho = V0/Omega [m/rad],

    delta d = (1 - E)(u - rho phi)          (the delay's change -(phi - phi~)/Omega, eq. (10))
    M s^2 u = F_string - k_c delta d,       I s^2 phi = -C (phi - phi_L) - k_t delta d

and the string's bottom end J_B s^2 phi_L = T(L) - C (phi_L - phi). In velocities, with
Z_a(s), Y_t(s) the impedances the bit sees (the axial string; the torsional string and J_B
behind the spring C), A = M s + Z_a, B = I s + Y_t and e(s) = (1 - E)/s:

    axial (rotation prescribed):   A + k_c e = 0
    torsional (axial motion held): B - k_t rho e = 0
    coupled:                       A B + e (k_c B - k_t rho A) = 0     (the e^2 terms cancel)

:func:`characteristic` evaluates these times the denominators of Z_a and Y_t and times
exp(-s sum tau): an entire function with the same zeros in Re s >= 0 (a passive string has
no poles there). It has no root at s = 0 from the axial shift (the velocity form removes it).

The bound right of which no root lies (:meth:`LinearDrilling.sigma_bound`): Z_a and Y_t are
positive real (a damped string with a passive top: held, free, or a PI drive; ZTorque's
impedance is checked on the imaginary axis), so Re A >= M sigma, Re B >= I sigma and
|e| <= 2/sigma for Re s = sigma > 0; the coupled function is A B (1 + e (k_c/A - k_t rho/B)),
which cannot vanish when sigma^2 > 2 (k_c/M + k_t rho/I). Axial alone: sigma^2 > 2 k_c/M;
torsional alone: sigma^2 > 2 k_t rho/I.

Wall friction: a deviated preset's wall contact (Coulomb at every face, sliding while
drilling) is constant while it slides and drops out, except through the split of mu_d P
between the families by the slip direction; that linearization is not in this module yet,
and a preset with a well whose friction is on is refused (:func:`linear_from_preset`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, check_range
from ..physics.string import StringPreset, WaveLine, as_preset
from ..physics.topdrive import CONTROLLERS, TopDriveParams
from .linear_string import controller_polynomials, propagate, travel_time

FAMILIES = ("axial", "torsional", "coupled")
ROTATIONS = ("prescribed", "dynamic")
HOOKS = ("load", "velocity")


def _delay_factor(s: np.ndarray, t_n: float) -> np.ndarray:
    """e(s) = (1 - exp(-s t_N))/s, entire (its series near 0)."""
    x = s * t_n
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    return np.where(small, t_n * (1.0 - x / 2.0 + x * x / 6.0 - x ** 3 / 24.0),
                    -np.expm1(-xs) / np.where(small, 1.0, s))


@dataclass(frozen=True)
class LinearDrilling:
    """The linearized drilling system (module docstring). SI: M [kg], I [kg m^2], C
    [N m/rad], end_inertia J_B [kg m^2], k_c [N/m], k_t [N m/m], rho = V0/Omega [m/rad],
    t_n [s]; ``top`` the torsional top (a TopDriveParams or "velocity"), ``hook`` the axial
    top ("load" or "velocity"); ``steady`` the steady state (Omega, V0, W0, T0, ...)."""

    axial: tuple[WaveLine, ...]
    torsion: tuple[WaveLine, ...]
    M: float
    I: float
    C: float
    end_inertia: float
    k_c: float
    k_t: float
    rho: float
    t_n: float
    top: TopDriveParams | str = "velocity"
    hook: str = "load"
    family: str = "coupled"
    steady: dict = field(default_factory=dict)
    end_damping_axial: float = 0.0  # N s/m at the string's bottom (the wall, linearized)
    end_damping_torsion: float = 0.0  # N m s/rad

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ParameterError("family", self.family, "one of " + ", ".join(FAMILIES))
        if self.hook not in HOOKS:
            raise ParameterError("hook", self.hook, "one of " + ", ".join(HOOKS))
        if not (isinstance(self.top, TopDriveParams) or self.top == "velocity"):
            raise ParameterError("top", self.top, "a TopDriveParams or 'velocity'")

    # -- the characteristic function ------------------------------------------------------
    def _axial(self, s):
        """(A u_L, u_L): A = M s + Z_a times the axial string's bottom displacement."""
        u, g = propagate(s, self.axial, self.hook)
        return (self.M * s + self.end_damping_axial) * u - g, u

    def _torsional(self, s):
        """(B D_t, D_t): B = I s + Y_t times the denominator of Y_t."""
        u, g = propagate(s, self.torsion, self.top)
        jb, c, cw = self.end_inertia, self.C, self.end_damping_torsion
        den = (jb * s * s + cw * s + c) * u - s * g
        num = c * ((jb * s + cw) * u - g)
        return self.I * s * den + num, den

    def characteristic(self, s) -> np.ndarray:
        """The entire characteristic function of the family at s (complex, any shape),
        normalised by exp(-s sum tau) and constants (roots unchanged)."""
        s = np.asarray(s, dtype=complex)
        e = _delay_factor(s, self.t_n)
        if self.family == "axial":
            a, u = self._axial(s)
            return (a + self.k_c * e * u) / self._scale_a
        b, d = self._torsional(s)
        if self.family == "torsional":
            return (b - self.k_t * self.rho * e * d) / self._scale_t
        a, u = self._axial(s)
        return (a * b + e * (self.k_c * b * u - self.k_t * self.rho * a * d)) / (
            self._scale_a * self._scale_t)

    __call__ = characteristic

    @property
    def _scale_a(self) -> float:
        return self.M * max(1.0, math.sqrt(self.k_c / self.M))

    @property
    def _scale_t(self) -> float:
        return self.I * self.C * max(1.0, math.sqrt(self.C / self.I))

    # -- bounds and sizes -----------------------------------------------------------------
    def sigma_bound(self) -> tuple[float, str | None]:
        """(sigma, reason): no root lies right of Re s = sigma (module docstring); reason is
        None when the bound holds, else why it is not proven (a top that is not passive)."""
        kc_m = self.k_c / self.M
        kt_i = self.k_t * abs(self.rho) / self.I
        b2 = {"axial": 2 * kc_m, "torsional": 2 * kt_i, "coupled": 2 * (kc_m + kt_i)}
        sigma = math.sqrt(b2[self.family])
        reason = None
        if self.family != "axial" and isinstance(self.top, TopDriveParams):
            reason = _passivity(self.top)
        lines = (self.axial if self.family != "torsional" else ()) + (
            self.torsion if self.family != "axial" else ())
        ends = (self.end_damping_axial if self.family != "torsional" else 0.0,
                self.end_damping_torsion if self.family != "axial" else 0.0)
        if min((ln.damping for ln in lines), default=0.0) < 0 or min(ends) < 0:
            reason = ("a negative damping (the Stribeck slope of the wall friction): the "
                      "string is not passive, no bound on the real parts is proven")
        return sigma, reason

    def roots(self, fmax_hz: float, re_min: float = -2.0):
        """The rightmost roots up to ``fmax_hz`` [Hz] and the certified count of roots with
        Re s > 0 (:func:`.stability_roots.certified_roots`): a RootSet."""
        from .stability_roots import certified_roots

        check_range("fmax", fmax_hz, 0.0, 1e3, lo_open=True, unit="Hz")
        check_range("re_min", re_min, -50.0, 0.0, hi_open=True, unit="1/s")
        sigma, why = self.sigma_bound()
        sigma = max(1.05 * sigma, 1.0)
        wmax = 2 * math.pi * fmax_hz
        dw = min(math.pi / (6.0 * (self.travel_time + self.t_n)), wmax / 64.0)
        return certified_roots(self.characteristic, sigma, wmax, re_min, dw, why)

    @property
    def travel_time(self) -> float:
        """The travel times the function carries: sum L/c of the families in it [s]."""
        t = 0.0
        if self.family in ("axial", "coupled"):
            t += travel_time(self.axial)
        if self.family in ("torsional", "coupled"):
            t += travel_time(self.torsion)
        return t

    @property
    def damping_min(self) -> float:
        """The smallest damping of the lines in the function [1/s] (the neutral chains of
        the string approach Re s = -k/2)."""
        lines = (self.axial if self.family != "torsional" else ()) + (
            self.torsion if self.family != "axial" else ())
        return min((ln.damping for ln in lines), default=0.0)


def _passivity(p: TopDriveParams) -> str | None:
    """None when the top drive's impedance is positive real (Re Zc(i w) >= 0 for all w and
    no pole in Re s > 0), else the reason. PI: Kp, Ki >= 0 and J - Jc > 0 make it so;
    ZTorque: its pole is real negative and Re Zc(i w) is checked on 0.1 mHz - 10 kHz (the
    sign of the even polynomial Re(N(i w) conj(i w D(i w))))."""
    if p.controller != "ztorque":
        return None
    num, den = controller_polynomials(p)
    # Re(N(iw) * conj(iw D(iw))) as a polynomial in w: sample its sign densely in log w
    w = np.geomspace(2 * math.pi * 1e-4, 2 * math.pi * 1e4, 4000)
    val = (np.polyval(num, 1j * w) * np.conj(1j * w * np.polyval(den, 1j * w))).real
    if np.any(val < 0):
        f = w[np.argmin(val)] / (2 * math.pi)
        return f"the ZTorque impedance is not passive (Re Zc < 0 near {f:.3g} Hz)"
    return None


def _represented(string, dt: float):
    """The (axial, torsional) lines of ``string`` with the lengths of its discretisation at
    the cell travel time dt [s] (the stepper's own rounding)."""
    from dataclasses import replace

    from .string_kernel import DrillStringModel

    m = DrillStringModel(string, dt=check_range("string_dt", dt, 1e-6, 1.0, unit="s"))
    out = []
    for model in (m.axial, m.torsion):
        out.append(tuple(replace(ln, length=float(x)) for ln, x in
                         zip(model.lines, model.represented_lengths, strict=True)))
    return out[0], out[1]


def linear_from_preset(preset: str | StringPreset, controller: str = "softspeed",
                       rpm: float | None = None, wob: float | None = None,
                       family: str = "coupled", rotation: str | None = None,
                       hook: str = "load", top: str | None = None,
                       string_dt: float | None = None) -> LinearDrilling:
    """The linearized system of a string preset at (rpm [rev/min], wob [N]) (defaults the
    preset's), through :func:`~fmu_drill.numerics.drilling_system.preset_system` (the
    system the simulator builds). ``rotation`` "prescribed" (Omega fixed, t_N fixed) is the
    axial loop alone (family "axial"; None: the family's own, prescribed for "axial" and
    dynamic for the others); ``top`` "velocity" replaces the top drive by a held
    top speed. Raises ParameterError when steady drilling does not exist (weight not above
    the contact force n a l sigma: no penetration) or is outside the bit model's ranges.

    ``string_dt`` [s]: linearize the discretised string of that cell travel time instead of
    the continuum: each section with its represented length N_i c_i dt
    (:attr:`~fmu_drill.numerics.string_kernel.StringModel.represented_lengths`, the true
    length rounded to whole cells), as the simulator with ``string_dt`` steps it."""
    from .drilling_system import preset_system

    if family not in FAMILIES:
        raise ParameterError("family", family, "one of " + ", ".join(FAMILIES))
    if rotation is None:  # the family's own: the axial loop has the rotation prescribed
        rotation = "prescribed" if family == "axial" else "dynamic"
    if rotation not in ROTATIONS:
        raise ParameterError("rotation", rotation, "one of " + ", ".join(ROTATIONS))
    if rotation == "dynamic" and family == "axial":
        raise ParameterError("rotation", rotation, "'prescribed' with family axial (the "
                             "axial loop with a dynamic rotation is family coupled)")
    if hook not in HOOKS:
        raise ParameterError("hook", hook, "one of " + ", ".join(HOOKS))
    if controller not in CONTROLLERS:
        raise ParameterError("controller", controller, "one of " + ", ".join(CONTROLLERS))
    if rotation == "prescribed":
        if family == "torsional":
            raise ParameterError("rotation", rotation, "'dynamic' with family torsional (the "
                                 "torsional loop is the rotation)")
        family = "axial"
    if rpm is not None:
        check_range("rpm", rpm, 1.0, 400.0, unit="rev/min")
    if wob is not None:
        check_range("wob", wob, 0.0, 1e7, lo_open=True, unit="N")
    p = as_preset(preset)
    try:
        _, string, bit, tdp = preset_system(p, controller, rpm, wob)
        bit.to_dimensionless()  # the bit model's ranges (it refuses the same set)
    except ParameterError as exc:
        if exc.name not in ("W0", "Omega0", "v0", "omega0"):
            raise
        w = p.bit.get("W0") if wob is None else wob
        r = p.rpm if rpm is None else rpm
        raise ParameterError("wob", w, f"a weight with a steady drilling at {r:g} rpm "
                             f"(N; here {exc.name} = {exc.value!r}: {exc.allowed})") from None
    omega, v0 = bit.Omega0, bit.V0
    steady = {"omega": omega, "rpm": omega * 30.0 / math.pi, "rop": v0,
              "rop_m_per_h": v0 * 3600.0, "wob": bit.W0, "torque": bit.T0,
              "depth_of_cut": bit.d0, "t_n": bit.t_n0,
              "contact_force": bit.n * bit.a * bit.l * bit.sigma}
    axial, torsion = string.lines("axial"), string.lines("torsional")
    if string_dt is not None:
        axial, torsion = _represented(string, string_dt)
    end_a = end_t = 0.0
    if p.well is not None and not p.well.frictionless:
        from .linear_wall import wall_lines

        axial, torsion, end_a, end_t, info = wall_lines(p, string, bit.W0, v0, omega, axial,
                                                         torsion)
        steady["wall"] = info
    return LinearDrilling(
        axial=axial, torsion=torsion, M=bit.M, I=bit.I,
        C=bit.C, end_inertia=string.end_inertia, k_c=bit.n * bit.a * bit.zeta * bit.eps,
        k_t=bit.n * bit.a ** 2 * bit.eps / 2.0, rho=v0 / omega, t_n=bit.t_n0,
        top="velocity" if top == "velocity" else tdp, hook=hook, family=family,
        steady=steady, end_damping_axial=end_a, end_damping_torsion=end_t)


__all__ = ["LinearDrilling", "linear_from_preset", "FAMILIES", "ROTATIONS", "HOOKS"]
