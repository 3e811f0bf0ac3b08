"""Ahead-of-time compiled string stepper: :mod:`.string_stepper`'s entry points as an extension.

The same scheme as :mod:`.coupled_aot` (docs/fmi.md "The compiled kernel"): numba's AOT
compiler (``numba.pycc``) compiles the njit source that the host JIT-compiles (the entry points
``advance_to``, ``outputs`` and ``to_logical`` of :mod:`.string_stepper` and, through them,
the one definition of the CFL-1 step) into a plain CPython extension
``_string_aot_ext`` that needs only numpy at run time. The DrillString FMU ships it for the
build platform and plugs it into its :class:`.string_kernel.StringModel` objects
(``StringModel.use_kernel``) instead of running the stepper as plain Python (numba's JIT stays
out of the FMUs). The compiled functions have the signatures and the in-place semantics of
the njit ones; their arrays must be C-contiguous (F float64, I int64, V float64), as
``StringModel`` allocates them. There is no second, loop-form copy of the step: the stepper is
written with loops over contiguous runs of cells, which numba compiles to vectorised code and
plain Python runs as it is (slower; docs/string.md gives the figures).
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
from collections.abc import Callable
from pathlib import Path

from .coupled_aot import load_extension, pycc_compile

EXT = "_string_aot_ext"
EXT_AVX2 = EXT + "_avx2"
"""The same entry points compiled for x86-64-v3 (AVX2: the wall friction's face pass four
faces at a time), beside the portable build; :func:`load` takes it where the CPU has AVX2."""
AVX2_CPU = "x86-64-v3"
# (name in the extension, function of string_stepper, signature)
EXPORTS = (("advance", "advance_to", "void(f8[::1], i8[::1], f8)"),
           ("outputs", "outputs", "void(f8[::1], i8[::1], f8[::1])"),
           ("logical", "to_logical", "void(f8[::1], i8[::1])"),
           ("exchange", "exchange_lines", "void(f8[::1], i8[::1], f8[::1], i8[::1])"),
           ("pair", "advance_pair", "void(f8[::1], i8[::1], f8[::1], i8[::1], f8, i8)"))
_SOURCES = ("numerics/string_stepper.py", "numerics/string_friction.py",
            "numerics/string_aot.py", "jit.py")


def source_key() -> str:
    """Hash of the stepper source, the interpreter and numba's version (the build cache key)."""
    from importlib.metadata import version

    root = Path(__file__).resolve().parent.parent
    sigs = "|".join(s for _, _, s in EXPORTS)
    h = hashlib.sha256(f"{sys.version}|{sys.platform}|{version('numba')}|{sigs}".encode())
    for sub in _SOURCES:
        f = root / sub
        h.update(sub.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def compile_extension(out_dir: str | Path) -> Path:
    """Compile the stepper's entry points ahead of time into ``out_dir``; return the file.

    Needs numba with ``numba.pycc`` enabled in this process (not ``FMU_DRILL_NO_NUMBA``) and a
    C compiler.
    """
    from numba.pycc import CC  # noqa: PLC0415 - build host only

    from . import string_stepper as W

    fns = [(name, getattr(getattr(W, fn), "py_func", None), sig) for name, fn, sig in EXPORTS]
    if any(fn is None for _, fn, _ in fns):
        raise RuntimeError("the string stepper is not numba-compiled in this process "
                           "(FMU_DRILL_NO_NUMBA set?): nothing to compile ahead of time")
    (name, fn, sig), *extra = fns
    if platform.machine().lower() in ("x86_64", "amd64"):  # the AVX2 build first: the
        pycc_compile(CC, EXT_AVX2, name, fn, sig, out_dir, extra=tuple(extra),  # portable
                     target_cpu=AVX2_CPU)  # one's file then means that both exist
    return pycc_compile(CC, EXT, name, fn, sig, out_dir, extra=tuple(extra))


def has_avx2() -> bool:
    """Whether this CPU (and its OS) runs x86-64-v3 code: numpy's run-time CPU features."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # pragma: no cover - numpy < 2
        try:
            from numpy.core._multiarray_umath import __cpu_features__ as feats
        except ImportError:
            return False
    return all(feats.get(f, False) for f in ("AVX", "AVX2", "FMA3", "F16C"))


def variant() -> str:
    """The extension :func:`load` takes: :data:`EXT_AVX2` where the CPU has AVX2 and the FMU
    carries it (``FMU_DRILL_PORTABLE_KERNEL=1`` forces the portable one), else :data:`EXT`."""
    if os.environ.get("FMU_DRILL_PORTABLE_KERNEL", "").strip() not in ("", "0"):
        return EXT
    if has_avx2() and load_extension(EXT_AVX2, "advance")[0] is not None:
        return EXT_AVX2
    return EXT


def load() -> tuple[tuple[Callable, Callable, Callable] | None, str]:
    """((advance, outputs, logical) compiled, where they came from), or (None, why not): the
    argument of ``StringModel.use_kernel``."""
    ext = variant()
    fn, where = load_extension(ext, "advance")
    if fn is None:
        return None, where
    out, _ = load_extension(ext, "outputs")
    logical, _ = load_extension(ext, "logical")
    return (fn, out, logical), where


def load_function(name: str) -> Callable | None:
    """Another entry point (``exchange``, ``pair``) of the extension :func:`load` takes."""
    return load_extension(variant(), name)[0]


__all__ = ["EXT", "EXT_AVX2", "AVX2_CPU", "EXPORTS", "source_key", "compile_extension", "load",
           "load_function", "has_avx2", "variant"]
