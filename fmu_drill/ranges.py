"""The one table of parameter ranges: name, unit, bounds, default, description.

Every parameter a user can set (CLI options, preset files, FMU parameters and inputs) has one
row here. The row checks values (:meth:`Range.check`, raising
:class:`~fmu_drill.errors.ParameterError` with the allowed interval), writes the help text
(:meth:`Range.help`) and gives the FMUs' modelDescription ``min``/``max``. The parameter
classes (``AxialParams``, ``DimParams``, ``SIParams``), the CLI and the FMU slaves read it;
nothing else states a range. Base layer (docs/architecture.md): imports only
:mod:`fmu_drill.errors`.

Why these SI bounds (they were stated twice and disagreed before, physics against the FMU):

* ``sigma``, ``l``, ``mu``, ``gamma`` >= 0: zero is a physical limit, not an error (a sharp
  bit has no wear flat, l = 0 or sigma = 0, hence lambda = 0; frictionless contact mu = 0 gives
  beta = 0), and the dimensionless ranges already allow lambda = 0 and beta = 0.
* ``a`` <= 1 m: a bit radius above 1 m (2 m diameter) is outside drilling practice (PDC bits
  are 0.05-0.3 m in radius); 10 m only admitted typos.
* ``n`` <= 32 blades: real bits have 1-12 blades; n also sets the delay 2 pi/(n Omega0) and the
  history length, and 32 keeps a factor of about 3 of margin over any real bit.
* ``l`` <= 0.1 m, ``mu`` and ``gamma`` <= 5, ``I`` <= 1e7 kg m^2, ``M`` <= 1e8 kg,
  ``C`` <= 1e9 N m/rad, ``W0`` <= 1e8 N (10 000 t): generous bounds over field values
  (field preset: l = 1.2 mm, mu = 0.6, I = 374, M = 2e4, C = 473, W0 = 4.5e4).
* ``eps`` in [1e3, 1e11] Pa: intrinsic specific energies of rocks are 1e7-1e9 Pa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError, check_finite

FRICTIONS = ("filippov", "switch", "smooth")
"""The friction treatments, by kernel code (index): exact Filippov (set-valued law, sliding
mode), the switch model of Leine and Nijmeijer (stick band of half-width eta, relaxation time
tau_s) and the arctan smoothing (30) with slope eps. The CLI ``--method`` choices, the FMU
parameter ``friction`` and the kernels' ``METHOD_*`` codes all come from this list."""


