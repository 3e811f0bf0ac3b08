"""The distributed drill string (MODEL.md section 8): sections, wave properties, closed forms.

Torsion of a section of length L, outer/inner diameter D/d, shear modulus G, density rho::

    rho J omega_t = -T_x - k_t rho J omega,    T_t = -G J omega_x,    J = pi (D^4 - d^4)/32

with omega the angular velocity and T the transmitted torque (positive when the top leads the
bottom, i.e. the drilling torque; T = -G J phi_x, x measured down from the surface). Wave speed
c = sqrt(G/rho), impedance Z = J sqrt(G rho) [N m s/rad]; the Riemann invariants
a = omega + T/Z (travels down at +c) and b = omega - T/Z (up at -c).

Axial: the same equation with the axial velocity v [m/s] (positive down), the compressive
force F [N] (F = -E A u_x: positive when it pushes on what is below, the weight on bit at the
bottom), E, the area A = pi (D^2 - d^2)/4, c_a = sqrt(E/rho), Z_a = A sqrt(E rho) [N s/m] and
the axial damping k_a [1/s] (:attr:`Section.axial_damping`):

    rho A v_t = -F_x + w - k_a rho A v,     F_t = -E A v_x

with w the buoyed weight per metre. Gravity is removed by working with F~ = F + W_below(x),
W_below the buoyed weight of the string below x (its static tension): F~_x = F_x + w, so F~
obeys the homogeneous wave equation; F~ = F at the bottom (the force on the bit), and at the
top the hook load is the string's buoyed weight minus F~(0) (:func:`hook_load`). The wave
family (``kind`` "torsional" or "axial", :data:`FAMILIES`) picks (c, Z, damping, inertia)
of a section (:meth:`Section.wave`); every closed form below takes it.

At a change of section a torque wave reflects with (Z2 - Z1)/(Z2 + Z1) (a velocity wave with the
opposite sign) and transmits 2 Z2/(Z1 + Z2). A top drive with the boundary impedance Zc(s)
(T = -Zc(s) omega_top in perturbation) reflects an arriving torque wave with
R = (Zc - Z)/(Zc + Z): :func:`controller_impedance`, :func:`top_reflection`.

Closed forms (undamped): :func:`uniform_frequencies` (clamped or free top, end inertia J_B at
the bottom: beta tan beta = rho J L/J_B when clamped, f_k = (2k-1) c/(4L) for J_B = 0),
:func:`two_section_frequencies` (pipe + collars, clamped top, free bit:
tan(w L_p/c_p) tan(w L_c/c_c) = Z_p/Z_c) and, for any string of uniform sections,
:func:`continuum_frequencies` (the exact transfer matrix of each section; it contains the two).

numpy/math only. SI units throughout.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ParameterError, check_finite, check_range, reading
from ..ranges import STRING
from .mud_motor import MotorParams
from .topdrive import TopDriveParams
from .well import Well, vertical_well, well_from_dict

TOPS = ("clamped", "free")
FAMILIES = ("torsional", "axial")
GRAVITY = 9.80665  # m/s^2


# -- section properties ---------------------------------------------------------------------
def polar_moment(od: float, id_: float) -> float:
    """J = pi (D^4 - d^4)/32 [m^4]."""
    return math.pi * (od**4 - id_**4) / 32.0


def cross_section(od: float, id_: float) -> float:
    """A = pi (D^2 - d^2)/4 [m^2]."""
    return math.pi * (od**2 - id_**2) / 4.0


@dataclass(frozen=True)
class Material:
    """G [Pa] shear modulus, E [Pa] Young's modulus, rho [kg/m^3] density (steel default)."""

    G: float = 79.3e9
    E: float = 210e9
    rho: float = 7850.0

    def __post_init__(self):
        STRING["shear_modulus"].check(self.G, "shear_modulus")
        STRING["young_modulus"].check(self.E, "youngs_modulus")
        STRING["density"].check(self.rho, "density")


STEEL = Material()


