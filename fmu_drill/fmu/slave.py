"""Shared pythonfmu base of the project's FMUs: declared variables, robust calls, deep state.

pythonfmu 0.7 (FMI-NOTES.md) turns a Python exception into fmi2Fatal, saves only registered
variables in an FMU state and writes a ModelStructure without dependencies or InitialUnknowns.
:class:`FmuSlave` therefore

* declares every variable once (:class:`Var`: causality, unit, start, description, direct
  dependencies of outputs on inputs) and writes units, ``Outputs`` dependencies and
  ``InitialUnknowns`` into the model description;
* never raises into pythonfmu: every FMI call checks its arguments and the instance's state
  (a small FMI state machine: instantiated, initialization mode, step mode, terminated, error)
  and refuses a wrong call by logging why with status error; the call then has no effect, and
  the FMU's status guard (``fmi2_guard.c``, the FMU's binary in front of pythonfmu's) returns
  fmi2Error for it. A doStep that cannot be done because of an input value or a model failure
  is logged with status discard and returns fmi2Discard. See docs/fmi.md, "Errors";
* snapshots the whole core (delay history included) in ``fmi2GetFMUstate`` and serialises it
  exactly (floats as IEEE bits) for ``fmi2SerializeFMUstate``; a blob that is not a state of
  this FMU is refused, the instance unchanged.

Subclasses set ``VARIABLES`` and implement :meth:`_create`, :meth:`_step`, :meth:`_outputs` and
the four ``_core_*`` state hooks.
"""

from __future__ import annotations

import ctypes
import json
import math
import struct
import sys
from xml.etree.ElementTree import Element

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from .fastpath import (  # noqa: F401 (the layout shared with fmi2_guard.c, re-exported)
    C_MODE,
    C_NBAD,
    C_SIZE,
    FAST_ENV,
    FAST_VERSION,
    K_BOOLEAN,
    K_INPUT,
    K_INTEGER,
    K_LAZY,
    K_REAL,
    K_TYPE,
    STEP_FLUSH,
    attach_fast_path,
)
from .variables import UNITS, Var, describe, ranged  # noqa: F401 (re-exported)


# pythonfmu 0.7 drops a reference it does not own to the slave module's __dict__ at every
# instantiation (``Py_DECREF(PyModule_GetDict(...))`` in its class lookup); once the count
# reaches zero the dict is freed while the module still uses it, and the next instance in the
# process fails ("[ctor] findClass ... module has no attribute") or the host crashes. Each
# instance gives the dict one reference back (an integer, no memory kept per instance).
def _give_back_reference(obj) -> None:
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


# states of the FMI 2.0 co-simulation state machine (as named in the log messages)
INSTANTIATED = "instantiated"
INITIALIZATION = "initialization mode"
STEP = "step mode"
TERMINATED = "terminated"
ERROR = "error"
STATE_MAGIC = b"fmu-drill-state\x02"  # first bytes of a serialised state (format 2)
MODE_CODES = {INSTANTIATED: 0, INITIALIZATION: 1, STEP: 2, TERMINATED: 3, ERROR: 4}

