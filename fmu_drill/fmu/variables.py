"""The FMU variables: one :class:`Var` row per variable (causality, unit, start, range, direct
dependencies), :func:`ranged` rows from the one range table, the SI units of the model
description (:data:`UNITS`) and :func:`describe`, which writes units, ``Outputs`` and
``InitialUnknowns`` into pythonfmu's model description. Used by :mod:`.slave`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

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
    "kg/m3": {"kg": 1, "m": -3},
}


def base_units(unit: str) -> dict | None:
    """The SI base-unit exponents of ``unit``: from :data:`UNITS`, or parsed from products
    and one quotient of known symbols with integer powers (``s/rad``, ``kg.m2/s``: a law
    plugin's units); None for an unknown symbol."""
    if unit in UNITS:
        return UNITS[unit]
    num, _, den = unit.partition("/")
    out: dict[str, int] = {}
    for part, sign in ((num, 1), (den.strip("()"), -1)):
        for token in filter(None, part.split(".")):
            sym = token.rstrip("0123456789")
            power = int(token[len(sym):] or 1)
            if sym not in UNITS or token == "1" and sign < 0:
                return None
            for k, e in UNITS[sym].items():
                out[k] = out.get(k, 0) + sign * power * e
    return {k: e for k, e in out.items() if e}


@dataclass(frozen=True)
class Var:
    """One FMI variable.

    causality: 'parameter' (fixed), 'input' or 'output'; type: 'Real', 'Integer', 'Boolean';
    lo, hi: closed range of a parameter or input (checked, the cause is logged);
    depends: names of the inputs an output depends on directly (direct feedthrough);
    tunable: a parameter that may be set in step mode (default: fixed, refused after
    initialization).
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
    tunable: bool = False



def ranged(r, causality: str, start=None, **kw) -> Var:
    """A Var whose unit, start, description and min/max come from row ``r`` of the one range
    table (:mod:`fmu_drill.ranges`); ``start`` overrides the table's default."""
    lo, hi = r.fmi_bounds()
    return Var(r.name, causality, "" if r.integer else r.unit,
               r.default if start is None else start, r.description,
               type="Integer" if r.integer else "Real", lo=lo, hi=hi, **kw)


def describe(root: Element, variables) -> Element:
    """pythonfmu's model description ``root`` completed from ``variables`` (the slave's
    :class:`Var` rows, in value-reference order): ``<UnitDefinitions>``, the unit of each
    Real, and a ModelStructure with the ``Outputs`` and ``InitialUnknowns`` and their direct
    dependencies (what ``fmpy validate`` asks for; pythonfmu 0.7 writes none)."""
    units = sorted({v.unit for v in variables if v.unit})
    if units:
        ud = Element("UnitDefinitions")
        for u in units:
            su = SubElement(ud, "Unit", {"name": u})
            base = base_units(u)
            if base is not None:  # (a unit of unknown symbols is declared by its name only)
                SubElement(su, "BaseUnit", {k: str(e) for k, e in base.items()})
        pos = list(root).index(root.find("CoSimulation")) + 1
        root.insert(pos, ud)
    mv = root.find("ModelVariables")
    for sv, v in zip(mv.findall("ScalarVariable"), variables, strict=True):
        if v.unit and v.type == "Real":
            sv.find("Real").set("unit", v.unit)
        if v.type in ("Real", "Integer") and v.causality in ("parameter", "input"):
            el = sv.find(v.type)  # the range the slave checks, for importers to see
            for key, bound in (("min", v.lo), ("max", v.hi)):
                if math.isfinite(bound):
                    el.set(key, str(int(bound)) if v.type == "Integer" else repr(float(bound)))
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    outs = [v for v in variables if v.causality == "output"]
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