@dataclass(frozen=True)
class Section:
    """A uniform piece of string: length [m], od/id outer/inner diameter [m], material,
    damping k_t [1/s] (distributed viscous, acting on the angular velocity), axial_damping
    k_a [1/s] (acting on the axial velocity)."""

    length: float
    od: float
    id: float
    material: Material = STEEL
    damping: float = 0.0
    name: str = ""
    axial_damping: float = 0.0

    def __post_init__(self):
        for f in ("length", "od", "damping", "axial_damping"):
            STRING[f].check(getattr(self, f), f)
        check_range("id", self.id, 0.0, self.od, hi_open=True, unit="m (< od)")

    # torsion
    @property
    def J(self) -> float:
        return polar_moment(self.od, self.id)

    @property
    def c(self) -> float:
        """Torsional wave speed sqrt(G/rho) [m/s]."""
        return math.sqrt(self.material.G / self.material.rho)

    @property
    def Z(self) -> float:
        """Torsional impedance J sqrt(G rho) [N m s/rad]."""
        return self.J * math.sqrt(self.material.G * self.material.rho)

    @property
    def inertia(self) -> float:
        """Rotary inertia rho J L [kg m^2]."""
        return self.material.rho * self.J * self.length

    @property
    def stiffness(self) -> float:
        """Torsional stiffness G J / L [N m/rad] (inf for a zero length)."""
        return self.material.G * self.J / self.length if self.length > 0 else math.inf

    @property
    def travel_time(self) -> float:
        """L/c [s]."""
        return self.length / self.c

    # axial
    @property
    def area(self) -> float:
        return cross_section(self.od, self.id)

    @property
    def c_axial(self) -> float:
        return math.sqrt(self.material.E / self.material.rho)

    @property
    def Z_axial(self) -> float:
        """Axial impedance A sqrt(E rho) [N s/m]."""
        return self.area * math.sqrt(self.material.E * self.material.rho)

    @property
    def mass(self) -> float:
        """rho A L [kg] (the axial counterpart of :attr:`inertia`)."""
        return self.material.rho * self.area * self.length

    @property
    def axial_stiffness(self) -> float:
        """E A / L [N/m] (inf for a zero length)."""
        return self.material.E * self.area / self.length if self.length > 0 else math.inf

    def buoyed_weight(self, mud_density: float = 0.0) -> float:
        """Weight in mud rho_mud [kg/m^3], (rho - rho_mud) A L g [N] (mud inside and out)."""
        return (self.material.rho - mud_density) * self.area * self.length * GRAVITY

    def wave(self, kind: str = "torsional") -> WaveLine:
        """The section as a line of the wave family ``kind`` (:data:`FAMILIES`)."""
        if kind == "torsional":
            return WaveLine(self.length, self.c, self.Z, self.damping)
        if kind == "axial":
            return WaveLine(self.length, self.c_axial, self.Z_axial, self.axial_damping)
        raise ParameterError("kind", kind, "'torsional' or 'axial'")


@dataclass(frozen=True)
class WaveLine:
    """A section seen by the wave kernel: length [m], speed [m/s], impedance, damping [1/s]."""

    length: float
    c: float
    Z: float
    damping: float = 0.0

    @property
    def travel_time(self) -> float:
        return self.length / self.c

    @property
    def inertia(self) -> float:
        """Inertia per line of the family: Z L / c = rho J L [kg m^2] or rho A L [kg]."""
        return self.Z * self.length / self.c


