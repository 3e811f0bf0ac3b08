"""Errors raised for bad user input: always a ValueError naming the parameter and its range."""

from __future__ import annotations

import math


class ParameterError(ValueError):
    """A parameter is missing, non-finite or outside its allowed range."""

    def __init__(self, name: str, value: object, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"{name} = {value!r} is not allowed: {name} must be {allowed}")


def check_finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite real number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite real number")
    return v


def check_positive(name: str, value: float, unit: str = "") -> float:
    v = check_finite(name, value)
    if v <= 0.0:
        raise ParameterError(name, value, f"a finite number > 0{' ' + unit if unit else ''}")
    return v


def check_range(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False,
                hi_open: bool = False, unit: str = "") -> float:
    v = check_finite(name, value)
    bad = (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi)
    if bad:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ParameterError(name, value, f"in {lb}{lo:g}, {hi:g}{rb}{' ' + unit if unit else ''}")
    return v


def check_int(name: str, value: int, lo: int, hi: int) -> int:
    try:
        iv = int(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"an integer in [{lo}, {hi}]") from None
    if iv != value or not lo <= iv <= hi:
        raise ParameterError(name, value, f"an integer in [{lo}, {hi}]")
    return iv
