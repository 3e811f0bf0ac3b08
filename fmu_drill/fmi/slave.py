"""Shared pythonfmu base of the project's FMUs: declared variables, robust calls, deep state.

pythonfmu 0.7 (FMI-NOTES.md) turns a Python exception into fmi2Fatal, saves only registered
variables in an FMU state and writes a ModelStructure without dependencies or InitialUnknowns.
:class:`FmuSlave` therefore

* declares every variable once (:class:`Var`: causality, unit, start, description, direct
  dependencies of outputs on inputs) and writes units, ``Outputs`` dependencies and
  ``InitialUnknowns`` into the model description;
* never raises: a bad input, parameter or step is logged with its cause (status error) and the
  next ``fmi2DoStep`` returns fmi2Discard, so the host can still terminate and free the instance;
* snapshots the whole core (delay history included) in ``fmi2GetFMUstate`` and serialises it
  exactly (floats as IEEE bits) for ``fmi2SerializeFMUstate``.

Subclasses set ``VARIABLES`` and implement :meth:`_create`, :meth:`_step`, :meth:`_outputs` and
the four ``_core_*`` state hooks.
"""

from __future__ import annotations

import json
import math
import struct
import sys
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

# unit name -> exponents of the SI base units (kg, m, s, rad) for <UnitDefinitions>
UNITS = {
    "s": {"s": 1}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2}, "m/s2": {"m": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m.s": {"kg": 1, "m": 2, "s": -1}, "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
    "Hz": {"s": -1}, "1": {}, "1/s": {"s": -1}, "1/s2": {"s": -2}, "kg/s": {"kg": 1, "s": -1},
    "N.s/m": {"kg": 1, "s": -1}, "N/m": {"kg": 1, "s": -2},
    "N.m/m": {"kg": 1, "m": 1, "s": -2}, "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "N.s/rad": {"kg": 1, "m": 1, "s": -1, "rad": -1}, "rad/m": {"rad": 1, "m": -1},
    "rad/(m.s)": {"rad": 1, "m": -1, "s": -1}, "rad/(m.s2)": {"rad": 1, "m": -1, "s": -2},
    "m/rad": {"m": 1, "rad": -1}, "m/(rad.s)": {"m": 1, "rad": -1, "s": -1},
    "m/(rad.s2)": {"m": 1, "rad": -1, "s": -2},
}


@dataclass(frozen=True)
class Var:
    """One FMI variable.

    causality: 'parameter' (fixed), 'input' or 'output'; type: 'Real', 'Integer', 'Boolean';
    lo, hi: closed range of a parameter or input (checked, the cause is logged);
    depends: names of the inputs an output depends on directly (direct feedthrough).
    """

    name: str
    causality: str
    unit: str = ""
    start: float | int | bool | None = None
    description: str = ""
    type: str = "Real"
    lo: float = -math.inf
    hi: float = math.inf
    depends: tuple[str, ...] = ()



def ranged(r, causality: str, start=None, **kw) -> Var:
    """A Var whose unit, start, description and min/max come from row ``r`` of the one range
    table (:mod:`fmu_drill.ranges`); ``start`` overrides the table's default."""
    lo, hi = r.fmi_bounds()
    return Var(r.name, causality, "" if r.integer else r.unit,
               r.default if start is None else start, r.description,
               type="Integer" if r.integer else "Real", lo=lo, hi=hi, **kw)

# pythonfmu 0.7 drops a reference it does not own to the slave module's __dict__ at every
# instantiation (its class lookup); once the count reaches zero the dict is freed while the
# module still uses it, and the next instance in the process fails ("[ctor] findClass ...
# module has no attribute") or the host crashes. Each instance adds two references here.
_KEEP_ALIVE: list = []

