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
from enum import IntEnum
from pathlib import Path

import numpy as np

from ..errors import FileFormatError, ParameterError, reading
from ..jit import njit
from ..ranges import DIM, SI
from .friction import arctan_g, arctan_slope


# -- modes of the coupled kernel (shared by the field, the kernel and the Jacobians) --------
class CoupledMode(IntEnum):
    """Modes of the coupled model (8)-(11) (the coupled kernel's ``mode`` codes).

    Distinct from :class:`fmu_drill.physics.axial.AxialMode`: coupled STICK (4) is the stuck
    bit, axial STICK_BAND (3) the switch model's band (BSTICK here).
    """

    VPLUS = 0  # on bottom, slipping, u' + v0 > 0 (bit moving down: frictional contact, g = 0)
    VMINUS = 1  # on bottom, slipping, u' + v0 < 0 (moving up: no contact, g = lambda)
    SLIDE = 2  # on bottom, Filippov sliding on u' + v0 = 0 (g = g_eq in [0, lambda])
    AIR = 3  # off bottom (d <= 0): no cutting, no contact (bit bouncing)
    STICK = 4  # bit stuck: Phi' = 0 and U' = 0 (RGD assumption)
    SMOOTH = 5  # on bottom, arctan-smoothed friction (30)
    BSTICK = 6  # switch model: stick band, u' + v0 relaxes to 0 with time constant tau_s
    BUP = 7  # switch model: in the band, slipping with g = 0
    BDOWN = 8  # switch model: in the band, slipping with g = lambda
    AIRSTICK = 9  # off bottom with the rotation stopped (Phi' = 0): the bit falls freely


MODE_NAMES = ("V+", "V-", "sliding", "off-bottom", "stick", "smooth", "stick-band",
              "band-slip+", "band-slip-", "stuck off bottom")
# plain-int copies of CoupledMode for the numba kernels (numba folds int globals to constants)
VPLUS = int(CoupledMode.VPLUS)
VMINUS = int(CoupledMode.VMINUS)
SLIDE = int(CoupledMode.SLIDE)
AIR = int(CoupledMode.AIR)
STICK = int(CoupledMode.STICK)
SMOOTH = int(CoupledMode.SMOOTH)
BSTICK = int(CoupledMode.BSTICK)
BUP = int(CoupledMode.BUP)
BDOWN = int(CoupledMode.BDOWN)
AIRSTICK = int(CoupledMode.AIRSTICK)
STUCK_MODES = (STICK, AIRSTICK)
OFF_BOTTOM_MODES = (AIR, AIRSTICK)
ON_BOTTOM_SLIP = (VPLUS, VMINUS, SLIDE, SMOOTH, BSTICK, BUP, BDOWN)

# -- parameter vector of the kernel --------------------------------------------------------
(P_PSI, P_LAM, P_BETA, P_OM0, P_V0, P_N, P_TAUN0, P_DELTA0, P_H, P_BOUND, P_EPS, P_ETA,
 P_TAUS, P_FROZEN, P_OMTOP, P_WIN, P_HMAX) = range(17)
N_P = 17


@njit
def friction_g(mode, up, D, P):
    """Friction deficit g of (11) in mode ``mode`` (0 = full contact, lambda = none).

    On the sliding mode g is the Filippov value that keeps u'' = 0; off bottom it is lambda.
    """
    lam = P[P_LAM]
    if mode == VPLUS or mode == BUP:
        return 0.0
    if mode == VMINUS or mode == BDOWN or mode == AIR or mode == AIRSTICK:
        return lam
    if mode == SMOOTH:
        w = (up + P[P_V0]) / math.sqrt(P[P_N] * P[P_PSI])  # eps acts on w2 = u'/sqrt(n psi)
        return arctan_g(lam, P[P_EPS], w)
    # SLIDE, BSTICK, STICK: equivalent (Filippov) value, clipped to the admissible set
    geq = D - P[P_WIN]
    if geq < 0.0:
        return 0.0
    if geq > lam:
        return lam
    return geq


