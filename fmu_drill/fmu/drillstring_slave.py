"""Behaviour of the DrillString FMU: the distributed string (torsional and axial waves) behind
FMI 2.0.

The core is :class:`fmu_drill.numerics.string_kernel.DrillStringModel` (both wave families,
Riemann invariants at CFL 1 upwind, exact wave travel and scattering at section changes;
docs/string.md), the same model the in-process system
(:mod:`fmu_drill.numerics.drilling_system`) runs.

Variables (SI; value references follow this order):

* parameters: ``n_sections`` (1..8) and, per section i = 1..8 from the surface down,
  ``length_i`` [m], ``od_i`` [m], ``id_i`` [m] (< od_i), ``shear_modulus_i`` [Pa],
  ``young_modulus_i`` [Pa], ``density_i`` [kg/m3], ``damping_i`` [1/s] (distributed viscous
  damping on the angular velocity), ``axial_damping_i`` [1/s] (on the axial velocity);
  ``end_inertia`` [kg m2] lumped at the bottom (torsion); ``dt`` [s] internal step = the
  travel time of one cell (a communication step that is a multiple of it is exact, CFL 1;
  the axial family has its own cells at the same dt); ``cells`` (0: from dt, else the total
  number of torsional cells, dt = travel time / cells); ``omega_init`` [rad/s],
  ``torque_init`` [N m]: the string starts in steady rotation at omega_init carrying
  torque_init at the bottom (the bit's steady torque); ``velocity_init`` [m/s],
  ``force_init`` [N]: and moving down at velocity_init (the rate of penetration) carrying
  force_init to the bit (the weight on bit); ``hook`` (0: hook load held, the dynamic force at
  the top zero, the default; 1: hook velocity held, input ``velocity_hook``);
  ``mud_density`` [kg/m3] (buoyancy: the mean hook load only); ``compiled_kernel``
  (Boolean): run the stepper compiled ahead of time (numba.pycc, shipped for the build
  platform), else the same stepper as plain Python (slower); numba's JIT never runs inside
  the FMU. The well (docs/fmi.md, "The well in the DrillString FMU"): ``n_stations`` (0: a
  vertical well; else 2..50) and per station k ``survey_md_k`` [m], ``survey_inc_k``,
  ``survey_azi_k`` [deg]; ``friction_static``, ``friction_dynamic`` (Coulomb coefficients of
  the pipe on the wall; static 0: no wall friction), ``stribeck_speed`` [m/s] (0: none),
  ``lumped_length`` [m] (the BHA lumped in the bit model), ``wall_wob`` [N] (the weight on
  bit of the static tension the normal force is computed for); ``off_bottom`` (Boolean: the
  axial family not stepped, the string hanging from the hook). The face loads are computed at
  instantiation by the in-process functions (``string_wall.well_contact`` ->
  ``string_wall.set_wall_friction``), the face speeds exchanged after each step.
* inputs: ``omega_top`` [rad/s] (the top drive's speed), ``torque_bottom`` [N m] (the bit
  model's string torque), ``velocity_bottom`` [m/s] (the bit's axial velocity, DrillBit.rop),
  ``velocity_hook`` [m/s] (hook = 1).
* outputs: ``torque_top`` [N m] (to the top drive), ``omega_bottom`` [rad/s] (to the bit),
  ``phi_top``, ``phi_bottom``, ``twist`` [rad], ``energy`` [N m = J] stored in the string
  (both families), ``force_bottom`` [N] (the force on the bit: to DrillBit.wob_in),
  ``hook_load`` [N], ``velocity_top`` [m/s], ``z_top``, ``z_bottom`` [m] (axial
  displacements since the start, down), ``friction_work`` [J] (dissipated by the wall
  friction), ``bottom_stuck`` (Boolean: the string's bottom at rest). Direct
  feedthrough (declared in ModelStructure):
  ``torque_top`` on ``omega_top`` (and on ``torque_bottom`` for a string of zero length),
  ``omega_bottom`` on ``torque_bottom`` (no end inertia) and on ``omega_top`` (zero length),
  ``force_bottom`` on ``velocity_bottom`` (and ``velocity_hook``), ``hook_load`` and
  ``velocity_top`` on ``velocity_hook`` (and ``velocity_bottom``). The top drive and the bit
  have no direct feedthrough (the bit's rop is a state), so the three-FMU loop has no
  algebraic loop.

Bad parameters (negative length, id >= od, zero length in total with several sections, a
string whose sections round to no cell, ...) are logged with their name and range at
``exitInitializationMode`` and every ``doStep`` returns fmi2Discard; an input out of its
range is refused with its name logged.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from ..errors import ParameterError
from ..numerics import string_friction as SF
from ..numerics import string_stepper as W
from ..numerics.string_kernel import HOOKS, DrillStringModel
from ..numerics.string_stepper import TOP_VELOCITY, U_OMBOT, U_OMTOP, U_TBOT
from ..numerics.string_wall import along_hole_weight, well_contact
from ..physics.string import DrillString, Material, Section, StringPreset
from ..physics.torque_drag import tension_static
from ..physics.well import Trajectory, Well
from ..ranges import STRING
from .slave import FmuSlave, Var, ranged

N_SECTIONS = 8
N_STATIONS = int(STRING["n_stations"].hi)  # survey stations the FMU takes
STATION_FIELDS = ("survey_md", "survey_inc", "survey_azi")
WELL_FIELDS = ("friction_static", "friction_dynamic", "stribeck_speed", "lumped_length",
               "wall_wob")
# defaults: the distributed part of models/presets/strings/well-3km.toml
_DEFAULT = [(2800.0, 0.127, 0.1086), (170.0, 0.17145, 0.07144)] + [(0.0, 0.127, 0.1086)] * (
    N_SECTIONS - 2)
SECTION_FIELDS = ("length", "od", "id", "shear_modulus", "young_modulus", "density", "damping",
                  "axial_damping")


def _row(name: str, causality: str = "parameter", start=None, var: str | None = None,
         description: str | None = None, **kw) -> Var:
    """The Var of row ``name`` of :data:`fmu_drill.ranges.STRING` (unit, start, min/max)."""
    v = ranged(STRING[name], causality, start, **kw)
    return replace(v, name=var or name, description=description or v.description)


def _section_vars(i: int) -> list[Var]:
    length, od, id_ = _DEFAULT[i - 1]
    starts = {"length": length, "od": od, "id": id_}
    return [_row(f, start=starts.get(f), var=f"{f}_{i}",
                 description=f"{STRING[f].description} of section {i}"
                 + (f" (< od_{i})" if f == "id" else ""))
            for f in SECTION_FIELDS]


_P = [Var("n_sections", "parameter", "", 2, f"number of sections used (1..{N_SECTIONS}, from "
          "the top)", type="Integer", lo=1, hi=N_SECTIONS)]
for _i in range(1, N_SECTIONS + 1):
    _P += _section_vars(_i)
_P += [
    *(_row(k) for k in ("end_inertia", "dt", "cells", "omega_init", "torque_init",
                        "velocity_init", "force_init", "hook", "mud_density")),
    Var("compiled_kernel", "parameter", "", True, "run the stepper compiled ahead of time "
        "(shipped for the build platform; false or missing: numpy)", type="Boolean"),
    # the well: survey stations and the wall friction (docs/fmi.md, "The well")
    _row("n_stations"),
    *(_row(f, var=f"{f}_{k}", description=f"{STRING[f].description} of survey station {k}")
      for k in range(1, N_STATIONS + 1) for f in STATION_FIELDS),
    *(_row(k) for k in WELL_FIELDS),
    Var("off_bottom", "parameter", "", False, "the bit off bottom: the string hangs from the "
        "hook at rest axially (the axial family is not stepped), force_bottom 0, hook_load the "
        "static hook load; torque_bottom stays 0 (no bit) and end_inertia carries the lumped "
        "BHA", type="Boolean"),
]
_I = [_row(k, "input") for k in ("omega_top", "torque_bottom", "velocity_bottom",
                                  "velocity_hook")]
_AX = ("velocity_bottom", "velocity_hook")
_O = [Var("torque_top", "output", "N.m", description="string torque at the surface (on the "
          "top drive)", depends=("omega_top", "torque_bottom")),
      Var("omega_bottom", "output", "rad/s", description="angular velocity of the string "
          "bottom (to the bit model)", depends=("omega_top", "torque_bottom")),
      Var("phi_top", "output", "rad", description="top angle"),
      Var("phi_bottom", "output", "rad", description="bottom angle"),
      Var("twist", "output", "rad", description="phi_top - phi_bottom"),
      Var("energy", "output", "N.m", description="wave energy stored in the string, torsional "
          "and axial [J]"),
      Var("force_bottom", "output", "N", description="compressive force of the string on the "
          "bit (the weight on bit, to the bit model's wob_in)", depends=_AX),
      Var("hook_load", "output", "N", description="hook load (buoyed weight minus the top "
          "force)", depends=_AX),
      Var("velocity_top", "output", "m/s", description="axial velocity of the string top "
          "(down)", depends=_AX),
      Var("z_top", "output", "m", description="axial displacement of the top since the start "
          "(down)"),
      Var("z_bottom", "output", "m", description="axial displacement of the bottom since the "
          "start (down)"),
      Var("friction_work", "output", "N.m", description="work dissipated by the wall friction "
          "since the start, both families [J]"),
      Var("bottom_stuck", "output", "", False, "the string's bottom held at rest (its end "
          "still or the lowest face held; off bottom: the bit stuck)", type="Boolean")]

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
            mat = Material(v["shear_modulus"], v["young_modulus"], v["density"])
            secs.append(Section(v["length"], v["od"], v["id"], mat, v["damping"], f"{i}",
                                v["axial_damping"]))
        except ParameterError as exc:
            name = {"youngs_modulus": "young_modulus"}.get(exc.name, exc.name)
            raise ParameterError(f"{name}_{i}", exc.value, exc.allowed) from None
    return DrillString(tuple(secs), float(get("end_inertia")),
                       mud_density=float(get("mud_density")))


_STATION = re.compile(r"survey station (\d+)\b.*\b(md|inclination|azimuth|direction)$")
_FIELD = {"md": "survey_md", "inclination": "survey_inc", "azimuth": "survey_azi",
          "direction": "survey_inc"}  # (a dogleg over 179 deg: the station's inclination)


def survey_from_values(get) -> np.ndarray | None:
    """The survey stations [md m, inc deg, azi deg] of the parameter values (None:
    n_stations = 0, a vertical well); ParameterError names the FMU parameter."""
    n = int(get("n_stations"))
    if n == 0:
        return None
    if n == 1:
        raise ParameterError("n_stations", n, f"0 (a vertical well) or in [2, {N_STATIONS}]")
    return np.array([[float(get(f"{f}_{k}")) for f in STATION_FIELDS]
                     for k in range(1, n + 1)])


def preset_from_values(get, string: DrillString) -> StringPreset | None:
    """The well of the parameter values as the StringPreset the in-process system computes
    the wall contact and the hook load of (string, lumped_length, survey and friction); None
    for a string of zero length without a survey (no well: nothing touches a wall);
    ParameterError names the FMU parameter (e.g. ``survey_inc_3``) and its range."""
    stations = survey_from_values(get)
    lumped = float(get("lumped_length"))
    length = string.length + lumped
    if stations is None and length <= 0.0:
        return None
    try:
        traj = Trajectory.vertical(length) if stations is None else Trajectory(stations)
    except ParameterError as exc:
        m = _STATION.search(exc.name)
        if m is None:
            raise
        raise ParameterError(f"{_FIELD[m.group(2)]}_{m.group(1)}", exc.value,
                             exc.allowed) from None
    if traj.length < length * (1.0 - 1e-12):
        n = int(get("n_stations"))
        raise ParameterError(f"survey_md_{n}", traj.length, f">= {length:g} m (the string's "
                             "length with lumped_length: the survey must reach the bit)")
    vs = float(get("stribeck_speed"))
    well = Well(traj, float(get("friction_static")), float(get("friction_dynamic")),
                vs if vs > 0.0 else None)
    return StringPreset("DrillString FMU", "", string, lumped_length=lumped, well=well)


def hook_weight(preset: StringPreset | None, off_bottom: bool,
                string: DrillString) -> float:
    """The static weight the hook load is measured from [N], as the in-process system
    (``DrillingSystem.from_preset``) takes it: off bottom the frictionless static hook load,
    on bottom the along-hole weight of a deviated well, else the string's buoyed weight."""
    if preset is None:
        return string.buoyed_weight()
    if off_bottom:
        return float(tension_static(preset, 0.0))
    if np.any(preset.well.trajectory.stations[:, 1] != 0.0):
        return along_hole_weight(preset)
    return preset.string.buoyed_weight()