_CAUS = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
         "output": Fmi2Causality.output}
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class FmuSlave(Fmi2Slave):
    """Base of the DrillBit and TopDrive slaves (see the module docstring)."""

    VARIABLES: tuple[Var, ...] = ()
    author = "fmu-drill"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        mod = sys.modules.get(type(self).__module__)
        if mod is not None:
            _KEEP_ALIVE.extend((vars(mod), vars(mod)))
        self._vals: list = []
        self._vr: dict[str, int] = {}
        self._inputs: list[int] = []
        self._bad_inputs: dict[int, str] = {}  # input vr -> why its current value is refused
        self._error: str | None = None
        self.core = None
        self.time = 0.0
        for v in self.VARIABLES:
            vr = len(self._vals)
            self._vr[v.name] = vr
            self._vals.append(self._default(v))
            kw = {"causality": _CAUS[v.causality], "description": v.description or None}
            if v.causality == "parameter":
                kw["variability"] = Fmi2Variability.fixed
            elif v.type != "Real":
                kw["variability"] = Fmi2Variability.discrete
            else:
                kw["variability"] = Fmi2Variability.continuous
            if v.causality == "output":
                kw["initial"] = Fmi2Initial.calculated
            else:
                kw["start"] = v.start
            self.register_variable(_TYPES[v.type](
                v.name, getter=(lambda vr=vr: self._vals[vr]),
                setter=(lambda x, vr=vr: self._store(vr, x)), **kw), nested=False)
            if v.causality == "input":
                self._inputs.append(vr)
        self._input_set = frozenset(self._inputs)
        big = 1.7976931348623157e308  # the bounds are made finite so that +-inf fails them
        self._input_ranges = {vr: (max(self.VARIABLES[vr].lo, -big),
                                   min(self.VARIABLES[vr].hi, big)) for vr in self._inputs}

    @staticmethod
    def _default(v: Var):
        if v.causality == "output":
            return False if v.type == "Boolean" else (0 if v.type == "Integer" else 0.0)
        return v.start

    # -- values ---------------------------------------------------------------------------
    def __getitem__(self, name: str):
        return self._vals[self._vr[name]]

    def _put(self, name: str, value) -> None:
        self._vals[self._vr[name]] = value

    def _store(self, vr: int, x) -> None:
        self._vals[vr] = x
        if vr in self._input_set:
            self._check_input(vr, x)

    def set_real(self, vrs, values):
        vals, ranges = self._vals, self._input_ranges
        for vr, x in zip(vrs, values, strict=False):
            vals[vr] = x
            r = ranges.get(vr)
            if r is not None:
                if r[0] <= x <= r[1]:  # fast path; NaN and +-inf fail (finite bounds)
                    if self._bad_inputs:
                        self._bad_inputs.pop(vr, None)
                else:
                    self._check_input(vr, x)

    def _check_input(self, vr: int, x) -> None:
        """Record (or clear) why an input value is refused; doStep reports it (fmi2Discard)."""
        v = self.VARIABLES[vr]
        if not math.isfinite(x):
            self._bad_inputs[vr] = f"input {v.name} = {x!r} is not finite"
        elif not v.lo <= x <= v.hi:
            self._bad_inputs[vr] = (f"input {v.name} = {x!r} is out of range [{v.lo:g}, "
                                    f"{v.hi:g}] {v.unit}")
        else:
            self._bad_inputs.pop(vr, None)

    def get_real(self, vrs):
        self._refresh(vrs)
        vals = self._vals
        return [vals[vr] for vr in vrs]

    def get_integer(self, vrs):
        return [int(self._vals[vr]) for vr in vrs]

    def get_boolean(self, vrs):
        return [bool(self._vals[vr]) for vr in vrs]

    set_integer = set_real
    set_boolean = set_real

    def _refresh(self, vrs) -> None:
        """Hook: compute lazily evaluated outputs among ``vrs`` (default: nothing)."""

    # -- errors ---------------------------------------------------------------------------
    def _fail(self, msg: str) -> bool:
        """Log ``msg`` with status error and make this doStep return fmi2Discard."""
        self.log(f"{self.modelName} '{self.instance_name}': {msg}", Fmi2Status.error)
        return False

    def check_parameters(self) -> str | None:
        """First out-of-range parameter as a message, else None."""
        for v in self.VARIABLES:
            if v.causality != "parameter" or v.type == "Boolean":
                continue
            x = self[v.name]
            if not isinstance(x, (int, float)) or not (
                    math.isfinite(x) and v.lo <= x <= v.hi):
                return (f"parameter {v.name} = {x!r} is out of range: it must be in "
                        f"[{v.lo:g}, {v.hi:g}] {v.unit}".rstrip())
        return None

    # -- FMI calls ------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = float(start_time)

    def exit_initialization_mode(self):
        self.core = None
        self._error = self.check_parameters()
        if self._error is None:
            try:
                self._create()
                self._outputs()
            except Exception as exc:  # noqa: BLE001 - report, never raise into the host
                self._error = f"cannot create the model: {type(exc).__name__}: {exc}"
                self.core = None
        if self._error:
            self._fail(self._error)

    def do_step(self, current_time, step_size):
        if self._error:
            return self._fail(self._error)
        if not (math.isfinite(step_size) and step_size > 0.0):
            return self._fail(f"communication step size {step_size!r} must be finite and > 0")
        if not math.isfinite(current_time) or abs(current_time - self.time) > 1e-9 * (
                1.0 + abs(self.time)):
            kind = "backwards" if current_time < self.time else "with a gap"
            return self._fail(f"doStep at t = {current_time!r} steps {kind}: the instance is "
                              f"at t = {self.time!r} (restore an FMU state to go back)")
        if self._bad_inputs:  # checked when set (set_real), reported here
            return self._fail(next(iter(self._bad_inputs.values())))
        try:
            msg = self._step(current_time + step_size)
        except Exception as exc:  # noqa: BLE001 - report, never raise into the host
            msg = f"step to t = {current_time + step_size!r} failed: {type(exc).__name__}: {exc}"
        if msg:
            return self._fail(msg)
        self.time = current_time + step_size
        self._outputs()
        return True

    def reset(self):
        self.core = None
        self._error = None

    # -- subclass hooks -------------------------------------------------------------------
    def _create(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _step(self, t_end: float) -> str | None:  # pragma: no cover - abstract
        """Advance the core to ``t_end``; return an error message or None."""
        raise NotImplementedError

    def _outputs(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _core_get_state(self):
        return self.core.get_state()

    def _core_set_state(self, s) -> None:
        self.core.set_state(s)

    def _core_to_bytes(self) -> bytes:
        return self.core.to_bytes()

    def _core_from_bytes(self, b: bytes) -> None:
        self.core.from_bytes(b)

    # -- FMU state: whole core, deep ----------------------------------------------------
    # pythonfmu calls the (de)serialisers on the class, so a state carries its owner, and a
    # deserialised state is kept as bytes until an instance restores it.
    def _get_fmu_state(self):
        core = None if self.core is None else self._core_get_state()
        return {"owner": self, "vals": list(self._vals), "time": self.time,
                "error": self._error, "core": core}

    def _set_fmu_state(self, state):
        if "bytes" in state:
            self._restore_bytes(state["bytes"])
            return
        self._vals = list(state["vals"])
        self.time = state["time"]
        self._error = state["error"]
        if state["core"] is not None:
            if self.core is None:
                self._create()
            self._core_set_state(state["core"])

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        if "bytes" in state:
            return state["bytes"]
        return state["owner"]._serialize(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        return {"bytes": bytes(data)}

    def _serialize(self, state) -> bytes:
        now = self._get_fmu_state()
        self._set_fmu_state(state)
        try:
            core = b"" if self.core is None else self._core_to_bytes()
            head = {"vals": [_pack(x) for x in self._vals], "time": _pack(self.time),
                    "error": self._error, "core": self.core is not None}
        finally:
            self._set_fmu_state(now)
        h = json.dumps(head).encode()
        return struct.pack("<Q", len(h)) + h + core

    def _restore_bytes(self, data: bytes) -> None:
        (n,) = struct.unpack("<Q", data[:8])
        head = json.loads(data[8:8 + n].decode())
        self._vals = [_unpack(x) for x in head["vals"]]
        self.time = _unpack(head["time"])
        self._error = head["error"]
        if head["core"]:
            if self.core is None:
                self._create()
            self._core_from_bytes(data[8 + n:])

    # -- model description ----------------------------------------------------------------
    def to_xml(self, model_options=None) -> Element:
        root = super().to_xml(model_options or {})
        units = sorted({v.unit for v in self.VARIABLES if v.unit})
        if units:
            ud = Element("UnitDefinitions")
            for u in units:
                su = SubElement(ud, "Unit", {"name": u})
                SubElement(su, "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})
            pos = list(root).index(root.find("CoSimulation")) + 1
            root.insert(pos, ud)
        mv = root.find("ModelVariables")
        for sv, v in zip(mv.findall("ScalarVariable"), self.VARIABLES, strict=True):
            if v.unit and v.type == "Real":
                sv.find("Real").set("unit", v.unit)
        ms = root.find("ModelStructure")
        for child in list(ms):
            ms.remove(child)
        index = {v.name: i + 1 for i, v in enumerate(self.VARIABLES)}
        outs = [v for v in self.VARIABLES if v.causality == "output"]
        if outs:
            node = SubElement(ms, "Outputs")
            for v in outs:
                deps = " ".join(str(index[d]) for d in v.depends)
                SubElement(node, "Unknown", {"index": str(index[v.name]),
                                             "dependencies": deps})
            node = SubElement(ms, "InitialUnknowns")
            for v in outs:
                deps = " ".join(str(index[d]) for d in v.depends)
                SubElement(node, "Unknown", {"index": str(index[v.name]),
                                             "dependencies": deps})
        return root


def _pack(x):
    """Exact JSON form of a value (floats as their IEEE bits in hex)."""
    if isinstance(x, float):
        return {"f": x.hex()}
    return x


def _unpack(x):
    if isinstance(x, dict) and "f" in x:
        return float.fromhex(x["f"])
    return x