@dataclass(frozen=True)
class DrillString:
    """Sections listed from the surface down, and an end inertia J_B [kg m^2] at the bottom;
    mud_density [kg/m^3] (buoyancy: only the mean hook load depends on it)."""

    sections: tuple[Section, ...]
    end_inertia: float = 0.0
    name: str = ""
    mud_density: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "sections", tuple(self.sections))
        if not all(isinstance(s, Section) for s in self.sections):
            raise ParameterError("sections", self.sections, "a sequence of Section")
        STRING["end_inertia"].check(self.end_inertia, "end_inertia")
        STRING["mud_density"].check(self.mud_density, "mud_density")

    @property
    def length(self) -> float:
        return sum(s.length for s in self.sections)

    @property
    def travel_time(self) -> float:
        return sum(s.travel_time for s in self.sections)

    @property
    def inertia(self) -> float:
        return sum(s.inertia for s in self.sections)

    @property
    def compliance(self) -> float:
        """Series torsional compliance sum L/(G J) [rad/(N m)]."""
        return sum(s.length / (s.material.G * s.J) for s in self.sections)

    @property
    def mass(self) -> float:
        return sum(s.mass for s in self.sections)

    def travel_time_of(self, kind: str = "torsional") -> float:
        """Top-to-bottom travel time of the family ``kind``, sum L/c [s]."""
        return sum(ln.travel_time for ln in self.lines(kind))

    def buoyed_weight(self, mud_density: float | None = None) -> float:
        """Weight of the whole string in mud (default the string's mud_density) [N]."""
        rho_m = self.mud_density if mud_density is None else mud_density
        return sum(s.buoyed_weight(rho_m) for s in self.sections)

    def lines(self, kind: str = "torsional") -> tuple[WaveLine, ...]:
        """The sections as wave lines of the family ``kind`` ("torsional": c, Z, damping;
        "axial": c_axial, Z_axial, axial_damping); zero lengths dropped."""
        if kind not in FAMILIES:
            raise ParameterError("kind", kind, "'torsional' or 'axial'")
        return tuple(s.wave(kind) for s in self.sections if s.length > 0)

    def with_(self, **kw) -> DrillString:
        return replace(self, **kw)


def uniform_string(length: float, od: float = 0.127, id_: float = 0.1086,
                   material: Material = STEEL, damping: float = 0.0,
                   end_inertia: float = 0.0, axial_damping: float = 0.0) -> DrillString:
    return DrillString((Section(length, od, id_, material, damping, "pipe", axial_damping),),
                       end_inertia)


def hook_load(string: DrillString, force_top: float) -> float:
    """Hook load [N] (tension at the top) of a string whose gravity-free compressive force at
    the top is ``force_top`` [N] (F~(0); = the weight on bit in static equilibrium): the
    buoyed weight (in the string's mud) minus F~(0). The static profile only gives this mean
    value; the waves are deviations from it."""
    return string.buoyed_weight() - force_top


# -- closed forms ---------------------------------------------------------------------------
def _roots(g, w_max: float, dw: float, count: int) -> list[float]:
    """First ``count`` positive roots of g (sign changes on a grid of step dw, bisected)."""
    out: list[float] = []
    w0, g0 = dw * 1e-3, g(dw * 1e-3)
    w = w0
    while len(out) < count and w < w_max:
        w1 = w + dw
        g1 = g(w1)
        if g0 == 0.0:
            out.append(w)
        elif g0 * g1 < 0.0:
            lo, hi, glo = w, w1, g0
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                gm = g(mid)
                if gm == 0.0 or hi - lo < 1e-15 * hi:
                    lo = hi = mid
                    break
                if glo * gm < 0.0:
                    hi = mid
                else:
                    lo, glo = mid, gm
            out.append(0.5 * (lo + hi))
        w, g0 = w1, g1
    return out


def uniform_frequencies(c: float, length: float, inertia: float, end_inertia: float = 0.0,
                        count: int = 5, top: str = "clamped") -> np.ndarray:
    """Natural frequencies [Hz] of a uniform string: omega_k = c beta_k / L.

    top "clamped": beta tan beta = rho J L / J_B (J_B = 0: beta = (2k-1) pi/2);
    top "free": tan beta = -beta J_B/(rho J L) (J_B = 0: beta = k pi), the rigid-body
    mode at 0 Hz left out. ``inertia`` is the string's rho J L [kg m^2].
    """
    if top not in TOPS:
        raise ParameterError("top", top, "one of " + ", ".join(TOPS))
    f0 = c / (2 * math.pi * length)
    k = np.arange(1, count + 1)
    if end_inertia <= 0.0:
        beta = (k - 0.5) * math.pi if top == "clamped" else k * math.pi
        return beta * f0
    r = inertia / end_inertia
    betas = []
    for j in range(1, count + 1):
        # clamped: root of beta sin - r cos in ((j-1) pi, (j-1/2) pi);
        # free: root of sin + beta cos / r in ((j-1/2) pi, j pi)
        if top == "clamped":
            lo, hi = (j - 1) * math.pi, (j - 0.5) * math.pi
            g = lambda b: b * math.sin(b) - r * math.cos(b)  # noqa: E731
        else:
            lo, hi = (j - 0.5) * math.pi, j * math.pi
            g = lambda b: r * math.sin(b) + b * math.cos(b)  # noqa: E731
        glo = g(lo)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            gm = g(mid)
            if glo * gm <= 0.0:
                hi = mid
            else:
                lo, glo = mid, gm
        betas.append(0.5 * (lo + hi))
    return np.array(betas) * f0