@njit
def accelerations(mode, up, phi, phit, D, P):
    """(u'', phi'') of (8)-(9) in mode ``mode``; D is the perturbed depth of cut.

    Off bottom (AIR) the depth of cut is clamped at zero, D = -delta0, and g = lambda: no
    cutting and no contact force. STICK holds both velocities (returns zeros).
    """
    if mode == STICK:
        return 0.0, 0.0
    n = P[P_N]
    if mode == AIR or mode == AIRSTICK:
        D = -P[P_DELTA0]
    g = friction_g(mode, up, D, P)
    if mode == SLIDE:
        upp = 0.0
    elif mode == BSTICK:
        upp = -(up + P[P_V0]) / P[P_TAUS]
    else:
        upp = P[P_PSI] * n * (-D + g + P[P_WIN])
    if mode == AIRSTICK:
        return upp, 0.0
    phipp = -n * D + n * P[P_BETA] * g - (phi - phit)
    return upp, phipp


@njit
def bit_forces(mode, up, D, phi, phit, P):
    """(W, T) on the bit over the scales (n a zeta eps L*, C): MODEL.md section 1 scaled.

    On bottom W = delta + lambda - g and T = n (delta + beta (lambda - g)), delta = D + delta0
    the depth of cut over L* and g of (11) (:func:`friction_g`, the Filippov value on the
    sliding and stuck modes); off bottom (AIR, AIRSTICK) both are zero; while stuck (STICK)
    the bit is held: W is the applied weight delta0 + lambda + w_in and T the string torque
    n (delta0 + beta lambda) + phi_top - phi.
    """
    if mode == STICK:
        return (P[P_DELTA0] + P[P_LAM] + P[P_WIN],
                P[P_N] * (P[P_DELTA0] + P[P_BETA] * P[P_LAM]) + phit - phi)
    if mode == AIR or mode == AIRSTICK:
        return 0.0, 0.0
    g = friction_g(mode, up, D, P)
    delta = D + P[P_DELTA0]
    return delta + P[P_LAM] - g, P[P_N] * (delta + P[P_BETA] * (P[P_LAM] - g))


@njit
def bit_forces_array(mode, up, D, phi, phit, w_in, P):
    """:func:`bit_forces` at every sample (w_in per sample; P is not modified)."""
    Q = P.copy()
    W = np.empty(mode.size)
    T = np.empty(mode.size)
    for i in range(mode.size):
        Q[P_WIN] = w_in[i]
        W[i], T[i] = bit_forces(mode[i], up[i], D[i], phi[i], phit[i], Q)
    return W, T


def stuck_flags(mode) -> tuple[np.ndarray, np.ndarray]:
    """(stuck, off_bottom) as 0/1 floats from an array of :class:`CoupledMode` codes."""
    mode = np.asarray(mode)
    return (np.isin(mode, STUCK_MODES).astype(float),
            np.isin(mode, OFF_BOTTOM_MODES).astype(float))


@njit
def net_torque(mode, D, phi, phit, P):
    """Net torque on the resting bit, over C: string torque minus bit torque (stick rule).

    The bit at rest (Phi' = U' = 0) carries the cutting torque of its current depth of cut and
    the frictional torque of the contact force that holds it axially (the Filippov value of
    g); stuck off bottom (AIRSTICK) it carries none. This equals phi'' of (9) at Phi' = U' = 0,
    so the bit slips exactly when its slip dynamics would accelerate it forward.
    """
    if mode == AIRSTICK:
        return accelerations(AIR, -P[P_V0], phi, phit, D, P)[1]
    return accelerations(SLIDE, -P[P_V0], phi, phit, D, P)[1]


@njit
def depth_offset(u, tau_n, rho_d, P):
    """D = delta - delta0 = v0 (tau_n - tau_n0) + u - rho~, rho~ the delayed surface."""
    return P[P_V0] * (tau_n - P[P_TAUN0]) + u - rho_d


@njit
def sigma_decision(D, P):
    """Axial mode on u' + v0 = 0 (on bottom, Filippov): VPLUS, VMINUS or SLIDE.

    With F = D - w_in: VPLUS pushes u'' = psi n (-F), VMINUS u'' = psi n (lambda - F). F < 0:
    both fields leave upward (continue in V+); F > lambda: downward (V-); else sliding.
    (Frozen delay: F = -w1, the zones T+, T-, U of MODEL.md section 3.)
    """
    F = D - P[P_WIN]
    if F < 0.0:
        return VPLUS
    if F > P[P_LAM]:
        return VMINUS
    return SLIDE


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