class DrillStringSlave(FmuSlave):
    """pythonfmu slave of the DrillString FMU (the class in models/ only names it)."""

    VARIABLES = VARIABLES
    LAZY = ("energy",)  # computed when read (_refresh)
    description = (f"Distributed drill string of up to {N_SECTIONS} sections, torsional and "
                   "axial waves (Riemann invariants at CFL 1, exact wave travel and section "
                   "reflections), fmu-drill")

    def check_parameters(self) -> str | None:
        msg = super().check_parameters()
        if msg is not None:
            return msg
        try:
            string = string_from_values(self.__getitem__)
            preset_from_values(self.__getitem__, string)
        except ParameterError as exc:
            return f"parameter {exc}"
        if int(self["hook"]) == 1 and not string.lines("axial"):
            return ("parameter hook = 1 (hook velocity held) needs a string of positive "
                    "length (hook = 0 for a string of zero length)")
        return None

    # -- hooks ----------------------------------------------------------------------------
    def _create(self) -> None:
        string = string_from_values(self.__getitem__)
        preset = preset_from_values(self.__getitem__, string)
        # the face loads as the in-process system computes them (one definition)
        wall = None if preset is None else well_contact(preset, float(self["wall_wob"]))
        cells = int(self["cells"])
        hook = HOOKS[int(self["hook"])]
        fric = wall is not None
        if string.length > 0.0 and cells > 0:
            core = DrillStringModel(string, cells=cells, hook=hook, friction=fric)
        else:
            core = DrillStringModel(string, dt=float(self["dt"]), hook=hook, friction=fric)
        if fric:
            wall.apply(core)
        self._off_bottom = bool(self["off_bottom"])
        # the face speeds of both families exchanged after each step (drilling_kernel)
        self._exchange = fric and not self._off_bottom
        core.set_steady(float(self["omega_init"]), float(self["torque_init"]),
                        float(self["velocity_init"]), float(self["force_init"]))
        self.core = core
        self._vr_work = self._vr["friction_work"]
        self._faces = self._face_slots() if fric else None
        vr = self._vr
        self._vr_in = (vr["omega_top"], vr["torque_bottom"], vr["velocity_bottom"],
                       vr["velocity_hook"])
        self._vr_out = vr["torque_top"]
        self._vr_energy = vr["energy"]
        self._vr_ax = vr["force_bottom"]  # force_bottom, hook_load, velocity_top, z_top, z_bottom
        self._hook_velocity = core.axial.top_kind == TOP_VELOCITY
        self._weight = hook_weight(preset, self._off_bottom, string)
        self._use_compiled_kernel()

    def _face_slots(self):
        """(torsional F, axial F as memoryviews, the slots of each family's dissipated work
        and of the lowest torsional face's speed): the friction outputs read as scalars."""
        tor, ax = self.core.torsion, self.core.axial

        def slot(m, row, col):  # cell_state is a view of F: its row-major slot in F
            g = W.geometry(m.I)
            return int(g[W.G_CS]) + row * m.n + col

        if tor.n < 2 or not tor.I[W.I_FRIC]:
            return None  # no face: no friction (the outputs stay 0 and false)
        return (memoryview(tor.F), memoryview(ax.F), slot(tor, SF.CS_FORCE, 0),
                slot(ax, SF.CS_FORCE, 0), slot(tor, SF.CS_W, tor.n - 1))

    def _use_compiled_kernel(self) -> None:
        from ..numerics.string_aot import load

        kernel, where = load() if self["compiled_kernel"] else (None, "compiled_kernel = "
                                                                      "false")
        self.core.torsion.use_kernel(kernel)
        self.core.axial.use_kernel(kernel)
        self._pair_fn = W.advance_pair
        if kernel is not None:
            from ..numerics.string_aot import load_function

            self._pair_fn = load_function("pair") or W.advance_pair
        # what a step advances: the torsional line; the axial one on bottom; the exchange
        self._pair_mode = 0 if self._off_bottom else (2 if self._exchange else 1)
        self._V = np.zeros(7)
        self.log(f"string stepper: {'compiled ahead of time, ' if kernel else 'plain Python ('}"
                 f"{where}{'' if kernel else ')'}; {self.core.torsion.cells} torsional and "
                 f"{self.core.axial.cells} axial cells, dt = {self.core.dt:.6g} s")

    def _step(self, t_end: float) -> str | None:
        """Both families to ``t_end`` with the inputs held (StringModel.advance)."""
        vals = self._vals
        i0, i1, i2, i3 = self._vr_in
        tor, ax = self.core.torsion, self.core.axial
        U = tor.U
        U[U_OMTOP] = vals[i0]
        U[U_TBOT] = vals[i1]
        ax.U[U_OMBOT] = vals[i2]
        if self._hook_velocity:
            ax.U[U_OMTOP] = vals[i3]
        tor.check_t_end(t_end)
        # off bottom the string hangs at rest axially; on bottom with the wall friction the
        # face speeds go to the other family's faces after the step (one compiled call)
        self._pair_fn(tor.F, tor.I, ax.F, ax.I, t_end, self._pair_mode)
        return None

    def _outputs(self) -> None:
        """The outputs of both families (string_stepper.outputs: torque_top, omega_top,
        phi_top, omega_bottom, phi_bottom, torque_bottom, twist) into the variables."""
        vals, lo, V = self._vals, self._vr_out, self._V
        m = self.core.torsion
        m._outputs(m.F, m.I, V)
        vals[lo] = V[0]
        vals[lo + 1] = V[3]
        vals[lo + 2] = V[2]
        vals[lo + 3] = V[4]
        vals[lo + 4] = V[6]
        m = self.core.axial
        m._outputs(m.F, m.I, V)
        k = self._vr_ax
        if self._off_bottom:  # drilling_kernel._record: the hook holds it all
            vals[k] = 0.0
            vals[k + 1] = self._weight
        else:
            vals[k] = V[5]
            vals[k + 1] = self._weight - V[0]  # physics.string.hook_load
        vals[k + 2] = V[1]
        vals[k + 3] = V[2]
        vals[k + 4] = V[4]
        if self._faces is not None:  # the dissipated work, the lowest face held at rest
            ft, fa, kw, kwa, kst = self._faces
            w = self._vr_work
            vals[w] = ft[kw] + fa[kwa]  # (StringModel.friction_work of both families)
            # drilling_kernel._off_bottom_row: the end (the lumped BHA) still, or the lowest
            # face held
            vals[w + 1] = 1.0 if vals[lo + 1] == 0.0 or ft[kst] == 0.0 else 0.0

    def _refresh(self, vrs) -> None:
        """The stored energy (a sum over every cell) only when it is read."""
        if self.core is not None and self._vr_energy in vrs:
            self._vals[self._vr_energy] = self.core.energy()

    def _core_to_bytes(self) -> bytes:
        return self.core.to_bytes()

    def _core_from_bytes(self, b: bytes) -> None:
        self.core.from_bytes(b)


__all__ = ["DrillStringSlave", "VARIABLES", "N_SECTIONS", "N_STATIONS", "string_from_values",
           "preset_from_values", "survey_from_values", "hook_weight"]