def two_section_frequencies(pipe: Section, collars: Section, count: int = 5,
                            kind: str = "torsional") -> np.ndarray:
    """Clamped top, free bit: roots of tan(w L_p/c_p) tan(w L_c/c_c) = Z_p/Z_c [Hz]
    (c, Z of the wave family ``kind``)."""
    p, c = pipe.wave(kind), collars.wave(kind)
    tp, tc, zp, zc = p.travel_time, c.travel_time, p.Z, c.Z

    def g(w):  # the equation times cos cos (no poles)
        return zc * math.sin(w * tp) * math.sin(w * tc) - zp * math.cos(w * tp) * math.cos(w * tc)

    dw = math.pi / (tp + tc) / 64.0
    return np.array(_roots(g, 1e9, dw, count)) / (2 * math.pi)


def continuum_frequencies(string: DrillString, count: int = 5, top: str = "clamped",
                          end_inertia: float | None = None,
                          kind: str = "torsional", end_stiffness: float = 0.0) -> np.ndarray:
    """Exact natural frequencies [Hz] of an undamped string of uniform sections.

    Transfer matrix of a section for (angle, torque) at frequency w:
    [[cos wt, -sin wt/(Z w)], [Z w sin wt, cos wt]] (t = L/c); top clamped (angle 0) or free
    (torque 0); bottom J_B: T(L) + J_B w^2 phi(L) = 0 (J_B = 0: free bit). Rigid-body mode of a
    free string (0 Hz) left out. Axial (``kind`` "axial"): displacement and force, c_a, Z_a,
    and ``end_inertia`` a mass M_B [kg]. ``end_stiffness`` K_B: a spring from the bottom to
    the ground (the rock under the bit, N/m or N m/rad): T(L) + (J_B w^2 - K_B) phi(L) = 0.
    """
    if top not in TOPS:
        raise ParameterError("top", top, "one of " + ", ".join(TOPS))
    jb = string.end_inertia if end_inertia is None else end_inertia
    secs = list(string.lines(kind))
    if not secs:
        raise ParameterError("sections", "none", "at least one section of positive length")

    def g(w):
        x = np.array([0.0, 1.0]) if top == "clamped" else np.array([1.0, 0.0])
        for s in secs:
            th = w * s.travel_time
            cs, sn = math.cos(th), math.sin(th)
            x = np.array([cs * x[0] - sn * x[1] / (s.Z * w), s.Z * w * sn * x[0] + cs * x[1]])
        val = x[1] + (jb * w * w - end_stiffness) * x[0]
        return float(val / max(1.0, abs(x[0]) * w * max(s.Z for s in secs), abs(x[1])))

    tt = sum(s.travel_time for s in secs)
    dw = math.pi / tt / 64.0 / max(1.0, max(s.travel_time for s in secs) / min(
        s.travel_time for s in secs) / 16.0)
    return np.array(_roots(g, 1e9, dw, count)) / (2 * math.pi)


def reflection_coefficient(z1: float, z2: float) -> float:
    """Torque-wave reflection (Z2 - Z1)/(Z2 + Z1) for a wave in Z1 arriving at Z2."""
    return (z2 - z1) / (z2 + z1)


