"""The wall friction of a deviated well linearized about steady drilling (issue 17 item 1).

The simulated contact (:mod:`.string_friction`, docs/string.md "Wall friction") is set-valued
Coulomb at every face; while drilling every face slides (the string rotates), with the kinetic
capacity mu(|u|) P split between the families along the slip u = (v, r_o omega):
F_a = mu P v/|u|, T_f = r_o mu P r_o omega/|u|, mu(|u|) = mu_d + (mu_s - mu_d)
exp(-|u|/v_s) with a Stribeck speed v_s (else mu_d). Its constant part (the steady drag and
torque) drops out of the linearization; its derivatives at (V0, r_o Omega) per length of
string (n the static soft-string normal force per length, the one the simulator uses,
:func:`fmu_drill.physics.torque_drag.static_normal_force` with the bit carrying W0) are

    dF_a/dv = n [mu (r Omega)^2/|u|^3 + mu' V0^2/|u|^2]            (axial: a viscous drag)
    dT_f/domega = n r^2 [mu V0^2/|u|^3 + mu' (r Omega)^2/|u|^2]    (torsion: the Stribeck
                                                                   slope, negative)
    dF_a/domega = dT_f/dv / 1 = n r V0 r Omega (mu'/|u|^2 - mu/|u|^3)   (cross terms)

The diagonal terms are added to the sections' distributed damping (per unit of rho A and
rho J), on segments of at most ``segment`` m with the mean normal force of each
(:func:`wall_lines`); the lumped bottom length's contact (the simulator puts it on the last
face) is a damper at the string's bottom. **Left out:** the cross terms, which couple the two
families along the string (a 4 x 4 transfer matrix): they are of relative size V0/(r Omega)
(1e-2 at 13 m/h and 60 rpm on 5 in pipe) against the axial drag; :func:`wall_lines` returns
that ratio.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..physics.string import StringPreset


def _mu(well, u: float) -> tuple[float, float]:
    """(mu(|u|), d mu/d|u|) of the kinetic law at the slip speed u [m/s]."""
    vs = well.stribeck_speed
    md, ms = well.friction_dynamic, well.friction_static
    if not vs:
        return md, 0.0
    e = math.exp(-u / vs)
    return md + (ms - md) * e, -(ms - md) / vs * e


def _coefficients(well, r: float, v0: float, omega: float) -> tuple[float, float, float]:
    """(axial [N s/m per N], torsional [N m s/rad per N], cross ratio) per unit normal
    force at the outer radius r [m]."""
    ut = r * omega
    u = math.hypot(v0, ut)
    mu, dmu = _mu(well, u)
    ca = mu * ut * ut / u ** 3 + dmu * v0 * v0 / u ** 2
    ct = r * r * (mu * v0 * v0 / u ** 3 + dmu * ut * ut / u ** 2)
    cross = abs(r * v0 * ut * (dmu / u ** 2 - mu / u ** 3))
    return ca, ct, cross / max(abs(ca) * r, 1e-300)


def wall_lines(preset: StringPreset, string, wob: float, v0: float, omega: float,
               axial_lines, torsion_lines, segment: float = 25.0):
    """(axial lines, torsional lines, end axial damper [N s/m], end torsional damper
    [N m s/rad], info): the lines cut into segments of at most ``segment`` m with the wall's
    linearized drag added to their damping (module docstring). ``axial_lines`` and
    ``torsion_lines`` are the string's lines (their lengths may be the discretised ones; the
    normal force is read at the true measured depths in proportion)."""
    from ..physics.torque_drag import static_normal_force

    well = preset.well
    out = {"axial": [], "torsional": []}
    cross = 0.0
    sec = [s for s in string.sections if s.length > 0]
    for kind, lines in (("axial", axial_lines), ("torsional", torsion_lines)):
        top = 0.0
        for s, ln in zip(sec, lines, strict=True):
            r = 0.5 * s.od
            ca, ct, cr = _coefficients(well, r, v0, omega)
            cross = max(cross, cr)
            per = s.material.rho * (s.area if kind == "axial" else s.J)  # rho A or rho J
            m = max(1, math.ceil(s.length / segment))
            edges = np.linspace(top, top + s.length, m + 1)
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                x = np.linspace(a, b, 9)
                n = float(np.trapezoid(static_normal_force(preset, x, wob), x) / (b - a))
                k = ln.damping + n * (ca if kind == "axial" else ct) / per
                prev = out[kind][-1] if out[kind] else None
                if prev is not None and prev.c == ln.c and prev.Z == ln.Z and abs(
                        prev.damping - k) <= 1e-9 * abs(k):  # one piece (a vertical part)
                    out[kind][-1] = replace(prev, length=prev.length + ln.length / m)
                else:
                    out[kind].append(replace(ln, length=ln.length / m, damping=k))
            top += s.length
    lo, hi = string.length, preset.length
    end_a = end_t = 0.0
    if hi > lo:
        x = np.linspace(lo, hi, 17)
        p_l = float(np.trapezoid(static_normal_force(preset, x, wob), x))
        ca, ct, _ = _coefficients(well, 0.5 * sec[-1].od, v0, omega)
        end_a, end_t = p_l * ca, p_l * ct
    info = {"segment": segment, "cross_ratio": cross,
            "axial_drag_per_length_max": max(
                (ln.damping for ln in out["axial"]), default=0.0)}
    return tuple(out["axial"]), tuple(out["torsional"]), end_a, end_t, info


__all__ = ["wall_lines"]
