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

numba refreshes a function's disk cache when the function's own file changes, not when a
constant or function it takes from another file does (a law plugin's slot numbers come from
:mod:`fmu_drill.physics.laws.base`; every kernel inlines helpers of other modules). Every
function compiled here is therefore cached under a name that carries :func:`kernel_key`, a
hash of every source a kernel can take names from (``physics/``, ``numerics/`` and the
modules they use): a changed or upgraded package is compiled afresh, never run from a stale
cache.
"""

from __future__ import annotations

import hashlib
import os
import types
from pathlib import Path

_DISABLED = os.environ.get("FMU_DRILL_NO_NUMBA", "").strip() not in ("", "0")

try:  # pragma: no cover - depends on the environment
    if _DISABLED:
        raise ImportError
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

ENABLED = _numba is not None
ROOT = Path(__file__).resolve().parent  # the package folder
KERNEL_SOURCES = ("physics", "numerics", "jit.py", "errors.py", "ranges.py")
"""The sources (relative to the package) a compiled kernel can take names from."""
_KEY: list = []


def hash_sources(*files: str, extra: str = "") -> str:
    """Hash (16 hex digits) of the files (paths relative to the package folder, or absolute;
    a folder means every .py below it) and of ``extra``."""
    h = hashlib.sha256(extra.encode())
    for rel in files:
        p = ROOT / rel  # (an absolute path stays as it is: a third-party law's file)
        paths = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in paths:
            h.update((str(f.relative_to(ROOT)) if f.is_relative_to(ROOT) else f.name).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def kernel_key() -> str:
    """:func:`hash_sources` of :data:`KERNEL_SOURCES` (computed once per process)."""
    if not _KEY:
        _KEY.append(hash_sources(*KERNEL_SOURCES))
    return _KEY[0]


def _renamed(fn, namespace: dict, qualname: str):
    """A copy of ``fn`` with ``namespace`` as its globals, named ``qualname`` (numba's disk
    cache entry is named after it)."""
    g = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__,
                           fn.__closure__)
    g.__qualname__ = qualname
    g.__doc__ = fn.__doc__
    g.__module__ = namespace.get("__name__", fn.__module__)
    g.__kwdefaults__ = fn.__kwdefaults__
    return g


def njit(fn=None, *, inline: bool = False, numpy_errors: bool = False, nrt: bool = True,
         reassoc: bool = False):
    """Compile ``fn`` with numba (cached on disk) when available, else return it unchanged.

    ``@njit(inline=True)``: numba inlines the function into every compiled caller (in its
    IR: the same operations, no call). For a small function that a hot loop calls several
    times a step with arrays: each call of a compiled function that is not inlined passes its
    arrays with reference-count calls (the delay solve of the coupled kernel: 1.0 -> 0.8 us a
    step, docs/coupled-model.md section 7).

    ``@njit(nrt=False)``: without numba's reference counting (as :func:`instantiate`), for a
    function that works in place on arrays its caller owns and takes views of them (slices,
    reshapes): each view would otherwise cost an atomic ``NRT_incref``/``NRT_decref`` pair.
    Such a function must not allocate an array (numba refuses to compile that) nor return one
    (tests/test_jit_nrt.py checks every compiled signature through :data:`NO_NRT`).

    ``@njit(reassoc=True)``: floating-point sums may be reassociated (LLVM's ``reassoc``
    flag only: no fused multiply-add, no other fast-math), so that a reduction vectorises;
    for a sum whose order nothing else depends on (a result equal to the plain-Python sum
    to round-off, not bit for bit). Not with ``inline`` (numba would inline it into its
    caller's flags)."""
    if fn is None:
        return lambda f: njit(f, inline=inline, numpy_errors=numpy_errors, nrt=nrt,
                              reassoc=reassoc)
    if _numba is None or os.environ.get("FMU_DRILL_NO_NUMBA", "").strip() not in ("", "0"):
        return fn  # (read at each decoration too: a law plugin imported inside an FMU)
    return _compile(_renamed(fn, fn.__globals__, f"{fn.__qualname__}__k{kernel_key()}"),
                    inline, numpy_errors, nrt, reassoc)


NO_NRT: list = []
"""The functions compiled without reference counting (:func:`instantiate`), for the check
that none of them returns an array (tests/test_jit_nrt.py)."""


def _compile(fn, inline: bool, numpy_errors: bool = False, nrt: bool = True,
             reassoc: bool = False):
    """``numpy_errors``: numba's error model "numpy" (a division by zero gives inf or nan
    instead of a check and an exception on every division); for functions whose divisors
    cannot be zero. ``nrt=False``: without reference counting (:func:`instantiate`)."""
    if _numba is None or os.environ.get("FMU_DRILL_NO_NUMBA", "").strip() not in ("", "0"):
        return fn
    opts = dict(cache=True, nogil=True)
    if inline:
        opts["inline"] = "always"
    if numpy_errors:
        opts["error_model"] = "numpy"
    if not nrt:
        opts["_nrt"] = False
    if reassoc:
        opts["fastmath"] = {"reassoc"}
    out = _numba.njit(**opts)(fn)
    if not nrt:
        NO_NRT.append(out)
    return out


def instantiate(fn, namespace: dict, tag: str, inline: bool = False):
    """``fn`` with ``namespace`` as its globals, compiled (:func:`njit`) under the name
    ``<name>__<tag>`` (its own numba cache entry): one instance of a template function. The
    tag hashes the sources the instance compiles (with :func:`kernel_key` when
    they are the package's).

    An instance is compiled without numba's reference counting (NRT, numba's option
    ``_nrt=False``; numba is pinned to 0.68.x): the templates are the steppers' loops and
    hooks, which work in place on buffers their caller owns for the whole call, and in them
    every array argument, copy and inlined call cost a pair of ``NRT_incref``/``NRT_decref``
    calls, each spilling the live floating-point registers (the coupled kernel spent 42 % of
    its perf samples in and around them: docs/architecture.md, "Reference counts"). So an
    instance must not allocate an array (numba refuses to compile it) nor return one (its
    caller would count a reference it was never given): checked for every compiled
    signature by tests/test_jit_nrt.py through :data:`NO_NRT`."""
    return _compile(_renamed(fn, namespace, f"{fn.__qualname__}__{tag}"), inline, nrt=False)
