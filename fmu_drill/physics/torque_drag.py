"""Soft-string torque and drag, static, 3-D (Johancsik, Friesen and Dawson 1984; MODEL.md 9).

The pipe follows the hole's axis, has no bending stiffness and touches the wall along its
length. With s the measured depth (down from the surface), t the unit tangent (north, east,
down), kappa n the curvature vector, T the tension (**positive in tension**), w_b the buoyed
weight per length and q the wall's force per length, the equilibrium of an element is
d(T t)/ds + w_b e_down + q = 0. Its normal part gives the wall's normal force per length::

    N = | T kappa n + w_b (e_down - (e_down . t) t) |                    [N/m]

and along the pipe and about its axis::

    dT/ds = -w_b (e_down . t) - f_a,        dM/ds = -f_t r_o

with the friction per length (f_a, f_t), of magnitude mu N, opposing the slip velocity of the
pipe on the wall (axial v, tangential r_o omega):

* **sign conventions**: ``trip_speed`` v [m/s] > 0 pulling out (the pipe moves up), < 0
  running in; f_a > 0 is friction pointing down the hole (+t), i.e. against a pipe moving up;
  ``rpm`` >= 0 the pipe turning in the drilling sense; M [N m] the torque the pipe transmits
  downwards (> 0 when the top drive drives it: the drilling torque); the hook load is T at the
  surface [N].
* f_a = mu N v/|s|, f_t = mu N r_o omega/|s|, |s| = sqrt(v^2 + (r_o omega)^2): pick-up
  f_a = +mu N (the tension grows upwards faster), slack-off f_a = -mu N, rotating without
  axial motion f_a = 0 and f_t = mu N, both at once split by the slip direction, so rotating
  lowers the axial drag. Static: no friction (mu N undetermined; the frictionless tension).
* Bit boundary: T = -wob (``wob`` [N] > 0 compresses the bit; 0 off bottom) and
  M = ``bit_torque`` [N m] at the bit.

w_b = (rho_steel - rho_mud) A g per section; the part of the BHA lumped in the bit model
(``lumped_length``) hangs below the lowest section with its od/id and material.

Numerics: from the bit up, classical Runge-Kutta (order 4) on cells of length <= dx whose
ends fall on every section change and survey station (where w_b or kappa n jump). The
measured order (docs/well.md) is 4 where N stays away from zero, and 2 on a planar build
where T kappa = w_b sin I at some depth (N has a kink there). The frictionless tension is
exact in closed form, T(s) = -wob + sum w_b (tvd(bottom) - tvd(s)) over the pieces below s
(:func:`tension_static`); the API the dynamics uses (:func:`static_normal_force`,
:func:`tension_static`, :func:`axial_weight`) is built on it. numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, check_finite
from .string import GRAVITY
from .well import Trajectory

MODES = ("static", "pickup", "slackoff", "rotating", "combined")
E_DOWN = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Pipe:
    """The string along the hole as pieces from the surface down: ``top``, ``bottom`` md [m],
    ``weight`` w_b [N/m] (buoyed), ``radius`` r_o [m], ``names``."""

    top: np.ndarray
    bottom: np.ndarray
    weight: np.ndarray
    radius: np.ndarray
    names: tuple[str, ...] = ()

    @property
    def length(self) -> float:
        return float(self.bottom[-1])

    def piece(self, md) -> np.ndarray:
        """Index of the piece holding each md (piece j holds [top_j, bottom_j); the last
        closed)."""
        m = np.asarray(md, dtype=float)
        return np.clip(np.searchsorted(self.top, m, side="right") - 1, 0, len(self.top) - 1)


def pipe_of(preset) -> Pipe:
    """The :class:`Pipe` of a StringPreset: its sections (zero lengths dropped) and the lumped
    bottom part (``lumped_length``, the lowest section's od/id/material), in the preset's mud."""
    rho_m = preset.string.mud_density
    secs = [s for s in preset.string.sections if s.length > 0]
    if not secs:
        raise ParameterError("sections", "none", "at least one section of positive length")
    rows = [(s.length, s, s.name) for s in secs]
    if preset.lumped_length > 0:
        rows.append((preset.lumped_length, secs[-1], "lumped in the bit model"))
    lengths = np.array([r[0] for r in rows])
    bottom = np.cumsum(lengths)
    top = bottom - lengths
    w = np.array([(s.material.rho - rho_m) * s.area * GRAVITY for _, s, _ in rows])
    r = np.array([s.od / 2.0 for _, s, _ in rows])
    return Pipe(top, bottom, w, r, tuple(n for *_, n in rows))


def _md(preset, md) -> np.ndarray:
    m = np.asarray(md, dtype=float)
    if np.any(~np.isfinite(m)) or np.any(m < 0.0) or np.any(m > preset.length):
        bad = m[~np.isfinite(m) | (m < 0.0) | (m > preset.length)].flat[0] if m.ndim else m
        raise ParameterError("md", float(bad), f"in [0, {preset.length:g}] m (the string)")
    return m


def weight_per_length(preset, md) -> np.ndarray:
    """Buoyed weight per length w_b [N/m] at measured depths md (the piece below a change)."""
    pipe = pipe_of(preset)
    return pipe.weight[pipe.piece(_md(preset, md))]


def outer_radius(preset, md) -> np.ndarray:
    """Outer radius r_o [m] of the pipe at measured depths md (tool joints ignored)."""
    pipe = pipe_of(preset)
    return pipe.radius[pipe.piece(_md(preset, md))]


def axial_weight(preset, md) -> np.ndarray:
    """The along-hole part of the buoyed weight, w_b (e_down . t) [N/m], at md [m] (positive
    pulling the pipe down the hole)."""
    m = _md(preset, md)
    return weight_per_length(preset, m) * preset.well.trajectory.at(m).tangent[..., 2]


def tension_static(preset, md, wob: float = 0.0) -> np.ndarray:
    """The frictionless static tension [N] (positive in tension) at md [m], the bit carrying
    ``wob`` [N]: -wob + sum over the pieces below md of w_b (tvd(bottom) - tvd(md)), exact."""
    wob = check_finite("wob", wob)
    m = _md(preset, md)
    pipe, traj = pipe_of(preset), preset.well.trajectory
    tvd = traj.at(m).tvd
    out = np.full(m.shape, -wob)
    tvd_bottom = traj.at(pipe.bottom).tvd
    tvd_top = traj.at(pipe.top).tvd
    for j in range(len(pipe.top)):
        inside = (m > pipe.top[j]) & (m < pipe.bottom[j])
        upper = np.where(inside, tvd, np.where(m >= pipe.bottom[j], tvd_bottom[j], tvd_top[j]))
        out += pipe.weight[j] * (tvd_bottom[j] - upper)
    return out


def static_normal_force(preset, md, wob: float = 0.0) -> np.ndarray:
    """The wall's normal force per length N [N/m] at md [m] for the frictionless static
    tension (:func:`tension_static`, the bit carrying ``wob``): |T kappa n + w_b (e_down -
    (e_down . t) t)|, w_b and kappa n of the piece and arc below md at a change."""
    m = _md(preset, md)
    p = preset.well.trajectory.at(m)
    w = weight_per_length(preset, m)[..., None]
    t = p.tangent
    g = w * (E_DOWN - t[..., 2:3] * t)
    v = tension_static(preset, m, wob)[..., None] * p.curvature_vector + g
    return np.linalg.norm(v, axis=-1)


# -- the integration ----------------------------------------------------------------------
@dataclass(frozen=True)
class Profile:
    """Profiles along the string at the cell ends, surface first: md [m], tension [N],
    torque [N m], normal_force N [N/m] (from the cell below each md; the last from the
    last cell)."""

    md: np.ndarray
    tension: np.ndarray
    torque: np.ndarray
    normal_force: np.ndarray

    @property
    def hook_load(self) -> float:
        return float(self.tension[0])

    @property
    def surface_torque(self) -> float:
        return float(self.torque[0])


def grid(trajectory: Trajectory, pipe: Pipe, dx: float = 1.0) -> np.ndarray:
    """Cell ends: every piece change and survey station in (0, L), each interval between them
    cut into equal cells of length <= dx [m]."""
    dx = check_finite("dx", dx)
    L = pipe.length
    if not 0.0 < dx <= L:
        raise ParameterError("dx", dx, f"in (0, {L:g}] m (the string's length)")
    brk = np.unique(np.concatenate([[0.0, L], pipe.bottom[:-1],
                                    trajectory.md[(trajectory.md > 0) & (trajectory.md < L)]]))
    pts = [np.linspace(a, b, max(1, math.ceil((b - a) / dx - 1e-9)) + 1)[:-1]
           for a, b in zip(brk[:-1], brk[1:], strict=True)]
    return np.concatenate(pts + [[L]])


def _coefficients(trajectory: Trajectory, pipe: Pipe, md: np.ndarray, arc, piece):
    """Per point: |kappa n|^2, kappa n . g, |g|^2 (g = w_b (e_down - (e_down . t) t)),
    w_b (e_down . t), r_o."""
    p = trajectory.at(md, arc)
    w = pipe.weight[piece][:, None]
    t = p.tangent
    g = w * (E_DOWN - t[:, 2:3] * t)
    kn = p.curvature_vector
    return (np.einsum("ij,ij->i", kn, kn), np.einsum("ij,ij->i", kn, g),
            np.einsum("ij,ij->i", g, g), w[:, 0] * t[:, 2], pipe.radius[piece])


def _split(mode: str, trip_speed: float, omega: float, r_o: np.ndarray):
    """(c_a, c_t): the axial and tangential shares of mu N (module doc)."""
    if mode == "static":
        return np.zeros_like(r_o), np.zeros_like(r_o)
    if mode == "pickup":
        return np.ones_like(r_o), np.zeros_like(r_o)
    if mode == "slackoff":
        return -np.ones_like(r_o), np.zeros_like(r_o)
    if mode == "rotating":
        return np.zeros_like(r_o), np.ones_like(r_o)
    vt = r_o * omega
    norm = np.hypot(trip_speed, vt)
    if np.any(norm == 0.0):
        raise ParameterError("trip_speed, rpm", (trip_speed, omega * 30 / math.pi),
                             "not both 0 in the combined mode (use mode 'static')")
    return trip_speed / norm, vt / norm


def soft_string(trajectory: Trajectory, pipe: Pipe, mode: str = "static", mu: float = 0.0,
                trip_speed: float = 0.0, rpm: float = 0.0, wob: float = 0.0,
                bit_torque: float = 0.0, dx: float = 1.0) -> Profile:
    """Integrate the soft-string equations (module doc) from the bit up.

    ``mode`` in :data:`MODES`: static (no friction), pickup, slackoff, rotating (pure rotation:
    no axial friction) or combined (``trip_speed`` [m/s], > 0 pulling out, and ``rpm`` [rpm],
    >= 0, split the friction). ``mu`` [-] the friction coefficient; ``wob`` [N] (T = -wob at
    the bit; negative: the bit pulled down), ``bit_torque`` [N m]; ``dx`` [m] the largest
    cell. The trajectory must reach the pipe's length.
    """
    if mode not in MODES:
        raise ParameterError("mode", mode, "one of " + ", ".join(MODES))
    mu = check_finite("mu", mu)
    if mu < 0.0:
        raise ParameterError("mu", mu, ">= 0 (the friction coefficient)")
    trip_speed, rpm = check_finite("trip_speed", trip_speed), check_finite("rpm", rpm)
    if rpm < 0.0:
        raise ParameterError("rpm", rpm, ">= 0 rpm")
    wob, bit_torque = check_finite("wob", wob), check_finite("bit_torque", bit_torque)
    if trajectory.length < pipe.length:
        raise ParameterError("survey (md of its last station)", trajectory.length,
                             f">= {pipe.length:g} m, the string's length")
    x = grid(trajectory, pipe, dx)
    lo, hi = x[:-1], x[1:]
    mid = 0.5 * (lo + hi)
    arc, piece = trajectory.segment(mid), pipe.piece(mid)
    ends = [_coefficients(trajectory, pipe, p, arc, piece) for p in (hi, mid, lo)]
    shares = _split(mode, trip_speed, rpm * math.pi / 30.0, ends[0][4])
    T, M = _march(ends, shares, (hi - lo).tolist(), mu, -wob, bit_torque)
    aa, ab, bb = ends[2][:3]
    n_top = np.sqrt(np.maximum(T[:-1] ** 2 * aa + 2 * T[:-1] * ab + bb, 0.0))
    aa, ab, bb = (c[-1] for c in ends[0][:3])
    n_bit = math.sqrt(max(T[-1] ** 2 * aa + 2 * T[-1] * ab + bb, 0.0))
    return Profile(x, T, M, np.append(n_top, n_bit))


def _march(ends, shares, lengths, mu, t_bit, m_bit):
    """RK4 from the bit (last cell) up, in the distance from the bit: per cell the
    coefficients at its lower end, middle and upper end (``ends``: hi, mid, lo md) and its
    length. Returns tension and torque at the cell ends (surface first)."""
    n = len(shares[0])
    cols = [[c.tolist() for c in e] for e in ends]  # plain floats: a scalar loop
    ca, ct = shares[0].tolist(), shares[1].tolist()
    T = [0.0] * (n + 1)
    M = [0.0] * (n + 1)
    T[n], M[n] = t_bit, m_bit
    sqrt = math.sqrt

    def rate(c, k, tt):
        aa, ab, bb, wc, r = c[0][k], c[1][k], c[2][k], c[3][k], c[4][k]
        nn = mu * sqrt(max(tt * tt * aa + 2.0 * tt * ab + bb, 0.0))
        return wc + nn * ca[k], nn * ct[k] * r

    bottom, middle, top = cols
    for k in range(n - 1, -1, -1):
        t0, h = T[k + 1], lengths[k]
        f1, g1 = rate(bottom, k, t0)
        f2, g2 = rate(middle, k, t0 + 0.5 * h * f1)
        f3, g3 = rate(middle, k, t0 + 0.5 * h * f2)
        f4, g4 = rate(top, k, t0 + h * f3)
        T[k] = t0 + h / 6.0 * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
        M[k] = M[k + 1] + h / 6.0 * (g1 + 2.0 * g2 + 2.0 * g3 + g4)
    return np.array(T), np.array(M)


# -- a preset's torque and drag -------------------------------------------------------------
@dataclass(frozen=True)
class TorqueDrag:
    """Hook loads [N] (static: no friction; pickup/slackoff: pulling out/running in with mu;
    rotating: turning off axial motion), the surface torque when rotating [N m], the break-off
    torque (rotating with friction_static) [N m], the friction coefficient used and the
    profiles of each mode (:class:`Profile`)."""

    mu: float
    wob: float
    bit_torque: float
    dx: float
    profiles: dict

    def hook_load(self, mode: str) -> float:
        return self.profiles[mode].hook_load

    @property
    def hook_load_static(self) -> float:
        return self.hook_load("static")

    @property
    def hook_load_pickup(self) -> float:
        return self.hook_load("pickup")

    @property
    def hook_load_slackoff(self) -> float:
        return self.hook_load("slackoff")

    @property
    def hook_load_rotating(self) -> float:
        return self.hook_load("rotating")

    @property
    def torque_rotating(self) -> float:
        return self.profiles["rotating"].surface_torque


def torque_drag(preset, mu: float | None = None, wob: float = 0.0, bit_torque: float = 0.0,
                dx: float = 1.0, mu_static: float | None = None) -> TorqueDrag:
    """The four modes (static, pickup, slackoff, rotating) of a StringPreset on its well.

    ``mu`` the sliding friction coefficient (default the well's friction_dynamic: the pipe
    moves); ``wob`` [N] and ``bit_torque`` [N m] at the bit (0: off bottom). ``profiles`` also
    holds "breakoff": rotating with ``mu_static`` (default the well's friction_static), the
    torque that starts the string turning.
    """
    well = preset.well
    mu = well.friction_dynamic if mu is None else check_finite("mu", mu)
    mu_s = well.friction_static if mu_static is None else check_finite("mu_static", mu_static)
    pipe = pipe_of(preset)
    prof = {m: soft_string(well.trajectory, pipe, m, mu, wob=wob, bit_torque=bit_torque, dx=dx)
            for m in ("static", "pickup", "slackoff", "rotating")}
    prof["breakoff"] = soft_string(well.trajectory, pipe, "rotating", mu_s, wob=wob,
                                   bit_torque=bit_torque, dx=dx)
    return TorqueDrag(mu, wob, bit_torque, dx, prof)


def combined(preset, trip_speed: float, rpm: float, mu: float | None = None, wob: float = 0.0,
             bit_torque: float = 0.0, dx: float = 1.0) -> Profile:
    """Tripping at ``trip_speed`` [m/s] (> 0 out) while turning at ``rpm``: the friction split
    by the slip direction (module doc)."""
    well = preset.well
    mu = well.friction_dynamic if mu is None else mu
    return soft_string(well.trajectory, pipe_of(preset), "combined", mu, trip_speed, rpm, wob,
                       bit_torque, dx)


__all__ = ["static_normal_force", "tension_static", "axial_weight", "weight_per_length",
           "outer_radius", "Pipe", "pipe_of", "Profile", "soft_string", "grid", "TorqueDrag",
           "torque_drag", "combined", "MODES"]
