"""Ahead-of-time compiled string stepper: :func:`.string_kernel.wave_steps` as an extension.

The same scheme as :mod:`.coupled_aot` (docs/fmi.md "The compiled kernel"): numba's AOT
compiler (``numba.pycc``) compiles the njit source of ``wave_steps`` (its ``py_func``) into a
plain CPython extension ``_string_aot_ext`` that needs only numpy at run time. The DrillString
FMU ships it for the build platform and runs it instead of the vectorised-numpy stepper (numba's
JIT stays out of the FMUs). The compiled function has the signature and the in-place semantics
of ``wave_steps``; its arrays must be C-contiguous (W, SJ float64 2-D; junc int64; P, S float64),
as :class:`.string_kernel.StringModel` allocates them.
"""

from __future__ import annotations

import hashlib
import importlib
import sys
from collections.abc import Callable
from pathlib import Path

EXT = "_string_aot_ext"
SIGNATURE = "void(f8[:, ::1], i8[::1], f8[:, ::1], f8[::1], f8[::1])"  # (W, junc, SJ, P, S)
_SOURCES = ("numerics/string_kernel.py", "numerics/string_aot.py", "jit.py")


def source_key() -> str:
    """Hash of the stepper source, the interpreter and numba's version (the build cache key)."""
    from importlib.metadata import version

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(f"{sys.version}|{sys.platform}|{version('numba')}|{SIGNATURE}".encode())
    for sub in _SOURCES:
        f = root / sub
        h.update(sub.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def compile_extension(out_dir: str | Path) -> Path:
    """Compile ``string_kernel.wave_steps`` ahead of time into ``out_dir``; return the file.

    Needs numba (not disabled by ``FMU_DRILL_NO_NUMBA``) with ``numba.pycc`` and a C compiler.
    """
    from numba.pycc import CC  # noqa: PLC0415 - build host only

    from . import string_kernel as K

    fn = getattr(K.wave_steps, "py_func", None)
    if fn is None:
        raise RuntimeError("the string stepper is not numba-compiled in this process "
                           "(FMU_DRILL_NO_NUMBA set?): nothing to compile ahead of time")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cc = CC(EXT)
    cc.output_dir = str(out)
    cc.verbose = False
    cc.export("wave_steps", SIGNATURE)(fn)
    cc.compile()
    files = sorted(out.glob(EXT + ".*"))
    if not files:
        raise RuntimeError(f"numba.pycc produced no {EXT} module in {out}")
    return files[0]


def load() -> tuple[Callable | None, str]:
    """(the compiled ``wave_steps``, where it came from), or (None, why it is not there)."""
    try:
        mod = importlib.import_module(f"{__package__}.{EXT}")
    except Exception as exc:  # noqa: BLE001 - missing or broken: the caller falls back
        return None, f"{type(exc).__name__}: {exc}"
    return mod.wave_steps, str(getattr(mod, "__file__", EXT))


__all__ = ["EXT", "SIGNATURE", "source_key", "compile_extension", "load"]