def param_vector(p: DimParams, h: float, bound: float, eps: float = 1e3, eta: float = 1e-4,
                 tau_s: float = 1e-3, frozen: bool = False) -> np.ndarray:
    """The kernel's parameter vector (inputs set to the steady values)."""
    P = np.zeros(N_P)
    P[P_PSI], P[P_LAM], P[P_BETA], P[P_OM0], P[P_V0] = p.psi, p.lambda_, p.beta, p.omega0, p.v0
    P[P_N], P[P_TAUN0], P[P_DELTA0] = p.n, p.tau_n0, p.delta0
    P[P_H], P[P_BOUND], P[P_EPS], P[P_ETA], P[P_TAUS] = h, bound, eps, eta, tau_s
    P[P_FROZEN] = 1.0 if frozen else 0.0
    P[P_OMTOP], P[P_WIN], P[P_HMAX] = p.omega0, 0.0, h
    return P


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


def load_preset(name: str) -> SIParams | DimParams:
    """Parameters of preset ``name`` (``kind = "si"`` or ``"dimensionless"``)."""
    data = preset_info(name)
    kind = data.get("preset", {}).get("kind", "dimensionless")
    params = dict(data.get("params", {}))
    cls = SIParams if kind == "si" else DimParams
    if kind not in ("si", "dimensionless"):
        raise ParameterError("kind", kind, "'si' or 'dimensionless' (preset " + name + ")")
    if "lambda" in params:
        params["lambda_"] = params.pop("lambda")
    names = {f.name for f in fields(cls)}
    unknown = set(params) - names
    missing = names - set(params)
    if unknown or missing:
        raise ParameterError(f"preset {name}", sorted(unknown) or sorted(missing),
                             f"exactly the fields {sorted(names)}")
    return cls(**params)


def as_dimensionless(p: SIParams | DimParams) -> DimParams:
    return p.to_dimensionless() if isinstance(p, SIParams) else p


# -- Jacobians along the path ---------------------------------------------------------------
def jacobians(mode: int, up: float, D: float, omega_d: float, vel_d: float, P: np.ndarray):
    """(A, B, Bu) of the field at one point, state z = (u, u', phi, phi', phi_top).

    A = d f/d z(t), B = d f/d z(t - tau_n), Bu = d f/d (omega_top, w_in). The delay is
    eliminated through (10): d tau_n/d phi = -1/omega~, d tau_n/d phi~ = 1/omega~, with
    omega~ = omega0 + phi'(t - tau_n) the bit speed one blade earlier, and D depends on tau_n
    through d D/d tau_n = v0 + rho'(t - tau_n) = ``vel_d`` (the surface slope; the delayed
    u slot of B is the surface rho~, which equals u~ unless the previous pass was off bottom).
    Frozen delay: tau_n is fixed and these terms vanish. Off bottom D is clamped (no D terms).
    """
    A = np.zeros((5, 5))
    B = np.zeros((5, 5))
    Bu = np.zeros((5, 2))
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    Bu[4, 0] = 1.0
    n, psi, beta = P[P_N], P[P_PSI], P[P_BETA]
    dD = np.zeros(5)
    dDd = np.zeros(5)
    if mode != AIR and mode != AIRSTICK:
        dD[0] = 1.0
        dDd[0] = -1.0
        if P[P_FROZEN] == 0.0 and omega_d > 1e-12 * P[P_OM0]:
            dD[2] = -vel_d / omega_d
            dDd[2] = vel_d / omega_d
    dg = np.zeros(5)
    dgd = np.zeros(5)
    dg_w = 0.0
    if mode == SMOOTH:
        s = math.sqrt(n * psi)
        dg[1] = arctan_slope(P[P_LAM], P[P_EPS], (up + P[P_V0]) / s) / s
    elif mode in (SLIDE, BSTICK, STICK) and 0.0 < D - P[P_WIN] < P[P_LAM]:
        dg, dgd, dg_w = dD.copy(), dDd.copy(), -1.0
    if mode == STICK:
        return A * 0.0, B, Bu * 0.0
    if mode == AIRSTICK:
        A[2, 3] = 0.0
        Bu[1, 1] = psi * n
        return A, B, Bu
    if mode == SLIDE:
        pass  # u'' = 0
    elif mode == BSTICK:
        A[1, 1] = -1.0 / P[P_TAUS]
    else:
        A[1] = psi * n * (-dD + dg)
        B[1] = psi * n * (-dDd + dgd)
        Bu[1, 1] = psi * n
    A[3] = -n * dD + n * beta * dg
    A[3, 2] -= 1.0
    A[3, 4] += 1.0
    B[3] = -n * dDd + n * beta * dgd
    Bu[3, 1] = n * beta * dg_w
    return A, B, Bu
