"""The values a sweep's parameters take, checked before any point runs.

One checker per parameter name, built from the one range table (:mod:`fmu_drill.ranges`) and
the choices of the models (friction treatments, controllers, couplings). ``--set`` values are
checked in full (type and range: a fixed setting that no point can run is refused, one line,
exit 2). Grid and list values are checked for their kind only (a word where a number is
needed, an unknown choice): a number out of range stays a failed point of its own, which is
what a map over a region with infeasible corners needs.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

from ..errors import ParameterError
from ..ranges import AXIAL, DIM, FRICTIONS, METHOD, SI, TOPDRIVE, Range, fmt

RPM = 2.0 * math.pi / 60.0  # rad/s per rev/min
ALGORITHMS = ("gauss-seidel", "jacobi")


class _Check:
    """A checker: ``full(value)`` raises ParameterError unless the value is allowed;
    ``kind(value)`` only unless it is of the right kind; ``allowed`` describes both."""

    def __init__(self, allowed: str, kind: Callable, full: Callable | None = None):
        self.allowed, self._kind, self._full = allowed, kind, full or kind

    def kind(self, name: str, value) -> None:
        if not self._kind(value):
            raise ParameterError(name, value, self.allowed)

    def full(self, name: str, value) -> None:
        if not (self._kind(value) and self._full(value)):
            raise ParameterError(name, value, self.allowed)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _ranged(r: Range, scale: float = 1.0, unit: str | None = None) -> _Check:
    """A number in the row's interval (divided by ``scale``: rpm from rad/s)."""
    if scale == 1.0:
        allowed = r.interval() + (f" {r.unit}" if r.unit not in ("", "1") else "")
        return _Check(allowed, _is_number, lambda v: r.contains(float(v)) and (
            not r.integer or float(v).is_integer()))
    lo, hi = r.lo / scale, r.hi / scale
    return _Check(f"in [{fmt(float(f'{lo:.3g}'))}, {fmt(float(f'{hi:.4g}'))}] {unit}",
                  _is_number, lambda v: r.contains(float(v) * scale))


def _interval(lo: float, hi: float, lo_open: bool = False, unit: str = "") -> _Check:
    r = Range("", unit, lo, hi, None, "", lo_open=lo_open)
    return _ranged(r)


def _choice(options) -> _Check:
    return _Check("one of " + ", ".join(options), lambda v: v in options)


def _flag() -> _Check:
    return _Check("true or false", lambda v: isinstance(v, bool) or v in (0, 1))


def _finite() -> _Check:
    return _Check("a finite number", _is_number, lambda v: math.isfinite(float(v)))


@functools.lru_cache(maxsize=8)
def table(model: str, kind: str = "dimensionless") -> dict[str, _Check]:
    """name -> checker for the ``model`` (``kind``: the coupled preset's, dimensionless or
    si)."""
    settle = _interval(0.0, 0.95)
    if model == "axial":
        t = {("lambda" if k == "lambda_" else k): _ranged(r) for k, r in AXIAL.items()}
        t.update({k: _ranged(r) for k, r in METHOD.items()})
        t.update(method=_choice(FRICTIONS), t_end=_interval(0.0, 1e7, True), w1_0=_finite(),
                 settle=settle, constraint=_flag())
        return t
    si = {k: _ranged(r) for k, r in SI.items()}
    si.update(rpm=_ranged(SI["Omega0"], RPM, "rev/min"), wob=_ranged(SI["W0"]))
    if model == "coupled":
        t = si if kind == "si" else {("lambda" if k == "lambda_" else k): _ranged(r)
                                     for k, r in DIM.items()}
        t.update(t_end=_interval(0.0, 1e7, True), h=_ranged(METHOD["h"]),
                 method=_choice(FRICTIONS), frozen=_flag(), settle=settle)
        return t
    from ..physics.topdrive import CONTROLLERS

    t = dict(si)
    t.update(controller=_choice(CONTROLLERS), t_end=_interval(0.0, 1e5, True, "s"),
             step=_interval(1e-6, 0.1, unit="s"), algorithm=_choice(ALGORITHMS),
             settle=settle)
    t.update({f"topdrive.{k}": _ranged(r) for k, r in TOPDRIVE.items() if k != "controller"})
    return t


def check_fixed(model: str, kind: str, fixed: dict) -> None:
    """Every ``--set`` value in its range (ParameterError naming ``--set NAME``)."""
    checks = table(model, kind)
    for name, value in fixed.items():
        if name in checks:
            checks[name].full(f"--set {name}", value)


def check_kinds(model: str, kind: str, values: dict[str, list], where: str) -> None:
    """Every grid or list value of the right kind (ParameterError naming ``where NAME``)."""
    checks = table(model, kind)
    for name, vals in values.items():
        if name in checks:
            for v in vals:
                checks[name].kind(f"{where} {name}", v)
