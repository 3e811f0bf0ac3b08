"""The wall friction of a string model from a well: face loads and friction rows.

:mod:`.string_friction` steps the set-valued Coulomb contact at the faces of a line; this
module computes what each face carries from the well (docs/string.md, "Wall friction"):

* the face's span of measured depth: between the centres of its two cells (the first face
  from the surface, the last one to the bottom of the string and over the part lumped in the
  bit model), the discretised positions mapped to true measured depth section by section (a
  section's cells are rounded to whole cells: its represented length differs from the true
  one by at most c dt / 2, and the map stretches it back);
* its normal force P = integral of N(md) over the span [N] (N [N/m], the soft-string normal
  force per length of the well's static profile, :mod:`fmu_drill.physics` gives it), and for
  torsion the integral of N r_o (r_o the outer radius there) [N m]: the torque capacity;
* the static and kinetic capacities mu_s P, mu_d P, and the factors that turn each family's
  face speed into a slip speed [m/s] (torsion: r_o of the face; axial: 1), and the index of
  the other family's face nearest in measured depth (the combined slip).

Quadrature: the trapezoidal rule on the face boundaries, the section boundaries and points at
most ``ds`` apart (exact for an N piecewise linear between those points, e.g. a straight
inclined well; second order otherwise).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, check_finite
from ..physics.string import StringPreset
from ..physics.torque_drag import static_normal_force
from . import string_friction as SF
from .string_kernel import DrillStringModel, StringModel
from .string_stepper import BOT_TORQUE, I_FRIC


def true_depth(model: StringModel, x) -> np.ndarray:
    """Measured depth [m] of positions ``x`` [m] along the discretised string: each section's
    represented length stretched onto its true one."""
    x = np.asarray(x, dtype=float)
    rep = np.concatenate([[0.0], np.cumsum(model.represented_lengths)])
    true = np.concatenate([[0.0], np.cumsum([ln.length for ln in model.lines])])
    return np.interp(x, rep, true)


def face_spans(model: StringModel, lumped_length: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) measured depth [m] of each face's span (entry j: face j between cells
    j-1 and j; entry 0 is empty)."""
    xf = model.face_positions
    md_c = true_depth(model, 0.5 * (xf[:-1] + xf[1:]))
    n = model.n
    lo = np.zeros(n)
    hi = np.zeros(n)
    if n > 1:
        lo[1:] = md_c[:-1]
        hi[1:] = md_c[1:]
        lo[1] = 0.0
        hi[-1] = true_depth(model, xf[-1]) + lumped_length
    return lo, hi


def _radius(model: StringModel, md: np.ndarray) -> np.ndarray:
    """Outer radius [m] at measured depths (the lowest section's below the string)."""
    bounds = np.cumsum([s.length for s in model.string.sections])
    od = np.array([s.od for s in model.string.sections])
    k = np.minimum(np.searchsorted(bounds, md, side="right"), od.size - 1)
    return 0.5 * od[k]


