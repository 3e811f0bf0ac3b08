"""Behaviour of the DrillString FMU: the distributed torsional string behind FMI 2.0.

The core is :class:`fmu_drill.numerics.string_kernel.StringModel` (Riemann invariants, CFL 1
upwind, exact travel time, exact scattering at section changes; docs/string.md), the same
stepper the in-process system (:mod:`fmu_drill.numerics.drilling_system`) runs.

Variables (SI; value references follow this order):

* parameters: ``n_sections`` (1..4) and, per section i = 1..4 from the surface down,
  ``length_i`` [m], ``od_i`` [m], ``id_i`` [m] (< od_i), ``shear_modulus_i`` [Pa],
  ``density_i`` [kg/m3], ``damping_i`` [1/s] (distributed viscous damping on the angular
  velocity); ``end_inertia`` [kg m2] lumped at the bottom; ``dt`` [s] internal step = the
  travel time of one cell (a communication step that is a multiple of it is exact, CFL 1);
  ``cells`` (0: from dt, else the total number of cells, dt = travel time / cells);
  ``omega_init`` [rad/s], ``torque_init`` [N m]: the string starts in steady rotation at
  omega_init carrying torque_init at the bottom (the bit's steady torque);
  ``compiled_kernel`` (Boolean): run the stepper compiled ahead of time (numba.pycc, shipped
  for the build platform), else vectorised numpy; numba's JIT never runs inside the FMU.
* inputs: ``omega_top`` [rad/s] (the top drive's speed), ``torque_bottom`` [N m] (the bit
  model's string torque).
* outputs: ``torque_top`` [N m] (to the top drive), ``omega_bottom`` [rad/s] (to the bit),
  ``phi_top``, ``phi_bottom``, ``twist`` [rad], ``energy`` [N m = J] stored in the string.
  ``torque_top`` depends directly on ``omega_top`` (and on ``torque_bottom`` for a string of
  zero length), ``omega_bottom`` on ``torque_bottom`` (no end inertia) and on ``omega_top``
  (zero length): both are declared in ModelStructure. The top drive and the bit have no direct
  feedthrough, so the three-FMU loop has no algebraic loop.

Bad parameters (negative length, id >= od, zero length in total with several sections, a
string whose sections round to no cell, ...) are logged with their name and range at
``exitInitializationMode`` and every ``doStep`` returns fmi2Discard.
"""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..numerics.string_kernel import (
    P_NSTEPS,
    P_NU,
    P_TBOT,
    P_TOPVAL,
    S_OMB,
    S_PHIB,
    S_PHIT,
    S_T,
    StringModel,
)
from ..physics.string import DrillString, Material, Section
from .slave import FmuSlave, Var

N_SECTIONS = 4
# defaults: the distributed part of models/presets/strings/well-3km.toml
_DEFAULT = [(2800.0, 0.127, 0.1086), (170.0, 0.17145, 0.07144), (0.0, 0.127, 0.1086),
            (0.0, 0.127, 0.1086)]
SECTION_FIELDS = ("length", "od", "id", "shear_modulus", "density", "damping")


def _section_vars(i: int) -> list[Var]:
    length, od, id_ = _DEFAULT[i - 1]
    return [
        Var(f"length_{i}", "parameter", "m", length, f"length of section {i}", lo=0.0, hi=2e4),
        Var(f"od_{i}", "parameter", "m", od, f"outer diameter of section {i}", lo=1e-3, hi=2.0),
        Var(f"id_{i}", "parameter", "m", id_, f"inner diameter of section {i} (< od_{i})",
            lo=0.0, hi=2.0),
        Var(f"shear_modulus_{i}", "parameter", "Pa", 79.3e9, f"shear modulus of section {i}",
            lo=1e6, hi=1e13),
        Var(f"density_{i}", "parameter", "kg/m3", 7850.0, f"density of section {i}",
            lo=1.0, hi=1e5),
        Var(f"damping_{i}", "parameter", "1/s", 0.05,
            f"distributed viscous damping k_t of section {i}", lo=0.0, hi=1e3),
    ]


_P = [Var("n_sections", "parameter", "", 2, "number of sections used (1..4, from the top)",
          type="Integer", lo=1, hi=N_SECTIONS)]
for _i in range(1, N_SECTIONS + 1):
    _P += _section_vars(_i)
_P += [
    Var("end_inertia", "parameter", "kg.m2", 0.0, "inertia lumped at the string bottom",
        lo=0.0, hi=1e7),
    Var("dt", "parameter", "s", 1e-3, "internal step = travel time of one cell (used when "
        "cells = 0)", lo=1e-6, hi=1.0),
    Var("cells", "parameter", "", 0, "total number of cells (0: from dt)", type="Integer",
        lo=0, hi=10**6),
    Var("omega_init", "parameter", "rad/s", 6.283, "initial steady angular velocity",
        lo=-1e3, hi=1e3),
    Var("torque_init", "parameter", "N.m", 0.0, "initial steady torque at the bottom",
        lo=-1e9, hi=1e9),
    Var("compiled_kernel", "parameter", "", True, "run the stepper compiled ahead of time "
        "(shipped for the build platform; false or missing: numpy)", type="Boolean"),
]
_I = [Var("omega_top", "input", "rad/s", 6.283, "top-drive angular velocity", lo=-1e3, hi=1e3),
      Var("torque_bottom", "input", "N.m", 0.0, "torque the bit model takes from the string "
          "bottom", lo=-1e9, hi=1e9)]