_CAUS = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
         "output": Fmi2Causality.output}
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class FmuSlave(Fmi2Slave):
    """Base of the DrillBit and TopDrive slaves (see the module docstring)."""

    VARIABLES: tuple[Var, ...] = ()
    # outputs computed only when read (by _refresh): the status guard's fast path never serves
    # them, their reads go to the slave
    LAZY: tuple[str, ...] = ()
    author = "fmu-drill"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        mod = sys.modules.get(type(self).__module__)
        if mod is not None and kwargs.get("resources") is not None and kwargs.get(
                "logger") is not None:  # created by pythonfmu's C++ (not by the builder)
            _give_back_reference(vars(mod))
        n = len(self.VARIABLES)
        # every value as a double (Integer and Boolean exactly), shared with the status guard
        self._vals = np.zeros(n)
        self._mv = memoryview(self._vals)  # element access: Python floats, ~2x faster
        lazy = frozenset(self.LAZY)
        self._kind = np.array([K_TYPE[v.type] | (K_INPUT if v.causality == "input" else 0)
                               | (K_LAZY if v.name in lazy else 0) for v in self.VARIABLES],
                              dtype=np.intc)
        big = 1.7976931348623157e308  # the bounds are made finite so that +-inf fails them
        self._lo = np.array([max(v.lo, -big) for v in self.VARIABLES], dtype=float)
        self._hi = np.array([min(v.hi, big) for v in self.VARIABLES], dtype=float)
        self._ctl = np.zeros(C_SIZE, dtype=np.int64)  # mode, pending refused inputs, counters
        self._cast = tuple({"Real": float, "Integer": int, "Boolean": bool}[v.type]
                           for v in self.VARIABLES)
        self._vr: dict[str, int] = {}
        self._inputs: list[int] = []
        self._bad_inputs: dict[int, str] = {}  # input vr -> why its current value is refused
        self._mode = INSTANTIATED
        self._checked: set = set()  # (kind, vrs) known valid in the current mode
        self.core = None
        self.time = 0.0
        for vr, v in enumerate(self.VARIABLES):
            self._vr[v.name] = vr
            self._vals[vr] = self._default(v)
            kw = {"causality": _CAUS[v.causality], "description": v.description or None}
            if v.causality == "parameter":
                kw["variability"] = (Fmi2Variability.tunable if v.tunable
                                     else Fmi2Variability.fixed)
            elif v.type != "Real":
                kw["variability"] = Fmi2Variability.discrete
            else:
                kw["variability"] = Fmi2Variability.continuous
            if v.causality == "output":
                kw["initial"] = Fmi2Initial.calculated
            else:
                kw["start"] = v.start
            self.register_variable(_TYPES[v.type](
                v.name, getter=(lambda vr=vr: self._cast[vr](self._vals[vr])),
                setter=(lambda x, vr=vr: self._store(vr, x)), **kw), nested=False)
            if v.causality == "input":
                self._inputs.append(vr)
        self._input_set = frozenset(self._inputs)
        self._tunable = frozenset(vr for vr, v in enumerate(self.VARIABLES) if v.tunable)
        self._input_ranges = {vr: (float(self._lo[vr]), float(self._hi[vr]))
                              for vr in self._inputs}
        resources = kwargs.get("resources")
        self.fast_path = bool(resources is not None and kwargs.get("logger") is not None
                              and attach_fast_path(self, resources, FmuSlave))

    @staticmethod
    def _default(v: Var):
        if v.causality == "output" or v.start is None:
            return 0.0
        return v.start

    # -- values ---------------------------------------------------------------------------
    def __getitem__(self, name: str):
        vr = self._vr[name]
        return self._cast[vr](self._vals[vr])

    def _values(self) -> list:
        """Every value as a Python object of its type (float, int, bool)."""
        return [c(x) for c, x in zip(self._cast, self._vals.tolist(), strict=True)]

    def _put(self, name: str, value) -> None:
        self._vals[self._vr[name]] = value

    def _store(self, vr: int, x) -> None:
        self._vals[vr] = x
        if vr in self._input_set:
            self._check_input(vr, x)

    def _set_mode(self, mode: str) -> None:
        self._mode = mode
        self._ctl[C_MODE] = MODE_CODES[mode]
        self._checked.clear()

    def _sync_bad(self) -> None:
        """Tell the guard whether a refused input is pending (its fast path then stops)."""
        self._ctl[C_NBAD] = len(self._bad_inputs)

    def _invalid(self, vrs, kind: str, setting: bool) -> str | None:
        """Why ``vrs`` cannot be read (or set) as ``kind`` now, or None (cached per mode)."""
        key = (kind, setting, tuple(vrs))
        if key in self._checked:
            return None
        call = f"fmi2{'Set' if setting else 'Get'}{kind}"
        if setting and self._mode in (TERMINATED, ERROR):
            return f"{call} called in state {self._mode}: values can only be read now"
        n = len(self.VARIABLES)
        for vr in vrs:
            if not 0 <= vr < n:  # pythonfmu passes value references as C int: 2**32 - 1 is -1
                return (f"{call}: unknown value reference {vr & 0xFFFFFFFF} (this FMU has "
                        f"0..{n - 1})")
            v = self.VARIABLES[vr]
            if v.type != kind:
                return f"{call}: {v.name} (value reference {vr}) is {v.type}, not {kind}"
            if setting and v.causality == "output":
                return f"{call}: {v.name} is an output and cannot be set"
            if (setting and v.causality == "parameter" and not v.tunable
                    and self._mode not in (INSTANTIATED, INITIALIZATION)):
                return (f"{call}: parameter {v.name} is fixed: it can be set only before "
                        f"fmi2ExitInitializationMode (state: {self._mode}); the value is "
                        f"unchanged")
        self._checked.add(key)
        return None

    def _tunable_out_of_range(self, vrs, values, kind: str) -> str | None:
        """Why a tunable parameter's new value is refused in step mode (its range), or None
        (in initialization the parameters are checked together when it ends)."""
        if self._mode != STEP or not self._tunable:
            return None
        for vr, x in zip(vrs, values, strict=False):
            if vr in self._tunable and not (self._lo[vr] <= x <= self._hi[vr]):
                v = self.VARIABLES[vr]
                return (f"fmi2Set{kind}: {v.name} = {x!r} is out of its range "
                        f"[{v.lo:g}, {v.hi:g}]; the value is unchanged")
        return None

    def _set(self, vrs, values, kind: str) -> None:
        why = self._invalid(vrs, kind, True) or self._tunable_out_of_range(vrs, values, kind)
        if why:
            self._refuse(why)
            return
        vals, ranges = self._vals, self._input_ranges
        for vr, x in zip(vrs, values, strict=False):
            vals[vr] = x
            r = ranges.get(vr)
            if r is not None:
                if r[0] <= x <= r[1]:  # fast path; NaN and +-inf fail (finite bounds)
                    if self._bad_inputs:
                        self._bad_inputs.pop(vr, None)
                        self._sync_bad()
                else:
                    self._check_input(vr, x)

    def set_real(self, vrs, values):
        try:
            self._set(vrs, values, "Real")
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu (fmi2Fatal)
            self._internal("fmi2SetReal", exc)

    def set_integer(self, vrs, values):
        try:
            self._set(vrs, values, "Integer")
        except Exception as exc:  # noqa: BLE001
            self._internal("fmi2SetInteger", exc)

    def set_boolean(self, vrs, values):
        try:
            self._set(vrs, values, "Boolean")
        except Exception as exc:  # noqa: BLE001
            self._internal("fmi2SetBoolean", exc)

    def set_string(self, vrs, values):
        self._refuse("fmi2SetString: this FMU has no String variables")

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
        self._sync_bad()

    def _get(self, vrs, kind: str, cast, bad):
        """Values of ``vrs``; a wrong request is logged (fmi2Error) and gives ``bad`` values.

        pythonfmu's C++ reads exactly len(vrs) items from the list returned, so a list of that
        length is always returned.
        """
        try:
            why = self._invalid(vrs, kind, False)
            if why:
                self._refuse(why)
                return [bad] * len(vrs)
            self._refresh(vrs)
            vals = self._vals
            if cast is None:
                return [float(vals[vr]) for vr in vrs]
            return [cast(vals[vr]) for vr in vrs]
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu (fmi2Fatal)
            self._internal(f"fmi2Get{kind}", exc, keep_mode=True)
            return [bad] * len(vrs)

    def get_real(self, vrs):
        return self._get(vrs, "Real", None, math.nan)

    def get_integer(self, vrs):
        return self._get(vrs, "Integer", int, 0)

    def get_boolean(self, vrs):
        return self._get(vrs, "Boolean", bool, False)

    def get_string(self, vrs):
        self._refuse("fmi2GetString: this FMU has no String variables")
        return [""] * len(vrs)

    def _refresh(self, vrs) -> None:
        """Hook: compute lazily evaluated outputs among ``vrs`` (default: nothing). Every
        output computed here must be named in ``LAZY``: the status guard serves the reads of
        the others from the value array without calling the slave (tests/test_fmu_fastpath.py
        compares every output of both paths)."""

    # -- errors ---------------------------------------------------------------------------
    def _say(self, msg: str, status: Fmi2Status) -> None:
        self.log(f"{self.modelName} '{self.instance_name}': {msg}", status)

    def _refuse(self, msg: str) -> bool:
        """Refuse the current call: log ``msg`` with status error (the call returns fmi2Error,
        and has no effect). Returns False (for doStep)."""
        self._say(msg, Fmi2Status.error)
        return False

    def _fail(self, msg: str) -> bool:
        """Log ``msg`` with status discard: this doStep returns fmi2Discard."""
        self._say(msg, Fmi2Status.discard)
        return False

    def _internal(self, call: str, exc: BaseException, keep_mode: bool = False) -> bool:
        """An unexpected exception in ``call``: logged (fmi2Error), the instance goes to the
        error state (only reading values, fmi2SetFMUstate, fmi2Reset, fmi2Terminate and
        fmi2FreeInstance are then accepted), unless ``keep_mode``."""
        if not keep_mode:
            self._set_mode(ERROR)
        return self._refuse(f"{call} failed: {type(exc).__name__}: {exc}")

    def _wrong_state(self, call: str, allowed: str) -> bool:
        return self._refuse(f"{call} called in state {self._mode}; it is allowed only {allowed}")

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
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if self._mode != INSTANTIATED:
            self._wrong_state("fmi2SetupExperiment", "after fmi2Instantiate")
            return
        if not math.isfinite(start_time):
            self._refuse(f"fmi2SetupExperiment: start time {start_time!r} is not finite")
            return
        self.time = float(start_time)

    def enter_initialization_mode(self):
        if self._mode != INSTANTIATED:
            self._wrong_state("fmi2EnterInitializationMode", "once, after fmi2Instantiate "
                              "(and fmi2SetupExperiment)")
            return
        self._set_mode(INITIALIZATION)

    def exit_initialization_mode(self):
        if self._mode != INITIALIZATION:
            self._wrong_state("fmi2ExitInitializationMode",
                              "in initialization mode (after fmi2EnterInitializationMode)")
            return
        why = self.check_parameters()
        if why is None:
            try:
                self._create()
                self._outputs()
            except Exception as exc:  # noqa: BLE001 - report, never raise into the host
                why = f"cannot create the model: {type(exc).__name__}: {exc}"
        if why:
            self.core = None  # still in initialization mode: correct the parameters, retry
            self._refuse(f"fmi2ExitInitializationMode refused: {why}")
            return
        self._set_mode(STEP)

    def do_step(self, current_time, step_size):
        if self._mode != STEP:
            return self._wrong_state("fmi2DoStep", "in step mode (after "
                                     "fmi2ExitInitializationMode, before fmi2Terminate)")
        if not 0.0 < step_size < math.inf:  # NaN fails too
            return self._refuse(f"fmi2DoStep: communication step size {step_size!r} must be "
                                "finite and > 0")
        t = self.time
        if not abs(current_time - t) <= 1e-9 * (1.0 + abs(t)):  # NaN and +-inf fail too
            kind = "backwards" if current_time < t else "with a gap"
            return self._refuse(f"fmi2DoStep at t = {current_time!r} steps {kind}: the instance "
                                f"is at t = {t!r} (restore an FMU state to go back)")
        if self._bad_inputs:  # checked when set (set_real), reported here
            return self._fail(next(iter(self._bad_inputs.values())))
        return self._advance(current_time, step_size)

    def _advance(self, current_time, step_size) -> bool:
        """The step of an accepted fmi2DoStep (the checks of :meth:`do_step` passed)."""
        t_end = current_time + step_size
        try:
            msg = self._step(t_end)
        except Exception as exc:  # noqa: BLE001 - report, never raise into the host
            msg = f"step to t = {t_end!r} failed: {type(exc).__name__}: {exc}"
        if msg:
            return self._fail(msg)
        self.time = t_end
        try:
            self._outputs()
        except Exception as exc:  # noqa: BLE001
            return self._internal("fmi2DoStep (outputs)", exc)
        return True

    def _fast_do_step(self, current_time, step_size) -> int:
        """fmi2DoStep called by the status guard directly (not through pythonfmu's wrapper):
        -1 without any effect for a call :meth:`do_step` would refuse or report (the guard
        then calls it through pythonfmu), else do_step's status (0 fmi2OK, 2 fmi2Discard),
        plus STEP_FLUSH when messages were logged (the guard delivers them in this call)."""
        try:
            t = self.time
            if (self._mode != STEP or not 0.0 < step_size < math.inf or self._bad_inputs
                    or not abs(current_time - t) <= 1e-9 * (1.0 + abs(t))):
                return -1  # the same checks as do_step's, which refuses it with its message
            ok = self._advance(current_time, step_size)
        except BaseException as exc:  # noqa: BLE001 - a ctypes callback must not raise
            try:
                self._internal("fmi2DoStep", exc)
            except BaseException:  # noqa: BLE001, S110
                pass
            ok = False
        st = 0 if ok else 2
        return st | STEP_FLUSH if self.log_queue else st

    def terminate(self):
        self._set_mode(TERMINATED)  # allowed in every state: it only ends the run

    def reset(self):
        # pythonfmu 0.7 implements fmi2Reset by creating a new slave object; kept for others
        self.core = None
        self._bad_inputs.clear()
        self._sync_bad()
        self._set_mode(INSTANTIATED)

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
        try:
            core = None if self.core is None else self._core_get_state()
        except Exception as exc:  # noqa: BLE001
            self._internal("fmi2GetFMUstate", exc, keep_mode=True)
            core = None
        return {"owner": self, "model": self.modelName, "vals": self._vals.copy(),
                "time": self.time, "mode": self._mode, "bad": dict(self._bad_inputs),
                "core": core}

    def _set_fmu_state(self, state):
        try:
            why = self._restore(state)
        except Exception as exc:  # noqa: BLE001 - never raise into pythonfmu (fmi2Fatal)
            why = f"{type(exc).__name__}: {exc}"
        if why:
            self._refuse(f"fmi2SetFMUstate refused: {why}; the instance is unchanged")

    def _restore(self, state) -> str | None:
        """Apply ``state`` (in memory or deserialised bytes) atomically; or say why not."""
        if not isinstance(state, dict):
            return f"not an FMU state of {self.modelName} ({type(state).__name__})"
        if "bytes" in state:
            parsed = self._parse_bytes(state["bytes"])
            if isinstance(parsed, str):
                return parsed
        else:
            if state.get("model") != self.modelName or len(state.get("vals", ())) != len(
                    self._vals):
                return (f"a state of {state.get('model')!r}, not of {self.modelName} (states "
                        f"of one FMU cannot be given to another)")
            parsed = state
        before = self._get_fmu_state()
        try:
            self._apply(parsed)
        except Exception as exc:  # noqa: BLE001 - undo, then report
            self._apply(before)
            return f"the state does not fit this instance ({type(exc).__name__}: {exc})"
        return None

    def _apply(self, st: dict) -> None:
        self._vals[:] = st["vals"]  # in place: the status guard holds the array's address
        self.time = st["time"]
        self._bad_inputs = dict(st["bad"])
        self._sync_bad()
        self._set_mode(st["mode"])
        if st.get("core_bytes") is not None:
            if self.core is None:
                self._create()
            self._core_from_bytes(st["core_bytes"])
        elif st["core"] is not None:
            if self.core is None:
                self._create()
            self._core_set_state(st["core"])
        else:
            self.core = None

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        if "bytes" in state:
            return state["bytes"]
        return state["owner"]._serialize(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        # pythonfmu calls this on the class: no instance to report to, so the bytes are
        # checked when an instance restores them (fmi2SetFMUstate)
        return {"bytes": bytes(data)}

    def _serialize(self, state) -> bytes:
        now = self._get_fmu_state()
        self._apply(state)
        try:
            core = b"" if self.core is None else self._core_to_bytes()
            head = {"model": self.modelName, "vals": [_pack(x) for x in self._values()],
                    "time": _pack(self.time), "mode": self._mode,
                    "bad": [[k, v] for k, v in self._bad_inputs.items()],
                    "core": self.core is not None}
        finally:
            self._apply(now)
        h = json.dumps(head).encode()
        return STATE_MAGIC + struct.pack("<Q", len(h)) + h + core

    def _parse_bytes(self, data: bytes) -> dict | str:
        """The state in ``data`` (ready for :meth:`_apply`), or why it is not one of ours."""
        m = len(STATE_MAGIC)
        if len(data) < m + 8 or data[:m] != STATE_MAGIC:
            return (f"{len(data)} bytes that are not a serialised fmu-drill FMU state "
                    f"(they must start with {STATE_MAGIC!r})")
        (n,) = struct.unpack("<Q", data[m:m + 8])
        if n > len(data) - m - 8:
            return f"truncated state: header of {n} bytes in {len(data)} bytes"
        try:
            head = json.loads(data[m + 8:m + 8 + n].decode())
            model = head["model"]
            vals = [_unpack(x) for x in head["vals"]]
            st = {"vals": vals, "time": _unpack(head["time"]), "mode": head["mode"],
                  "bad": {int(k): str(v) for k, v in head["bad"]}, "core": None,
                  "core_bytes": data[m + 8 + n:] if head["core"] else None}
        except (ValueError, KeyError, TypeError) as exc:
            return f"corrupt state header ({type(exc).__name__}: {exc})"
        if model != self.modelName or len(vals) != len(self._vals):
            return (f"a state of {model!r} with {len(vals)} variables, not of {self.modelName} "
                    f"({len(self._vals)} variables)")
        if st["mode"] not in (INSTANTIATED, INITIALIZATION, STEP, TERMINATED, ERROR):
            return f"corrupt state header (mode {st['mode']!r})"
        return st

    # -- model description ----------------------------------------------------------------
    def to_xml(self, model_options=None) -> Element:
        return describe(super().to_xml(model_options or {}), self.VARIABLES)


def _pack(x):
    """Exact JSON form of a value (floats as their IEEE bits in hex)."""
    if isinstance(x, float):
        return {"f": x.hex()}
    return x


def _unpack(x):
    if isinstance(x, dict) and "f" in x:
        return float.fromhex(x["f"])
    return x