def face_loads(model: StringModel, normal_force, lumped_length: float = 0.0,
               ds: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(P, PR) per face: the integral of the normal force N(md) [N/m] over the face's span
    [N], and of N r_o [N m] (entry 0: zero)."""
    lo, hi = face_spans(model, lumped_length)
    n = model.n
    P = np.zeros(n)
    PR = np.zeros(n)
    if n < 2:
        return P, PR
    top, bot = lo[1], hi[-1]
    sec = np.cumsum([s.length for s in model.string.sections])
    m = max(2, int(np.ceil((bot - top) / ds)) + 1)
    grid = np.unique(np.concatenate([np.linspace(top, bot, m), lo[1:], hi[1:],
                                     sec[(sec > top) & (sec < bot)]]))
    # a section change is a jump of r_o (and of N): both sides as separate points
    eps = 1e-9 * max(1.0, bot)
    inner = sec[(sec > top) & (sec < bot)]
    grid = np.unique(np.concatenate([grid, inner - eps, inner + eps]))
    N = np.asarray(normal_force(grid), dtype=float)
    if N.shape != grid.shape or not np.all(np.isfinite(N)) or np.any(N < 0.0):
        raise ParameterError("normal force", "not finite and >= 0 at every depth",
                             "a normal force per length >= 0 N/m")
    r = _radius(model, grid)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (N[1:] + N[:-1]) * np.diff(grid))])
    NR = N * r
    cumr = np.concatenate([[0.0], np.cumsum(0.5 * (NR[1:] + NR[:-1]) * np.diff(grid))])
    P[1:] = np.interp(hi[1:], grid, cum) - np.interp(lo[1:], grid, cum)
    PR[1:] = np.interp(hi[1:], grid, cumr) - np.interp(lo[1:], grid, cumr)
    return P, PR


def face_depths(model: StringModel) -> np.ndarray:
    """Measured depth [m] of each face (entry j: face j; entry 0 the surface)."""
    return true_depth(model, model.face_positions[:-1])


def set_wall_friction(strings: DrillStringModel, normal_force, mu_static: float,
                      mu_kinetic: float, stribeck: float = 0.0,
                      lumped_length: float = 0.0) -> None:
    """Switch on the wall friction of both families of ``strings`` (made with
    ``friction=True``): normal force per length ``normal_force(md)`` [N/m], static and kinetic
    coefficients, the optional Stribeck speed [m/s] (0: none), the bottom part lumped in the
    bit model [m] (its friction on the last face)."""
    mu_s = check_finite("friction_static", mu_static)
    mu_d = check_finite("friction_dynamic", mu_kinetic)
    if not 0.0 <= mu_d <= mu_s:
        raise ParameterError("friction_dynamic", mu_d, f"in [0, friction_static = {mu_s}]")
    if not check_finite("stribeck_speed", stribeck) >= 0.0:
        raise ParameterError("stribeck_speed", stribeck, ">= 0 m/s (0: no Stribeck decay)")
    tor, ax = strings.torsion, strings.axial
    md_t, md_a = face_depths(tor), face_depths(ax)
    map_t = _nearest(md_a, md_t)
    map_a = _nearest(md_t, md_a)
    end = tor.jb > 0.0 and tor.bottom_kind == BOT_TORQUE  # the lumped BHA: an end inertia
    P, PR = face_loads(tor, normal_force, 0.0 if end else lumped_length)
    r_t = _radius(tor, md_t)
    rows = SF.face_parameters(tor.Z, mu_s * PR, mu_d * PR, r_t, 1.0, map_t, stribeck)
    if end and lumped_length > 0.0:  # its wall contact: the lumped part's, on the inertia
        L = true_depth(tor, tor.face_positions[-1])
        md = np.linspace(L, L + lumped_length, 65)
        nr = np.asarray(normal_force(md), dtype=float) * _radius(tor, md)
        pr = float(np.sum(0.5 * (nr[1:] + nr[:-1]) * np.diff(md)))
        rows[SF.CP_CAPS, 0], rows[SF.CP_CAPD, 0] = mu_s * pr, mu_d * pr
    Pa, _ = face_loads(ax, normal_force, lumped_length)
    rows_a = SF.face_parameters(ax.Z, mu_s * Pa, mu_d * Pa, 1.0, _radius(ax, md_a), map_a,
                                stribeck)
    SF.close_contacts(rows, rows_a)  # the faces in contact, and those they read
    tor.set_wall_friction(rows)
    ax.set_wall_friction(rows_a)


@dataclass(frozen=True)
class WallContact:
    """The wall contact of a string in a well: the normal force per length
    ``normal_force(md)`` [N/m] (md [m] from the surface, vectorised), the static and kinetic
    friction coefficients, the Stribeck speed [m/s] (0: none) and the length lumped in the
    bit model [m] (its friction on the last face)."""

    normal_force: Callable
    friction_static: float
    friction_dynamic: float
    stribeck_speed: float = 0.0
    lumped_length: float = 0.0

    def apply(self, strings: DrillStringModel) -> None:
        """Switch it on in ``strings`` (made with ``friction=True``)."""
        set_wall_friction(strings, self.normal_force, self.friction_static,
                          self.friction_dynamic, self.stribeck_speed, self.lumped_length)


def faces_stepped(strings: DrillStringModel) -> int:
    """The faces the wall friction's pass steps in both families (each from its first face
    in contact down: :func:`.string_friction.first_contact`); 0 without friction."""
    return sum(m.n - int(m.cell_params[SF.CP_MAP, 0]) for m in (strings.torsion,
                                                                  strings.axial)
               if m.friction and m.I[I_FRIC])


def _nearest(md_other: np.ndarray, md: np.ndarray) -> np.ndarray:
    """Index of the face of the other family (faces 1 .. n-1) nearest to each depth; 0 when
    the other family has no interior face."""
    if md_other.size < 2:
        return np.zeros(md.size)
    cand = md_other[1:]
    k = np.clip(np.searchsorted(cand, md), 1, cand.size - 1) if cand.size > 1 else \
        np.zeros(md.size, dtype=int)
    if cand.size > 1:
        left = np.abs(md - cand[k - 1]) <= np.abs(cand[k] - md)
        k = np.where(left, k - 1, k)
    return (k + 1).astype(float)


def well_contact(preset: StringPreset, wob: float = 0.0) -> WallContact | None:
    """The wall contact of a preset's well (None for a frictionless one): the soft-string
    normal force of the frictionless static tension with the bit carrying ``wob`` [N]
    (:func:`fmu_drill.physics.torque_drag.static_normal_force`; docs/string.md says why the
    static profile), the well's coefficients, the preset's lumped length."""
    well = preset.well
    if well.frictionless:
        return None
    return WallContact(lambda md: static_normal_force(preset, md, wob), well.friction_static,
                       well.friction_dynamic, well.stribeck_speed or 0.0,
                       preset.lumped_length)


def along_hole_weight(preset: StringPreset) -> float:
    """The buoyed weight the string's sections hang on the hook with no friction [N]: each
    section's weight per length times the vertical depth it spans (the hook load's static
    part; the lumped bottom part is the bit model's)."""
    traj = preset.well.trajectory
    s = preset.string
    tops = np.concatenate([[0.0], np.cumsum([x.length for x in s.sections])])
    tvd = traj.at(tops).tvd
    return float(sum(x.buoyed_weight(s.mud_density) / x.length * (tvd[i + 1] - tvd[i])
                     for i, x in enumerate(s.sections)))


__all__ = ["well_contact", "along_hole_weight", "WallContact", "true_depth", "face_spans",
           "face_loads", "face_depths", "set_wall_friction", "faces_stepped"]
