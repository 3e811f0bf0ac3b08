"""What an SSP system means, checked before any FMU starts (:func:`check_system`).

* Every parameter names a variable of its FMU that takes a start value (not an output, the
  independent variable or a calculated parameter), and its value is of that variable's type,
  exactly: a Real takes a Real or an Integer (below 2^53), an Integer an Integer or an
  integral Real within 32 bits (an fmi2Integer; nothing wraps around), a Boolean only a
  Boolean, a String only a String; no NaN or infinity. Inside the variable's ``min``/``max``
  where the FMU declares them.
* Every connection goes from an output to an input of Real type, no input is driven by two
  connections, and no component feeds its own input (a loop that nothing between the two
  ends breaks: the master would hand the input the value of the step before).
* Every FMU archive declares no more than :func:`extract_limit` bytes (a zip bomb inside an
  FMU is refused before the master extracts it).

Each defect is one :class:`~fmu_drill.errors.ParameterError` naming the file, the element
and what is allowed.
"""

from __future__ import annotations

import math
import os
import zipfile

from ..errors import ParameterError
from ..ranges import fmt

INT32 = (-(2 ** 31), 2 ** 31 - 1)
EXACT_FLOAT = 2 ** 53
MAX_MEMBERS = 10_000  # entries of an archive


def extract_limit() -> int:
    """Bytes an SSP archive, or an FMU in it, may unpack to (``FMU_DRILL_SSP_LIMIT``,
    default 512 MiB: a system of a few FMUs is some MB)."""
    return int(float(os.environ.get("FMU_DRILL_SSP_LIMIT", 512 * 2 ** 20)))


def check_archive(z: zipfile.ZipFile, what: str, path) -> int:
    """The total size the members of ``z`` declare, refused above :func:`extract_limit` or
    with more than :data:`MAX_MEMBERS` members (before anything is unpacked)."""
    infos = z.infolist()
    if len(infos) > MAX_MEMBERS:
        raise _bad(path, f"{what} has {len(infos)} members; at most {MAX_MEMBERS}")
    total = sum(i.file_size for i in infos)
    if total > extract_limit():
        raise _bad(path, f"{what} unpacks to {total / 2 ** 20:.0f} MiB; at most "
                   f"{extract_limit() / 2 ** 20:.0f} MiB (FMU_DRILL_SSP_LIMIT)")
    return total


# FMI 3.0 types of the FMI 3.0 FMUs (fmu/slave3.py) -> the FMI 2.0 type an SSV value is checked as
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "UInt64": "Integer"}


def _bad(path, what: str) -> ParameterError:
    return ParameterError("--ssp", str(path), f"a valid SSP 1.0 system file ({what})")


def _bound(v, name: str):
    x = getattr(v, name, None)
    if x is None and getattr(v, "declaredType", None) is not None:
        x = getattr(v.declaredType, name, None)
    try:
        return None if x is None else float(x)
    except (TypeError, ValueError):
        return None


def check_value(label: str, v, kind: str, value) -> None:
    """The SSV value ``value`` of SSV type ``kind`` bound to the FMU variable ``v``."""
    want = FMI3_TYPES.get(v.type, v.type)  # an FMI 3.0 variable by its FMI 2.0 kind
    ok = {"Real": kind in ("Real", "Integer"),
          "Integer": kind in ("Integer", "Real"),
          "Enumeration": kind in ("Integer", "Enumeration"),
          "Boolean": kind == "Boolean",
          "String": kind == "String"}.get(want, False)
    if not ok:
        raise ParameterError(label, value, f"a {want} value (the variable is a {want}; the "
                             f"file gives a {kind})")
    if kind == "Real" and not math.isfinite(value):
        raise ParameterError(label, value, f"a finite {want}")
    if want in ("Integer", "Enumeration"):
        if kind == "Real" and not float(value).is_integer():
            raise ParameterError(label, value, "an integer (the variable is an Integer)")
        if not INT32[0] <= value <= INT32[1]:
            raise ParameterError(label, value, f"an integer in [{INT32[0]}, {INT32[1]}] (a "
                                 "32-bit fmi2Integer)")
    if want == "Real" and kind == "Integer" and abs(value) > EXACT_FLOAT:
        raise ParameterError(label, value, "a Real of at most 2^53 in magnitude as an "
                             "Integer (give it as a Real)")
    if want in ("Real", "Integer", "Enumeration"):
        lo, hi = _bound(v, "min"), _bound(v, "max")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            unit = f" {v.unit}" if getattr(v, "unit", None) else ""
            raise ParameterError(label, value, f"in [{fmt(lo) if lo is not None else '-inf'}, "
                                 f"{fmt(hi) if hi is not None else 'inf'}]{unit} (the FMU's "
                                 "min/max)")


def check_parameters(comp, variables: dict, model_name: str) -> None:
    for p, value in comp.start.items():
        v = variables.get(p)
        label = f"{comp.name}.{p}"
        if v is None:
            raise ParameterError(label, value, f"a variable of {model_name}")
        if v.causality in ("output", "independent", "calculatedParameter"):
            raise ParameterError(label, value, f"a parameter or input of {model_name} (it is "
                                 f"an {v.causality})")
        check_value(label, v, comp.kinds.get(p, "Real"), value)


def check_connections(connections, mds: dict) -> None:
    driven: dict[str, str] = {}
    for a, b in connections:
        for key, want in ((a, "output"), (b, "input")):
            inst, _, var = key.partition(".")
            if inst not in mds:
                raise ParameterError("connection", key, "'instance.variable' with instance "
                                     "in " + ", ".join(mds))
            v = mds[inst].get(var)
            if v is None:
                raise ParameterError("connection", key, f"a variable of {inst}")
            if v.causality != want:
                raise ParameterError("connection", key, f"an {want} of {inst} (it is "
                                     f"{v.causality})")
            if v.type not in ("Real", "Float64"):
                raise ParameterError("connection", key, "a Real (FMI 3.0: Float64) variable")
        if a.partition(".")[0] == b.partition(".")[0]:
            raise ParameterError("connection", f"{a} -> {b}", "between two components (this "
                                 "one feeds its own input: a loop with nothing to break it, "
                                 "the master would hand the input last step's value)")
        if b in driven:
            raise ParameterError("connection", f"{a} -> {b}", f"the only one driving {b} (it "
                                 f"is driven by {driven[b]} too; an input takes one value)")
        driven[b] = a


def check_fmu_archive(comp, path) -> None:
    try:
        with zipfile.ZipFile(comp.path) as z:
            check_archive(z, f"the FMU of component {comp.name!r}", path)
    except zipfile.BadZipFile:
        pass  # read_model_description names what is wrong with it
    except OSError as exc:
        raise ParameterError(f"component {comp.name}", comp.path.name,
                             f"a readable FMU ({exc.strerror or exc})") from None
