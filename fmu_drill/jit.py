"""Optional numba compilation of the numerical kernels.

The kernels are written in the subset of Python that numba compiles; the same source runs
uncompiled when numba is missing or disabled (``FMU_DRILL_NO_NUMBA=1``). The FMUs disable it:
FMI-NOTES.md records host aborts at exit with numba inside a pythonfmu FMU.
"""

from __future__ import annotations

import os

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
    if _numba is None:
        return fn
    if inline:
        return _numba.njit(cache=True, nogil=True, inline="always")(fn)
    return _numba.njit(cache=True, nogil=True)(fn)
