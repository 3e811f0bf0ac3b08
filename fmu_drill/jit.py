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


def njit(fn):
    """Compile ``fn`` with numba (cached on disk) when available, else return it unchanged."""
    if _numba is None:
        return fn
    return _numba.njit(cache=True, nogil=True)(fn)
