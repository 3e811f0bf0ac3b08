"""The coupled axial-torsional model (8)-(11) of MODEL.md sections 1-2: parameters, scales,
the vector field (defined once, here), steady drilling and its characteristic equation.

SI model (section 1)::

    I Phi'' + C (Phi - Phi_top) = -T          M U'' = W0 - W
    d = U(t) - R(Phi(t) - 2 pi/n)             R: rock surface against the bit angle
    Phi(t) - Phi(t - t_n) = 2 pi / n          state-dependent delay t_n           (7)/(10)
    Wc = n a zeta eps d, Tc = n a^2 eps d / 2, Wf = n a l sigma c, Tf = mu gamma a Wf / 2

with contact c = 1 while U' > 0, 0 while U' < 0, set-valued at U' = 0 (Filippov).

Scaling (derivation in docs/coupled-model.md, checked against MODEL.md section 2)::

    t* = sqrt(I/C), tau = t/t*;  L* = 2 C/(a^2 eps);  U = V0 t + L* u;  Phi = Omega0 t - T0/C + phi
    psi = a zeta eps I/(M C), lambda = a^2 l sigma/(2 zeta C), beta = mu gamma zeta,
    omega0 = Omega0 t*, v0 = V0 t*/L*, tau_n0 = 2 pi/(n omega0), delta0 = v0 tau_n0 = d0/L*

gives, with D = v0 (tau_n - tau_n0) + u - u~ the perturbed depth of cut (over L*),

    u''   = psi n (-D + g)                                                      (8)
    phi'' = -n D + n beta g - (phi - phi_top)                                   (9)
    0     = omega0 (tau_n - tau_n0) + phi - phi~                                (10)
    g     = (lambda/2) (1 - sign(u' + v0))                                      (11)

``phi_top`` is the perturbed top angle (phi_top' = omega_top - omega0; zero in the paper), and
an extra weight on bit W - W0 enters (8) as ``w_in = (W - W0)/(n a zeta eps L*)``.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ParameterError, reading
from ..ranges import DIM, SI

# -- the RGD law's modes, kernel functions and parameter layout (defined once, in
# physics.laws.rgd; re-exported here for the modules that know the coupled model by its
# parameters: DimParams and SIParams below are the RGD law's)
from .laws.base import (  # noqa: E402, F401
    P_BOUND,
    P_DELTA0,
    P_EPS,
    P_ETA,
    P_FROZEN,
    P_H,
    P_HMAX,
    P_N,
    P_OM0,
    P_OMTOP,
    P_TAUN0,
    P_TAUS,
    P_V0,
    P_WIN,
)
from .laws.rgd import (  # noqa: E402, F401
    AIR,
    AIRSTICK,
    BDOWN,
    BSTICK,
    BUP,
    MODE_NAMES,
    N_P,
    OFF_BOTTOM_MODES,
    ON_BOTTOM_SLIP,
    P_BETA,
    P_LAM,
    P_PSI,
    SLIDE,
    SMOOTH,
    STICK,
    STUCK_MODES,
    VMINUS,
    VPLUS,
    accelerations,
    bit_forces,
    bit_forces_array,
    friction_g,
    net_torque,
    param_vector,
    sigma_decision,
    stuck_flags,
)
from .laws.rgd import Mode as CoupledMode  # noqa: E402, F401
from .laws.rgd_linear import jacobians, saltation  # noqa: E402, F401

# -- parameters -----------------------------------------------------------------------------
# ranges: the one table, fmu_drill.ranges (DIM, SI)


@dataclass(frozen=True)
class DimParams:
    """Dimensionless parameters of (8)-(11) (MODEL.md section 2).

    n: number of blades; psi: axial/torsional stiffness ratio (axial time scale is about
    sqrt(n psi) faster); lambda_: bluntness number; beta: bit-rock interaction number mu gamma
    zeta; omega0: steady angular velocity Omega0 t*; v0: steady axial velocity V0 t*/L*.
    """

    n: int
    psi: float
    lambda_: float
    beta: float
    omega0: float
    v0: float

    def __post_init__(self):
        for name, r in DIM.items():
            object.__setattr__(self, name, r.check(getattr(self, name)))

    @property
    def tau_n0(self) -> float:
        """Steady dimensionless delay 2 pi/(n omega0)."""
        return 2.0 * math.pi / (self.n * self.omega0)

    @property
    def delta0(self) -> float:
        """Steady depth of cut per blade over L*: v0 tau_n0."""
        return self.v0 * self.tau_n0

    def to_dict(self) -> dict:
        return asdict(self)

    def to_si(self, base: SIParams) -> SIParams:
        """An SI set with these dimensionless numbers (the inverse map is not unique).

        Keeps a, eps, zeta, sigma, gamma, I, C of ``base`` and solves for
        Omega0 = omega0/t*, M = a zeta eps I/(psi C), l = 2 zeta C lambda/(a^2 sigma),
        mu = beta/(gamma zeta), W0 = n a zeta eps L* (v0 tau_n0 + lambda).
        """
        b = base
        t_star = math.sqrt(b.I / b.C)
        L = 2.0 * b.C / (b.a * b.a * b.eps)
        return SIParams(a=b.a, n=self.n, eps=b.eps, zeta=b.zeta, sigma=b.sigma,
                        l=2.0 * b.zeta * b.C * self.lambda_ / (b.a * b.a * b.sigma),
                        mu=self.beta / (b.gamma * b.zeta), gamma=b.gamma, I=b.I,
                        M=b.a * b.zeta * b.eps * b.I / (self.psi * b.C), C=b.C,
                        W0=self.n * b.a * b.zeta * b.eps * L * (self.delta0 + self.lambda_),
                        Omega0=self.omega0 / t_star)


@dataclass(frozen=True)
class SIParams:
    """SI parameters of the drilling system (MODEL.md section 1).

    a [m] bit radius; n [-] blades; eps [Pa] intrinsic specific energy; zeta [-] cutting
    force orientation; sigma [Pa] contact strength; l [m] wear-flat length; mu, gamma [-]
    friction coefficient and bit geometry number; I [kg m^2] BHA inertia; M [kg] BHA mass;
    C [N m/rad] torsional stiffness of the string; W0 [N] weight on bit; Omega0 [rad/s] top
    speed. W0 must exceed the full contact force n a l sigma (else no penetration).
    """

    a: float
    n: int
    eps: float
    zeta: float
    sigma: float
    l: float
    mu: float
    gamma: float
    I: float
    M: float
    C: float
    W0: float
    Omega0: float

    def __post_init__(self):
        for name, r in SI.items():
            object.__setattr__(self, name, r.check(getattr(self, name)))
        wf = self.n * self.a * self.l * self.sigma
        if self.W0 <= wf:
            raise ParameterError("W0", self.W0, f"> the full contact force n a l sigma = "
                                 f"{wf:.6g} N (else the bit cannot penetrate)")

    # scales and steady drilling
    @property
    def t_star(self) -> float:
        """Time scale sqrt(I/C) [s]."""
        return math.sqrt(self.I / self.C)

    @property
    def L_star(self) -> float:
        """Length scale 2 C/(a^2 eps) [m]."""
        return 2.0 * self.C / (self.a * self.a * self.eps)

    @property
    def t_n0(self) -> float:
        """Steady delay 2 pi/(n Omega0) [s]."""
        return 2.0 * math.pi / (self.n * self.Omega0)

    @property
    def d0(self) -> float:
        """Steady depth of cut per blade (W0 - n a l sigma)/(n a zeta eps) [m]."""
        return (self.W0 - self.n * self.a * self.l * self.sigma) / (
            self.n * self.a * self.zeta * self.eps)

    @property
    def V0(self) -> float:
        """Steady rate of penetration d0/t_n0 [m/s]."""
        return self.d0 / self.t_n0

    @property
    def T0(self) -> float:
        """Steady torque on bit n a^2 eps d0/2 + mu gamma a n a l sigma/2 [N m]."""
        return (self.n * self.a * self.a * self.eps * self.d0 / 2.0
                + self.mu * self.gamma * self.a * self.n * self.a * self.l * self.sigma / 2.0)

    @property
    def W_scale(self) -> float:
        """Force per unit of D in (8): n a zeta eps L* [N] (w_in = (W - W0)/W_scale)."""
        return self.n * self.a * self.zeta * self.eps * self.L_star

    def omega_range(self) -> tuple[float, float]:
        """The speeds Omega0 [rad/s] this set accepts with its other values held: omega0 =
        Omega0 t* and v0 = V0 t*/L* (both proportional to Omega0, V0 = n d0 Omega0/(2 pi))
        and Omega0 itself inside their rows of the range table (the lower ends of omega0 and
        v0 are open, so the interval returned is open there; ``to_dimensionless`` refuses
        what lies outside)."""
        om = self.t_star  # omega0 and v0 per rad/s of Omega0
        v0 = self.V0 * self.t_star / (self.L_star * self.Omega0)
        lo = [SI["Omega0"].lo, DIM["omega0"].lo / om] + ([DIM["v0"].lo / v0] if v0 > 0 else [])
        hi = [SI["Omega0"].hi, DIM["omega0"].hi / om] + ([DIM["v0"].hi / v0] if v0 > 0 else [])
        return max(lo), min(hi)

    def to_dimensionless(self) -> DimParams:
        """The map of MODEL.md section 2 (derivation in docs/coupled-model.md)."""
        ts = self.t_star
        return DimParams(n=self.n, psi=self.a * self.zeta * self.eps * self.I / (self.M * self.C),
                         lambda_=self.a ** 2 * self.l * self.sigma / (2.0 * self.zeta * self.C),
                         beta=self.mu * self.gamma * self.zeta, omega0=self.Omega0 * ts,
                         v0=self.V0 * ts / self.L_star)

    def to_dict(self) -> dict:
        return asdict(self)


# -- linearization about steady drilling -----------------------------------------------------
def characteristic(s, p: DimParams):
    """Characteristic function of (8)-(10) linearized about steady drilling (slip, V+).

    With E = exp(-s tau_n0), tau_n - tau_n0 = -(phi - phi~)/omega0 and D = (1 - E)(u - (v0/
    omega0) phi), the exponential solutions satisfy

        s^4 + s^2 [1 + n (1 - E)(psi - v0/omega0)] + psi n (1 - E) = 0.

    It has the root s = 0 (u -> u + c: the depth is arbitrary). With psi n (1 - E) alone it
    is the frozen-delay axial equation s^2 + n psi (1 - E) = 0, i.e. (s/sqrt(n psi))^2 + 1 -
    exp(-(s/sqrt(n psi)) taubar) = 0 of MODEL.md section 3.
    """
    s = np.asarray(s, dtype=complex)
    e1 = 1.0 - np.exp(-s * p.tau_n0)
    return s ** 4 + s ** 2 * (1.0 + p.n * e1 * (p.psi - p.v0 / p.omega0)) + p.psi * p.n * e1


def _char_prime(s, p: DimParams):
    E = np.exp(-s * p.tau_n0)
    e1 = 1.0 - E
    de1 = p.tau_n0 * E
    k = p.psi - p.v0 / p.omega0
    return (4 * s ** 3 + 2 * s * (1.0 + p.n * e1 * k) + s ** 2 * p.n * de1 * k
            + p.psi * p.n * de1)


def characteristic_roots(p: DimParams, re_min: float = -3.0, im_max: float | None = None,
                         grid: int = 40) -> np.ndarray:
    """Roots of :func:`characteristic` with Re s >= re_min and 0 <= Im s <= im_max (Newton
    from a grid of starts, deduplicated), sorted by decreasing real part; the zero root is
    excluded. im_max defaults to 3 sqrt(n psi) (beyond the axial roots of interest).
    """
    if im_max is None:
        im_max = 3.0 * math.sqrt(p.n * p.psi) + 3.0
    starts = (np.linspace(re_min, 2.0, grid // 4)[:, None]
              + 1j * np.linspace(0.0, im_max, grid)[None, :]).ravel()
    found: list[complex] = []
    for z in starts:
        for _ in range(60):
            f = complex(characteristic(z, p))
            d = complex(_char_prime(z, p))
            if d == 0:
                break
            step = f / d
            z = z - step
            if abs(step) < 1e-13 * (1 + abs(z)):
                break
        if not np.isfinite(z) or abs(complex(characteristic(z, p))) > 1e-8 * (1 + abs(z) ** 4):
            continue
        if abs(z) < 1e-7 or z.real < re_min - 1.0 or z.imag < -1e-9 or z.imag > im_max * 1.2:
            continue
        if all(abs(z - w) > 1e-6 * (1 + abs(w)) for w in found):
            found.append(complex(z.real, abs(z.imag)))
    out = np.array(sorted(found, key=lambda w: -w.real))
    return out


def steady_state_stable(p: DimParams) -> bool:
    """True when every nonzero characteristic root has Re s < 0."""
    r = characteristic_roots(p)
    return bool(r.size == 0 or r[0].real < 0.0)


# -- presets ---------------------------------------------------------------------------------
def models_dir() -> Path:
    """``$FMU_DRILL_MODELS`` if set, else the installed package data ``fmu_drill_models``
    (the repository's ``models/`` folder: presets and FMU definitions), found through
    importlib.resources, so that a wheel installed anywhere has it."""
    env = os.environ.get("FMU_DRILL_MODELS", "").strip()
    if env:
        return Path(env)
    from importlib.resources import files

    return Path(str(files("fmu_drill_models")))


def presets_dir() -> Path:
    """``models_dir()/presets``: the preset files."""
    return models_dir() / "presets"


def _read(path: Path) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


def list_presets() -> list[tuple[str, str]]:
    """(name, one-line description) of every preset file, sorted by name."""
    d = presets_dir()
    if not d.is_dir():
        return []
    out = []
    for f in sorted(d.glob("*.toml")):
        meta = _read(f).get("preset", {})
        out.append((f.stem, str(meta.get("description", ""))))
    return out


def preset_path(name: str) -> Path:
    """The file of preset ``name``: a listed name (``presets_dir()/NAME.toml``) or, explicitly,
    a path ending in ``.toml``. Anything else raises ParameterError naming the list."""
    s = str(name)
    names = ", ".join(n for n, _ in list_presets()) or "(none found)"
    if s.endswith(".toml"):
        path = Path(s)
        if not path.is_file():
            raise FileFormatError(s, f"no such file; a preset is one of: {names} "
                                  f"(folder {presets_dir()}), or a path to a .toml file",
                                  "a preset .toml file")
        return path
    path = presets_dir() / f"{s}.toml"
    if not s or "/" in s or "\\" in s or s.startswith(".") or not path.is_file():
        raise ParameterError("preset", name, f"one of: {names} (folder {presets_dir()}), "
                             "or a path to a .toml file")
    return path


def preset_info(name: str) -> dict:
    """The whole preset file as a dict (sections ``preset``, ``params``, ``run``)."""
    path = preset_path(name)
    with reading(path, "a preset .toml file"):
        return _read(path)


def load_preset(name: str):
    """Parameters of preset ``name``: ``[preset] law`` (a bit-rock law, default ``rgd``) and
    ``kind`` (``"si"`` or ``"dimensionless"``) choose the class (for rgd :class:`SIParams` or
    :class:`DimParams`), ``[params]`` gives exactly its fields."""
    from .laws import get

    data = preset_info(name)
    meta = data.get("preset", {})
    kind = meta.get("kind", "dimensionless")
    if kind not in ("si", "dimensionless"):
        raise ParameterError("kind", kind, "'si' or 'dimensionless' (preset " + name + ")")
    law = get(meta.get("law"))
    params = dict(data.get("params", {}))
    cls = law.si_class if kind == "si" else law.dim_class
    if "lambda" in params:
        params["lambda_"] = params.pop("lambda")
    names = {f.name for f in fields(cls)}
    unknown = set(params) - names
    missing = names - set(params)
    if unknown or missing:
        raise ParameterError(f"preset {name}", sorted(unknown) or sorted(missing),
                             f"exactly the fields {sorted(names)} (law {law.name}, {kind})")
    return cls(**params)


def as_dimensionless(p):
    """The dimensionless parameters of an SI or dimensionless set (of any law)."""
    from .laws import law_of

    return p.to_dimensionless() if isinstance(p, law_of(p).si_class) else p
