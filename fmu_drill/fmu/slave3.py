"""FMI 3.0 co-simulation behind pythonfmu3: the FMI 2.0 slaves' behaviour, unchanged.

:func:`fmi3_slave` turns an FMI 2.0 slave class of this package (a :class:`.slave.FmuSlave`:
``TopDriveSlave``, ``DrillBitSlave`` or a law's, ``DrillStringSlave``) into a pythonfmu3
``Fmi3Slave`` class. Each FMI 3.0 instance holds one instance of that FMI 2.0 slave class
(without pythonfmu's C++ around it) and forwards every call to it: the same parameter
checks, the same cores (``TopDrive``, ``DrillBitModel``, ``DrillStringModel``), the same
steps, outputs and FMU states, so there is one definition of each equation and of each
refusal. What this module adds is the FMI 3.0 side:

* the variables: each ``Var`` row of the slave as ``Float64`` (Real), ``Int32`` (Integer) or
  ``Boolean``, with the same value reference, name, causality, unit, start, min/max and
  direct dependencies (FMI 3.0 ``ModelStructure``: ``Output`` and ``InitialUnknown`` with
  ``dependencies`` as value references), then the independent variable ``time`` [s];
* DrillString's profiles along the measured depth (``PROFILES``): float64 arrays of
  ``profile_points`` values (a structural parameter, UInt64), see :func:`profiles`;
* status: a call the FMI 2.0 slave refuses is logged as before (its message, with the FMI 2.0
  call and type names replaced by the FMI 3.0 ones, e.g. ``fmi3GetFloat64``); ``fmi3DoStep``
  returns the worst status logged during it (fmi3Error for a wrong call, fmi3Discard for a
  step that cannot be done). pythonfmu3's C++ layer returns fmi3OK from every other call
  unless Python raises (then fmi3Fatal, and the instance is unusable), so nothing here ever
  raises into it: those calls return fmi3OK with the refusal logged at status error
  (docs/fmi.md, "FMI 3.0").
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3Status, Fmi3StepResult
from pythonfmu3 import Fmi3Variability as V3
from pythonfmu3.unit import Unit
from pythonfmu3.variables import Boolean, Dimension, Float64, Int32, UInt64

from .slave import INSTANTIATED, FmuSlave
from .variables import base_units

# FMI 2.0 names in the slave's messages -> FMI 3.0 names (first match first)
RENAMES = (("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
           ("fmi2GetReal", "fmi3GetFloat64"), ("fmi2SetReal", "fmi3SetFloat64"),
           ("fmi2GetInteger", "fmi3GetInt32"), ("fmi2SetInteger", "fmi3SetInt32"),
           ("fmi2GetFMUstate", "fmi3GetFMUState"), ("fmi2SetFMUstate", "fmi3SetFMUState"),
           ("fmi2", "fmi3"), ("is Real, not", "is Float64, not"),
           ("is Integer, not", "is Int32, not"), ("not Real", "not Float64"),
           ("not Integer", "not Int32"))
_CAUS = {"parameter": Fmi3Causality.parameter, "input": Fmi3Causality.input,
         "output": Fmi3Causality.output}
_TYPE3 = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}
_KIND3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_CAST = {"Real": None, "Integer": int, "Boolean": bool}  # FmuSlave._get's casts
_SETTER = {"Real": "set_real", "Integer": "set_integer", "Boolean": "set_boolean"}
_STEP_OK = Fmi3StepResult(status=Fmi3Status.ok)

# DrillString's profiles: (name, unit, description); the family and quantity in profiles()
PROFILE_POINTS = ("profile_points", 2, 100_000, 50)  # name, min, max, start
PROFILES = (("profile_md", "m", "measured depth of each profile point (0 at the surface, the "
             "string's discretised length at the bottom)"),
            ("torque_profile", "N.m", "torsional wave torque along md (positive: the torque "
             "the drive applies)"),
            ("omega_profile", "rad/s", "angular velocity along md"),
            ("axial_force_profile", "N", "axial wave force along md (compression positive: "
             "the dynamic force about the static tension; hook_load = the static hook load "
             "minus its top value)"),
            ("axial_velocity_profile", "m/s", "axial velocity along md (down positive)"))


def _renamed(msg: str) -> str:
    for a, b in RENAMES:
        msg = msg.replace(a, b)
    return msg


def profiles(core, points: int) -> list[np.ndarray]:
    """The string's profiles at ``points`` measured depths from 0 to the discretised length
    (linear interpolation between cell centres, the end cells' values beyond them): md, torque,
    angular velocity (torsional family), axial force and velocity (axial family); the
    ``StringModel.profile`` of each family, one definition."""
    tor, ax = core.torsion, core.axial
    length = float(tor.face_positions[-1]) if tor.n else 0.0
    md = np.linspace(0.0, length, points)
    out = [md]
    for m in (tor, ax):
        if m.n == 0:
            out += [np.zeros(points), np.zeros(points)]
            continue
        p = m.profile()
        out += [np.interp(md, p["x"], p["torque"]), np.interp(md, p["x"], p["omega"])]
    return [out[0], out[1], out[2], out[3], out[4]]


class Fmi3Adapter(Fmi3Slave):
    """pythonfmu3 slave forwarding to one instance of the FMI 2.0 slave class ``SLAVE``."""

    SLAVE: type = FmuSlave
    WITH_PROFILES = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        inner = self.SLAVE(instance_name=kwargs["instance_name"])  # no C++ around it
        inner.modelName = self.modelName
        inner.log = self._relay
        self.inner = inner
        self.author, self.license = FmuSlave.author, FmuSlave.license
        self.description = getattr(type(inner), "description", None)
        self._worst = 0
        self._scalar: set[tuple] = set()  # value-reference tuples of the slave's scalars only
        variables = inner.VARIABLES
        self._n = n = len(variables)
        units = sorted({v.unit for v in variables if v.unit} | {"s"}  # "s": time
                       | ({u for _, u, _ in PROFILES} if self.WITH_PROFILES else set()))
        self.register_units([Unit(u, **(base_units(u) or {})) for u in units])
        for vr, v in enumerate(variables):
            self.register_variable(self._variable(vr, v), nested=False)
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=V3.continuous, description="time",
                                       unit="s", getter=lambda: inner.time,
                                       setter=lambda x: None), nested=False)
        self._vr_time = n
        self._profiles: list | None = None
        self._points = PROFILE_POINTS[3]
        self._arrays: dict[int, int] = {}  # value reference -> index in profiles()
        if self.WITH_PROFILES:
            self._vr_points = n + 1
            name, _, _, _ = PROFILE_POINTS
            self.register_variable(UInt64(
                name, causality=Fmi3Causality.structuralParameter, variability=V3.fixed,
                start=self._points, description="number of points of the profiles along md "
                "(set before fmi3ExitInitializationMode)",
                getter=lambda: ctypes.c_uint64(self._points), setter=lambda x: None),
                nested=False)
            dim = [Dimension(valueReference=str(self._vr_points))]
            for k, (pname, unit, doc) in enumerate(PROFILES):
                self._arrays[n + 2 + k] = k
                self.register_variable(Float64(
                    pname, causality=Fmi3Causality.output, variability=V3.continuous,
                    initial=Fmi3Initial.calculated, description=doc, unit=unit,
                    dimensions=dim, getter=lambda: [], setter=lambda x: None), nested=False)

    def _variable(self, vr: int, v):
        inner = self.inner
        kw = {"causality": _CAUS[v.causality], "description": v.description or None,
              "getter": lambda: inner._values()[vr], "setter": lambda x: None}
        if v.causality == "parameter":
            kw["variability"] = V3.tunable if v.tunable else V3.fixed
        elif v.type == "Real":
            kw["variability"] = V3.continuous
        else:
            kw["variability"] = V3.discrete
        if v.causality == "output":
            kw["initial"] = Fmi3Initial.calculated
        if v.type == "Real" and v.unit:
            kw["unit"] = v.unit
        return _TYPE3[v.type](v.name, **kw)

    # -- messages -------------------------------------------------------------------------
    def _relay(self, msg, status=Fmi3Status.ok, category=None, debug=None):
        """The FMI 2.0 slave's log(): its messages with FMI 3.0 names, the worst status kept
        (for fmi3DoStep)."""
        s = int(status)
        self._worst = max(self._worst, s)
        self.log(_renamed(str(msg)), Fmi3Status(s))

    def _refuse(self, msg: str) -> None:
        self._relay(f"{self.modelName} '{self.instance_name}': {msg}", Fmi3Status.error)

    def _internal(self, call: str, exc: BaseException) -> None:
        self._refuse(f"{call} failed: {type(exc).__name__}: {exc}")

    # -- values ---------------------------------------------------------------------------
    def _all_scalar(self, key: tuple) -> bool:
        """Whether every reference of ``key`` is one of the slave's (remembered if so: a host
        asks for the same references at every step)."""
        n = self._n
        if all(0 <= vr < n for vr in key):
            if len(self._scalar) < 1024:
                self._scalar.add(key)
            return True
        return False

    def _size(self, vr: int) -> int:
        return self._points if vr in self._arrays else 1

    def _get3(self, vrs, kind: str, bad):
        """Values of ``vrs`` of FMI 2.0 type ``kind``; always as many as the host expects (the
        C++ layer reads that many from the list): ``bad`` where a request is refused."""
        try:
            key = tuple(vrs)
            if key in self._scalar or self._all_scalar(key):
                return self.inner._get(vrs, kind, _CAST[kind], bad)
            out: list = []
            self._profiles = None  # computed once per request (all five together)
            for vr in vrs:
                out += self._get_extra(vr, kind, bad)
            self._profiles = None
            return out
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu3 (fmi3Fatal)
            self._internal(f"fmi3Get{_KIND3[kind]}", exc)
            return [bad] * sum(self._size(vr) for vr in vrs)

    def _get_extra(self, vr: int, kind: str, bad) -> list:
        """One value reference of a mixed request (scalars of the slave, time, profiles)."""
        call = f"fmi3Get{_KIND3[kind]}"
        if 0 <= vr < self._n:
            return self.inner._get([vr], kind, _CAST[kind], bad)
        if kind == "Real" and vr == self._vr_time:
            return [float(self.inner.time)]
        if kind == "Real" and vr in self._arrays:
            core = self.inner.core
            if core is None:
                self._refuse(f"{call}: the profiles exist after fmi3ExitInitializationMode")
                return [bad] * self._points
            if self._profiles is None:
                self._profiles = profiles(core, self._points)
            return self._profiles[self._arrays[vr]].tolist()
        self._refuse(self._unknown(call, vr, kind))
        return [bad] * self._size(vr)

    def _unknown(self, call: str, vr: int, kind: str) -> str:
        var = self.vars.get(vr)
        if var is None:
            return (f"{call}: unknown value reference {vr & 0xFFFFFFFF} (this FMU has "
                    f"0..{len(self.vars) - 1})")
        return f"{call}: {var.name} (value reference {vr}) is not {_KIND3[kind]}"

    def _set3(self, vrs, values, kind: str) -> None:
        try:
            key = tuple(vrs)
            if key in self._scalar or self._all_scalar(key):
                getattr(self.inner, _SETTER[kind])(vrs, values)
                return
            call = f"fmi3Set{_KIND3[kind]}"
            bad = next(vr for vr in vrs if not 0 <= vr < self._n)
            if bad == self._vr_time or bad in self._arrays:
                what = "the independent variable" if bad == self._vr_time else "an output"
                self._refuse(f"{call}: {self.vars[bad].name} is not settable ({what})")
            else:
                self._refuse(self._unknown(call, bad, kind))
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu3
            self._internal(f"fmi3Set{_KIND3[kind]}", exc)

    def get_float64(self, vrs):
        return self._get3(vrs, "Real", math.nan)

    def get_int32(self, vrs):
        return self._get3(vrs, "Integer", 0)

    def get_boolean(self, vrs):
        return self._get3(vrs, "Boolean", False)

    def set_float64(self, vrs, values):
        if tuple(vrs) in self._scalar:  # the common case, straight to the slave
            self.inner.set_real(vrs, values)
            return
        self._set3(vrs, values, "Real")

    def set_int32(self, vrs, values):
        self._set3(vrs, values, "Integer")

    def set_boolean(self, vrs, values):
        self._set3(vrs, values, "Boolean")

    def get_uint64(self, vrs):
        out = []
        for vr in vrs:
            if self.WITH_PROFILES and vr == self._vr_points:
                out.append(ctypes.c_uint64(self._points))
            else:
                self._refuse(self._unknown("fmi3GetUInt64", vr, "UInt64"))
                out.append(ctypes.c_uint64(0))
        return out

    def set_uint64(self, vrs, values):
        try:
            for vr, x in zip(vrs, values, strict=False):
                self._set_points(vr, int(x))
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu3
            self._internal("fmi3SetUInt64", exc)

    def _set_points(self, vr: int, x: int) -> None:
        if not (self.WITH_PROFILES and vr == self._vr_points):
            self._refuse(self._unknown("fmi3SetUInt64", vr, "UInt64"))
            return
        name, lo, hi, _ = PROFILE_POINTS
        if self.inner._mode != INSTANTIATED:
            self._refuse(f"fmi3SetUInt64: structural parameter {name} can be set only before "
                         f"fmi3EnterInitializationMode (state: {self.inner._mode}); unchanged")
        elif not lo <= x <= hi:
            self._refuse(f"fmi3SetUInt64: parameter {name} = {x} is out of range: it must be "
                         f"in [{lo}, {hi}]; unchanged")
        else:
            self._points = x

    def get_string(self, vrs):
        self.inner.get_string(vrs)
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        self.inner.set_string(vrs, values)

    # -- FMI calls ------------------------------------------------------------------------
    def setup_experiment(self, start_time):
        self._call("fmi3EnterInitializationMode", self.inner.setup_experiment, start_time)

    def enter_initialization_mode(self):
        self._call("fmi3EnterInitializationMode", self.inner.enter_initialization_mode)

    def exit_initialization_mode(self):
        self._call("fmi3ExitInitializationMode", self.inner.exit_initialization_mode)

    def terminate(self):
        self._call("fmi3Terminate", self.inner.terminate)

    def _call(self, name: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu3
            self._internal(name, exc)
            return None

    def do_step(self, current_time, step_size):
        self._worst = 0
        try:
            if self.inner.do_step(current_time, step_size):
                return _STEP_OK
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu3
            self._internal("fmi3DoStep", exc)
        return Fmi3StepResult(status=Fmi3Status(max(self._worst, int(Fmi3Status.discard))))

    # -- FMU state: the FMI 2.0 slave's (deep, exact) -----------------------------------
    def _get_fmu_state(self):
        return self._call("fmi3GetFMUState", self.inner._get_fmu_state)

    def _set_fmu_state(self, state):
        self._call("fmi3SetFMUState", self.inner._set_fmu_state, state)

    _fmu_state_to_bytes = staticmethod(FmuSlave._fmu_state_to_bytes)
    _fmu_state_from_bytes = staticmethod(FmuSlave._fmu_state_from_bytes)

    # -- model description ----------------------------------------------------------------
    def to_xml(self, model_options=None):
        return describe3(super().to_xml(model_options or {}), self.inner.VARIABLES,
                         self.vars)


def describe3(root, variables, registered):
    """pythonfmu3's model description completed from the slave's ``Var`` rows: min/max of
    parameters and inputs, and a ModelStructure whose Outputs and InitialUnknowns carry their
    direct dependencies (value references; the profiles have none: they are states)."""
    mv = root.find("ModelVariables")
    elems = list(mv)
    for el, v in zip(elems, variables, strict=False):
        if v.type in ("Real", "Integer") and v.causality in ("parameter", "input"):
            for key, bound in (("min", v.lo), ("max", v.hi)):
                if math.isfinite(bound):
                    el.set(key, str(int(bound)) if v.type == "Integer" else repr(float(bound)))
    for el in elems:
        if el.get("name") == PROFILE_POINTS[0]:
            el.set("min", str(PROFILE_POINTS[1]))
            el.set("max", str(PROFILE_POINTS[2]))
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    index = {v.name: vr for vr, v in enumerate(variables)}
    deps = {index[v.name]: " ".join(str(index[d]) for d in v.depends)
            for v in variables if v.causality == "output"}
    outs = [vr for vr, var in registered.items() if var.causality == Fmi3Causality.output]
    from xml.etree.ElementTree import SubElement

    for tag in ("Output", "InitialUnknown"):
        for vr in outs:
            SubElement(ms, tag, {"valueReference": str(vr), "dependencies": deps.get(vr, "")})
    return root


def fmi3_slave(base: type, name: str | None = None) -> type:
    """The FMI 3.0 slave class of the FMI 2.0 slave class ``base`` (DrillString's with its
    profiles)."""
    profiles_on = base.__name__ == "DrillStringSlave"
    return type(name or f"{base.__name__}3", (Fmi3Adapter,),
                {"SLAVE": base, "WITH_PROFILES": profiles_on,
                 "__doc__": f"FMI 3.0 slave over {base.__name__} (fmu_drill.fmu.slave3)"})


__all__ = ["Fmi3Adapter", "fmi3_slave", "profiles", "describe3", "PROFILES", "PROFILE_POINTS"]