# -- top-drive boundary impedance -----------------------------------------------------------
def controller_impedance(p: TopDriveParams, s: complex | np.ndarray) -> complex | np.ndarray:
    """Zc(s) [N m s/rad] of the top drive with its controller (linear, torque limit off).

    stiff PI and SoftSpeed: Zc = Kp + Ki/s + (J - Jc) s (Jc: inertia compensation);
    ZTorque: Zc = (Kp + Ki/s + J s)/(1 + (Kp + Ki/s) k_zt HP(s)/Z), HP(s) = s/(s + 2 pi f_hp),
    from J s w = tau_m - T, tau_m = (Kp + Ki/s)(-w - k_zt HP(s) T/Z) and tau0 = T.
    """
    kp, ki, jc = p.gains()
    s = np.asarray(s, dtype=complex)
    pi = kp + ki / s
    if p.controller == "ztorque":
        hp = s / (s + 2 * math.pi * p.f_hp)
        return (pi + p.J * s) / (1.0 + pi * p.k_zt * hp / p.Z)
    return pi + (p.J - jc) * s


def top_reflection(p: TopDriveParams, freq_hz, z_pipe: float | None = None) -> np.ndarray:
    """Complex torque-wave reflection R = (Zc(i w) - Z)/(Zc(i w) + Z) at the top [-]."""
    z = p.Z if z_pipe is None else z_pipe
    w = 2 * math.pi * np.asarray(freq_hz, dtype=float)
    zc = controller_impedance(p, 1j * w)
    return (zc - z) / (zc + z)


# -- string presets (models/presets/strings/*.toml) -----------------------------------------
@dataclass(frozen=True)
class StringPreset:
    """A drilling system: the string, the bit/rock (SI fields of the DrillBit model) and the
    top drive (fields of TopDriveParams; the controller chosen at run time)."""

    name: str
    description: str
    string: DrillString
    bit: dict = field(default_factory=dict)
    topdrive: dict = field(default_factory=dict)
    rpm: float = 60.0
    lumped_length: float = 0.0  # m of BHA lumped in the bit model (its I and C)
    well: Well | None = None  # the [well] table; None: vertical, frictionless, of length
    motor: MotorParams | None = None  # the [motor] table: a mud motor above the bit

    def __post_init__(self):
        if self.well is None:
            object.__setattr__(self, "well", vertical_well(self.length))

    @property
    def length(self) -> float:
        """Well length [m]: the distributed string plus the lumped bottom part."""
        return self.string.length + self.lumped_length


def strings_dir() -> Path:
    from .coupled import presets_dir

    return presets_dir() / "strings"


def list_string_presets() -> list[tuple[str, str, float]]:
    """(name, description, length [m]) of every string preset, sorted by name."""
    d = strings_dir()
    if not d.is_dir():
        return []
    out = []
    for f in sorted(d.glob("*.toml")):
        p = load_string_preset(f.stem)
        out.append((p.name, p.description, p.length))
    return out


_SECTION_KEYS = {"name", "length", "od", "id", "shear_modulus", "youngs_modulus", "density",
                 "damping", "axial_damping"}


def string_from_dict(data: dict, name: str = "") -> DrillString:
    """A DrillString from the ``[string]`` table and ``[[section]]`` array of a preset."""
    st = dict(data.get("string", {}))
    keys = ("damping", "axial_damping", "end_inertia", "lumped_length", "mud_density")
    unknown = set(st) - set(keys)
    if unknown:
        raise ParameterError(f"string preset {name} [string]", sorted(unknown),
                             "keys among " + ", ".join(keys))
    damping = check_finite("damping", st.get("damping", 0.0))
    axial_damping = check_finite("axial_damping", st.get("axial_damping", damping))
    secs = []
    raw = data.get("section", [])
    if not raw:
        raise ParameterError(f"string preset {name}", "no [[section]]", "at least one section")
    for i, s in enumerate(raw):
        bad = set(s) - _SECTION_KEYS
        if bad:
            raise ParameterError(f"section {i + 1}", sorted(bad),
                                 "keys among " + ", ".join(sorted(_SECTION_KEYS)))
        for req in ("length", "od", "id"):
            if req not in s:
                raise ParameterError(f"section {i + 1} {req}", "missing", "a value in m")
        mat = Material(s.get("shear_modulus", STEEL.G), s.get("youngs_modulus", STEEL.E),
                       s.get("density", STEEL.rho))
        secs.append(Section(s["length"], s["od"], s["id"], mat, s.get("damping", damping),
                            str(s.get("name", f"section {i + 1}")),
                            s.get("axial_damping", axial_damping)))
    return DrillString(tuple(secs), check_finite("end_inertia", st.get("end_inertia", 0.0)),
                       name, check_finite("mud_density", st.get("mud_density", 0.0)))