_O = [Var("torque_top", "output", "N.m", description="string torque at the surface (on the "
          "top drive)", depends=("omega_top", "torque_bottom")),
      Var("omega_bottom", "output", "rad/s", description="angular velocity of the string "
          "bottom (to the bit model)", depends=("omega_top", "torque_bottom")),
      Var("phi_top", "output", "rad", description="top angle"),
      Var("phi_bottom", "output", "rad", description="bottom angle"),
      Var("twist", "output", "rad", description="phi_top - phi_bottom"),
      Var("energy", "output", "N.m", description="energy stored in the string [J]")]

VARIABLES = tuple(_P + _I + _O)


def string_from_values(get) -> DrillString:
    """The DrillString of the parameter values ``get(name)``; ParameterError names the FMU
    parameter (e.g. ``id_2``) and its range."""
    n = int(get("n_sections"))
    secs = []
    for i in range(1, n + 1):
        v = {f: float(get(f"{f}_{i}")) for f in SECTION_FIELDS}
        if v["length"] < 0.0:
            raise ParameterError(f"length_{i}", v["length"], "in [0, 20000] m")
        if not 0.0 <= v["id"] < v["od"]:
            raise ParameterError(f"id_{i}", v["id"], f"in [0, od_{i} = {v['od']:g}) m")
        try:
            mat = Material(v["shear_modulus"], 210e9, v["density"])
            secs.append(Section(v["length"], v["od"], v["id"], mat, v["damping"], f"{i}"))
        except ParameterError as exc:
            raise ParameterError(f"{exc.name}_{i}", exc.value, exc.allowed) from None
    return DrillString(tuple(secs), float(get("end_inertia")))


class DrillStringSlave(FmuSlave):
    """pythonfmu slave of the DrillString FMU (the class in models/ only names it)."""

    VARIABLES = VARIABLES
    LAZY = ("energy",)  # computed when read (_refresh)
    description = ("Distributed torsional drill string of up to 4 sections (Riemann invariants "
                   "at CFL 1, exact wave travel and section reflections), fmu-drill")

    def check_parameters(self) -> str | None:
        msg = super().check_parameters()
        if msg is not None:
            return msg
        try:
            string_from_values(self.__getitem__)
        except ParameterError as exc:
            return f"parameter {exc}"
        return None

    # -- hooks ----------------------------------------------------------------------------
    def _create(self) -> None:
        string = string_from_values(self.__getitem__)
        cells = int(self["cells"])
        if string.length > 0.0:
            core = StringModel(string, cells=cells) if cells > 0 else StringModel(
                string, dt=float(self["dt"]))
        else:
            core = StringModel(string, dt=float(self["dt"]))
        core.set_steady(float(self["omega_init"]), float(self["torque_init"]))
        self.core = core
        self._vr_in = (self._vr["omega_top"], self._vr["torque_bottom"])
        self._vr_out = self._vr["torque_top"]
        if core.n:
            self._z0, self._zb = float(core.Z[0]), float(core.Z[-1])
        self._use_compiled_kernel()

    def _use_compiled_kernel(self) -> None:
        from ..numerics.string_aot import load

        fn, where = load() if self["compiled_kernel"] else (None, "compiled_kernel = false")
        self.kernel = fn
        self.log(f"string stepper: {'compiled ahead of time, ' if fn else 'numpy ('}"
                 f"{where}{'' if fn else ')'}; {self.core.cells} cells, dt = "
                 f"{self.core.dt:.6g} s")

    def _step(self, t_end: float) -> str | None:
        m, vals = self.core, self._vals
        a, b = self._vr_in
        w = m.omega_top = float(vals[a])
        tb = m.torque_bottom = float(vals[b])
        fn = self.kernel
        if fn is not None and m.n:
            # the full CFL-1 steps in the compiled stepper, counted as StringModel.advance does
            S = m.S
            span = t_end - float(S[S_T])
            k = int(math.floor(span / m.dt * (1.0 + 1e-12) + 1e-9))
            if k > 0:
                P = m.P
                P[P_NSTEPS] = k
                P[P_NU] = 1.0
                P[P_TOPVAL] = w
                P[P_TBOT] = tb
                fn(m.W, m.junc, m.SJ, P, S)
                if span - k * m.dt <= 1e-9 * m.dt:
                    S[S_T] = t_end
                    return None
        m.advance(t_end)  # the remainder (CFL < 1) or the whole step (numpy / no cells)
        return None

    def _outputs(self) -> None:
        m, vals, lo = self.core, self._vals, self._vr_out
        if m.n:  # StringModel.output_values without the tuple (top velocity imposed)
            S = m.S
            vals[lo] = self._z0 * (m.omega_top - float(m.b[0]))
            vals[lo + 1] = float(S[S_OMB]) if m.jb > 0.0 else (
                float(m.a[-1]) - m.torque_bottom / self._zb)
            pt, pb = float(S[S_PHIT]), float(S[S_PHIB])
        else:
            out = m.output_values()  # (tt, wt, pt, wb, pb, tb, twist)
            vals[lo], vals[lo + 1], pt, pb = out[0], out[3], out[2], out[4]
        vals[lo + 2] = pt
        vals[lo + 3] = pb
        vals[lo + 4] = pt - pb

    def _refresh(self, vrs) -> None:
        """The stored energy (a sum over every cell) only when it is read."""
        if self.core is not None and max(vrs, default=-1) >= self._vr_out + 5:
            self._vals[self._vr_out + 5] = self.core.energy()

    def _core_to_bytes(self) -> bytes:
        return self.core.to_bytes()

    def _core_from_bytes(self, b: bytes) -> None:
        self.core.from_bytes(b)


__all__ = ["DrillStringSlave", "VARIABLES", "N_SECTIONS", "string_from_values"]
