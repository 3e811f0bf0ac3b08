"""Optional numba compilation of the numerical kernels, and kernel templates.

The kernels are written in the subset of Python that numba compiles; the same source runs
uncompiled when numba is missing or disabled (``FMU_DRILL_NO_NUMBA=1``). The FMUs disable it:
FMI-NOTES.md records host aborts at exit with numba inside a pythonfmu FMU.

A *template* is a plain function whose global names (a model ``M``, a bit-rock law ``L``, the
other functions of its family) are bound per instance: :func:`instantiate` makes a copy of it
with its own globals, compiled like any kernel function. That is how one engine
(:mod:`fmu_drill.numerics.stepper`) serves every model and one coupled model every bit-rock
law, with numba's disk cache per instance (the ``tag`` in the compiled function's name: a hash
of the sources it compiles, so a changed source is compiled afresh).
"""

from __future__ import annotations

import os
import types

_DISABLED = os.environ.get("FMU_DRILL_NO_NUMBA", "").strip() not in ("", "0")

try:  # pragma: no cover - depends on the environment
    if _DISABLED:
        raise ImportError
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

ENABLED = _numba is not None


def njit(fn=None, *, inline: bool = False):
    """Compile ``fn`` with numba (cached on disk) when available, else return it unchanged.

    ``@njit(inline=True)``: numba inlines the function into every compiled caller (in its
    IR: the same operations, no call). For a small function that a hot loop calls several
    times a step with arrays: each call of a compiled function that is not inlined passes its
    arrays with reference-count calls (the delay solve of the coupled kernel: 1.0 -> 0.8 us a
    step, docs/coupled-model.md section 7)."""
    if fn is None:
        return lambda f: njit(f, inline=inline)
    if _numba is None or os.environ.get("FMU_DRILL_NO_NUMBA", "").strip() not in ("", "0"):
        return fn  # (read at each decoration too: a law plugin imported inside an FMU)
    if inline:
        return _numba.njit(cache=True, nogil=True, inline="always")(fn)
    return _numba.njit(cache=True, nogil=True)(fn)


def instantiate(fn, namespace: dict, tag: str, inline: bool = False):
    """``fn`` with ``namespace`` as its globals, compiled (:func:`njit`) under the name
    ``<name>__<tag>`` (its own numba cache entry): one instance of a template function."""
    g = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__,
                           fn.__closure__)
    g.__qualname__ = f"{fn.__qualname__}__{tag}"
    g.__doc__ = fn.__doc__
    g.__module__ = namespace.get("__name__", fn.__module__)
    g.__kwdefaults__ = fn.__kwdefaults__
    return njit(g, inline=inline)