def string_preset_path(name: str) -> Path:
    """The file of string preset ``name``: a listed name (``strings_dir()/NAME.toml``) or,
    explicitly, a path ending in ``.toml``; anything else raises ParameterError naming the
    list."""
    s = str(name)
    d = strings_dir()
    names = ", ".join(sorted(f.stem for f in d.glob("*.toml"))) if d.is_dir() else ""
    allowed = f"one of: {names or '(none found)'} (folder {d}), or a path to a .toml file"
    if s.endswith(".toml"):
        if not Path(s).is_file():
            raise FileFormatError(s, f"no such file; a string preset is {allowed}",
                                  "a string preset .toml file")
        return Path(s)
    path = d / f"{s}.toml"
    if not s or "/" in s or "\\" in s or s.startswith(".") or not path.is_file():
        raise ParameterError("preset", name, allowed)
    return path


def load_string_preset(name: str) -> StringPreset:
    """Read and validate the string preset ``name``: ``models/presets/strings/<name>.toml`` or
    a path to a .toml file (:func:`string_preset_path`; bad values: ParameterError)."""
    path = string_preset_path(name)
    with reading(path, "a string preset .toml file"):
        with open(path, "rb") as f:
            data = tomllib.load(f)
    meta = data.get("preset", {})
    if meta.get("kind") != "string":
        raise ParameterError(f"preset {name} kind", meta.get("kind"), "'string'")
    string = string_from_dict(data, name)
    bit = dict(data.get("bit", {}))
    td = dict(data.get("topdrive", {}))
    rpm = check_range("rpm", td.pop("rpm", 60.0), 1.0, 400.0, unit="rpm")
    fields_td = set(TopDriveParams.__dataclass_fields__) - {"controller", "omega_sp"}
    bad = set(td) - fields_td
    if bad:
        raise ParameterError(f"preset {name} [topdrive]", sorted(bad),
                             "keys among rpm, " + ", ".join(sorted(fields_td)))
    TopDriveParams(omega_sp=rpm * math.pi / 30.0, **td)  # validates the values
    if bit:
        from .coupled import SIParams

        bit.setdefault("Omega0", rpm * math.pi / 30.0)
        try:
            SIParams(**bit)
        except TypeError as exc:
            raise ParameterError(f"preset {name} [bit]", sorted(bit),
                                 f"the SIParams fields ({exc})") from None
    lumped = check_range("lumped_length", data.get("string", {}).get("lumped_length", 0.0),
                         0.0, 1e3, unit="m")
    length = string.length + lumped
    well = None
    if "well" in data:
        well = well_from_dict(data["well"], path.parent, name)
        if well.length < length:
            raise ParameterError(f"string preset {name} [well] survey (md of its last station)",
                                 well.length, f">= {length:g} m, the string's length "
                                 "(sections + lumped_length)")
    motor = None
    if "motor" in data:
        motor = MotorParams.from_dict(dict(data["motor"]), f"string preset {name} [motor]")
    return StringPreset(name, str(meta.get("description", "")), string, bit, td, rpm, lumped,
                        well, motor)


def as_preset(preset: str | StringPreset) -> StringPreset:
    """A string preset as an object: loaded (once, here) when given by name, passed through
    when it is one already. The entry points (the in-process system, the three-FMU system,
    the controller study, the CLI) take either and pass the object on."""
    if isinstance(preset, StringPreset):
        return preset
    if isinstance(preset, str):
        return load_string_preset(preset)
    raise ParameterError("preset", type(preset).__name__, "a string preset name or a "
                         "StringPreset")


__all__ = ["Material", "STEEL", "Section", "WaveLine", "DrillString", "uniform_string",
           "polar_moment", "cross_section", "uniform_frequencies", "two_section_frequencies",
           "continuum_frequencies", "reflection_coefficient", "controller_impedance",
           "FAMILIES", "GRAVITY", "hook_load",
           "top_reflection", "StringPreset", "strings_dir", "list_string_presets",
           "load_string_preset", "string_preset_path", "string_from_dict", "TOPS", "as_preset"]