@dataclass(frozen=True)
class Range:
    """One parameter: ``lo``/``hi`` bounds (open or closed), unit, default and description."""

    name: str
    unit: str
    lo: float
    hi: float
    default: float | int | None
    description: str
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    label: str | None = None  # the name users see when it differs (lambda_ -> lambda)

    @property
    def shown(self) -> str:
        return self.label or self.name

    def interval(self) -> str:
        """The allowed set as text, e.g. ``(0, 1e+06]`` or ``an integer in [1, 32]``."""
        if self.integer:
            return f"an integer in [{int(self.lo)}, {int(self.hi)}]"
        if self.hi == math.inf:
            return f"a finite number {'>' if self.lo_open else '>='} {fmt(self.lo)}"
        lb = "(" if self.lo_open else "["
        rb = ")" if self.hi_open else "]"
        return f"in {lb}{fmt(self.lo)}, {fmt(self.hi)}{rb}"

    def contains(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        lo_ok = v > self.lo if self.lo_open else v >= self.lo
        hi_ok = v < self.hi if self.hi_open else v <= self.hi
        return lo_ok and hi_ok

    def check(self, value, name: str | None = None):
        """``value`` as float (int if ``integer``), or ParameterError naming ``name``."""
        name = name or self.shown
        unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
        if self.integer:
            try:
                iv = int(value)
            except (TypeError, ValueError, OverflowError):
                raise ParameterError(name, value, self.interval()) from None
            if iv != value or not self.lo <= iv <= self.hi:
                raise ParameterError(name, value, self.interval())
            return iv
        try:
            v = check_finite(name, value)
        except ParameterError:
            raise ParameterError(name, value, self.interval() + unit) from None
        if not self.contains(v):
            raise ParameterError(name, value, self.interval() + unit)
        return v

    def help(self, default: bool = True) -> str:
        """Help text: description, unit, allowed set and default."""
        unit = f" [{self.unit}]" if self.unit and self.unit != "1" else ""
        d = ""
        if default and self.default is not None:
            d = f" (default {fmt(self.default)})"
        return f"{self.description}{unit}, {self.interval()}{d}"

    def fmi_bounds(self) -> tuple[float, float]:
        """(min, max) for modelDescription (FMI bounds are closed: an open bound is the
        closed one; the slave's own check refuses the endpoint)."""
        return self.lo, self.hi


def fmt(x: float) -> str:
    """A bound as text: 1e6 rather than 1e+06."""
    return f"{x:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _table(*rows: Range) -> dict[str, Range]:
    return {r.name: r for r in rows}


_INF = math.inf

AXIAL = _table(  # the decoupled axial equation (27)-(28), dimensionless (MODEL.md section 3)
    Range("tau", "1", 0.0, 1e6, None, "frozen delay taubar (Hopf point pi/sqrt(2) = 2.2214; "
          "typical 2-10)", lo_open=True),
    Range("lambda_", "1", 0.0, 1e6, None, "bluntness number lambda (typical ~1-10)",
          lo_open=True, label="lambda"),
    Range("v0", "1", 0.0, 1e6, None, "scaled steady axial velocity vbar0 (Sigma is w2 = -v0)",
          lo_open=True),
)
METHOD = _table(  # numerical settings of the friction treatments (MethodOptions)
    Range("h", "1", 0.0, 1.0, 0.01, "nominal RK4 step, capped at tau/2", lo_open=True),
    Range("eps", "1", 0.0, _INF, 1e3, "arctan smoothing slope eps of (30) (method smooth)",
          lo_open=True),
    Range("eta", "1", 0.0, _INF, 1e-4, "switch-model stick band half-width eta",
          lo_open=True),
    Range("tau_s", "1", 0.0, _INF, 1e-3, "switch-model relaxation time tau_s in the band",
          lo_open=True),
)
DIM = _table(  # the coupled model (8)-(11), dimensionless (MODEL.md section 2)
    Range("n", "1", 1, 32, None, "number of blades", integer=True),
    Range("psi", "1", 1e-3, 1e7, None, "psi = a zeta eps I/(M C) (typical 1e2-1e3)",
          lo_open=True),
    Range("lambda_", "1", 0.0, 1e4, None, "bluntness lambda = a^2 l sigma/(2 zeta C) "
          "(typical ~1)", label="lambda"),
    Range("beta", "1", 0.0, 1e3, None, "beta = mu gamma zeta (typical 0.1-1)"),
    Range("omega0", "1", 1e-3, 1e3, None, "omega0 = Omega0 sqrt(I/C) (typical 1-10)",
          lo_open=True),
    Range("v0", "1", 1e-6, 1e4, None, "v0 = V0 t*/L* (typical 1-10)", lo_open=True),
)
SI = _table(  # the coupled model in SI units (MODEL.md section 1); defaults: field preset
    Range("a", "m", 1e-3, 1.0, 0.108, "bit radius"),
    Range("n", "1", 1, 32, 4, "number of blades", integer=True),
    Range("eps", "Pa", 1e3, 1e11, 60e6, "intrinsic specific energy"),
    Range("zeta", "1", 1e-3, 10.0, 0.6, "cutting force inclination ratio"),
    Range("sigma", "Pa", 0.0, 1e11, 60e6, "contact strength"),
    Range("l", "m", 0.0, 0.1, 1.2e-3, "wear-flat length"),
    Range("mu", "1", 0.0, 5.0, 0.6, "friction coefficient"),
    Range("gamma", "1", 0.0, 5.0, 1.0, "bit geometry number"),
    Range("I", "kg.m2", 1e-3, 1e7, 374.0, "BHA moment of inertia"),
    Range("M", "kg", 1e-3, 1e8, 20e3, "BHA mass"),
    Range("C", "N.m/rad", 1e-3, 1e9, 473.0, "torsional stiffness of the string"),
    Range("W0", "N", 0.0, 1e8, 45e3, "weight on bit (hook load set-point)", lo_open=True),
    Range("Omega0", "rad/s", 1e-3, 1e3, 6.283, "steady angular velocity of the initial state"),
)
DRILLBIT = _table(  # further DrillBit FMU parameters and inputs
    Range("friction", "1", 0, len(FRICTIONS) - 1, 0, "friction treatment: " + ", ".join(
        f"{i} {name}" for i, name in enumerate(FRICTIONS)), integer=True),
    Range("h_internal", "s", 0.0, 1.0, 0.0, "internal step of the integrator (0: the model's "
          "default)"),
    Range("perturbation", "1", 0.0, 10.0, 0.0, "amplitude factor of the initial history "
          "(0: exact steady drilling)"),
    Range("omega_top", "rad/s", -1e3, 1e3, 6.283, "top-drive angular velocity"),
    Range("wob_in", "N", -1e8, 1e8, 45e3, "the string's force on the bit, down > 0 (used if "
          "wob_from_input; < 0 the string pulls it: the RGD bit leaves the rock, a law "
          "without lift-off refuses it)"),
)
TOPDRIVE = _table(  # TopDrive FMU (physics.topdrive.TopDriveParams); defaults there
    Range("controller", "1", 0, 2, 1, "controller: 0 stiff PI, 1 SoftSpeed, 2 ZTorque",
          integer=True),
    Range("J", "kg.m2", 1e-3, 1e7, None, "top-drive inertia"),
    Range("omega_sp", "rad/s", -1e3, 1e3, None, "speed set-point"),
    Range("tau_max", "N.m", 1e-3, 1e9, None, "motor torque limit"),
    Range("Z", "N.m.s/rad", 1e-6, 1e9, None, "pipe torsional impedance"),
    Range("kp_stiff", "1", 1e-6, 1e6, None, "stiff PI: Kp = kp_stiff Z"),
    Range("ki_stiff", "1/s2", 0.0, 1e6, None, "stiff PI: Ki = ki_stiff J"),
    Range("k_soft", "1", 1e-6, 1e3, None, "SoftSpeed: Kp = k_soft Z"),
    Range("f_t", "Hz", 1e-6, 1e3, None, "SoftSpeed tuning frequency"),
    Range("Jc", "kg.m2", 0.0, 1e7, None, "SoftSpeed inertia compensation (< J)"),
    Range("k_zt", "1", 0.0, 1.0, None, "ZTorque feedback gain"),
    Range("f_hp", "Hz", 1e-6, 1e3, None, "ZTorque high-pass corner"),
    Range("tau_string", "N.m", -1e9, 1e9, 0.0, "string torque at the surface"),
    # the axial channel: the block (hook) speed, by hand or by the autodriller
    # (physics.autodriller; its defaults there)
    Range("autodriller", "1", 0, 2, 0, "axial channel: 0 the block by hand at block_speed, 1 "
          "the autodriller holding ad_wob_setpoint, 2 holding ad_rop_setpoint (tunable)",
          integer=True),
    Range("block_speed", "m/s", -1.0, 1.0, 0.0, "block speed by hand (autodriller 0), down > 0 "
          "(tunable)"),
    Range("ad_wob_setpoint", "N", 0.0, 1e7, 45e3, "autodriller weight-on-bit set-point "
          "(tunable)", lo_open=True),
    Range("ad_rop_setpoint", "m/s", 0.0, 0.1, 5e-3, "autodriller rate-of-penetration set-point "
          "(tunable)", lo_open=True),
    Range("ad_wob_max", "N", 0.0, 1e7, 1e6, "autodriller weight limit in ROP mode (tunable)",
          lo_open=True),
    Range("ad_kp_wob", "m/(s.N)", 0.0, 1e3, None, "autodriller WOB mode: proportional gain"),
    Range("ad_ki_wob", "m/(s2.N)", 0.0, 1e3, None, "autodriller WOB mode: integral gain"),
    Range("ad_kp_rop", "1", 0.0, 1e3, None, "autodriller ROP mode: proportional gain"),
    Range("ad_ki_rop", "1/s", 0.0, 1e3, None, "autodriller ROP mode: integral gain"),
    Range("ad_v_min", "m/s", -1.0, 1.0, 0.0, "autodriller: lowest block speed (< ad_v_max)"),
    Range("ad_v_max", "m/s", -1.0, 1.0, 0.05, "autodriller: highest block speed"),
    Range("ad_wob_gain", "m/(s.N)", 0.0, 1e3, 2e-7, "autodriller ROP mode: the weight limit's "
          "error as a speed"),
    Range("ad_filter_time", "s", 0.0, 1e3, 2.0, "autodriller: low-pass time constant of the "
          "measurements (0: none)"),
    Range("ad_wob_init", "N", -1e9, 1e9, 0.0, "autodriller: the weight measured at the start "
          "(its filter's initial value)"),
    Range("ad_rop_init", "m/s", -1e3, 1e3, 0.0, "autodriller: the ROP measured at the start"),
    Range("wob_measured", "N", -1e9, 1e9, 0.0, "the weight on bit measured (the string's force "
          "on the bit)"),
    Range("rop_measured", "m/s", -1e3, 1e3, 0.0, "the rate of penetration measured (the bit's "
          "axial speed)"),
)
STRING = _table(  # the distributed string (physics.string, the DrillString FMU, string modes)
    # per section
    Range("length", "m", 0.0, 2e4, 0.0, "length"),
    Range("od", "m", 1e-3, 2.0, 0.127, "outer diameter", lo_open=True),
    Range("id", "m", 0.0, 2.0, 0.1086, "inner diameter (< od)", hi_open=True),
    Range("shear_modulus", "Pa", 1e6, 1e13, 79.3e9, "shear modulus G"),
    Range("young_modulus", "Pa", 1e6, 1e13, 210e9, "Young's modulus E"),
    Range("density", "kg/m3", 1.0, 1e5, 7850.0, "density"),
    Range("damping", "1/s", 0.0, 1e3, 0.05, "distributed viscous damping k_t (on the angular "
          "velocity)"),
    Range("axial_damping", "1/s", 0.0, 1e3, 0.05, "distributed viscous axial damping k_a (on "
          "the axial velocity)"),
    # the whole string
    Range("end_inertia", "kg.m2", 0.0, 1e7, 0.0, "inertia lumped at the string bottom"),
    Range("mud_density", "kg/m3", 0.0, 5e3, 0.0, "mud density (buoyancy: the mean hook load)"),
    # the DrillString FMU
    Range("dt", "s", 1e-6, 1.0, 1e-3, "internal step = travel time of one cell (used when "
          "cells = 0)"),
    Range("cells", "1", 0, 10**6, 0, "total number of torsional cells (0: from dt)",
          integer=True),
    Range("omega_init", "rad/s", -1e3, 1e3, 6.283, "initial steady angular velocity"),
    Range("torque_init", "N.m", -1e9, 1e9, 0.0, "initial steady torque at the bottom"),
    Range("velocity_init", "m/s", -100.0, 100.0, 0.0, "initial steady axial velocity (down; "
          "the rate of penetration)"),
    Range("force_init", "N", -1e9, 1e9, 0.0, "initial steady force on the bit (the weight on "
          "bit)"),
    Range("hook", "1", 0, 1, 0, "top axial boundary: 0 hook load held (dynamic force zero at "
          "the top), 1 hook velocity held (input velocity_hook)", integer=True),
    # the well (physics.well: a survey and the wall friction; the DrillString FMU)
    Range("n_stations", "1", 0, 50, 0, "number of survey stations used (0: a vertical well "
          "of the string's length, else 2..50 from the surface)", integer=True),
    Range("survey_md", "m", 0.0, 2e5, 0.0, "measured depth (0 at the first station, strictly "
          "increasing)"),
    Range("survey_inc", "deg", 0.0, 180.0, 0.0, "inclination"),
    Range("survey_azi", "deg", 0.0, 360.0, 0.0, "azimuth (360 is 0)"),
    Range("friction_static", "1", 0.0, 1.0, 0.0, "static Coulomb coefficient of the pipe on "
          "the wall (0: no wall friction)"),
    Range("friction_dynamic", "1", 0.0, 1.0, 0.0, "kinetic Coulomb coefficient of the pipe "
          "on the wall (<= friction_static)"),
    Range("stribeck_speed", "m/s", 0.0, 100.0, 0.0, "Stribeck decay speed from static to "
          "kinetic friction (0: a plain step)"),
    Range("lumped_length", "m", 0.0, 2e4, 0.0, "length of the BHA lumped in the bit model "
          "below the string (its wall friction on the last face)"),
    Range("wall_wob", "N", 0.0, 1e8, 0.0, "weight on bit of the static tension the wall's "
          "normal force is computed for (0: off bottom)"),
    Range("omega_top", "rad/s", -1e3, 1e3, 6.283, "top-drive angular velocity"),
    Range("torque_bottom", "N.m", -1e9, 1e9, 0.0, "torque the bit model takes from the string "
          "bottom"),
    Range("velocity_bottom", "m/s", -100.0, 100.0, 0.0, "axial velocity of the bit (down; the "
          "bit model's rop)"),
    Range("velocity_hook", "m/s", -100.0, 100.0, 0.0, "hook velocity (down; used when "
          "hook = 1)"),
)
MOTOR = _table(  # the mud motor (physics.mud_motor, the MudMotor FMU, a preset's [motor])
    Range("displacement", "m3", 0.0, 1.0, 0.0126, "displacement per revolution (m3/rev; "
          "0.0126: 0.3 rev/gal, a 6.75 in motor)", lo_open=True),
    Range("torque_max", "N.m", 0.0, 1e6, 7500.0, "motor torque at the maximum differential "
          "pressure (the torque limit; <= displacement dp_max/(2 pi))", lo_open=True),
    Range("dp_max", "Pa", 0.0, 1e9, 4.5e6, "maximum differential pressure of the power section "
          "(the torque limit)", lo_open=True),
    Range("leakage", "m3/(s.Pa)", 0.0, 1e-3, 1.1e-9, "leakage past the seal lines per "
          "differential pressure (0: none)"),
    Range("rotor_inertia", "kg.m2", 0.0, 1e5, 5.0, "rotor inertia (with the drive shaft and "
          "the bearing mandrel)", lo_open=True),
    Range("motor_volume", "m3", 0.0, 100.0, 0.02, "volume of mud in the power section "
          "(its compressibility makes dp a state)", lo_open=True),
    Range("bulk_modulus", "Pa", 0.0, 1e11, 2e9, "bulk modulus of the mud", lo_open=True),
    Range("flow_rate", "m3/s", 0.0, 10.0, 0.025, "mud flow rate through the motor (0.025: "
          "400 gal/min)"),
    Range("omega_stator", "rad/s", -1e3, 1e3, 0.0, "stator speed (the string's bottom)"),
    Range("torque_load", "N.m", -1e9, 1e9, 0.0, "torque the bit takes from the rotor"),
    Range("omega_rotor_init", "rad/s", -1e3, 1e3, 0.0, "initial rotor speed"),
    Range("dp_init", "Pa", -1e10, 1e10, 0.0, "initial differential pressure"),
)
