"""Ahead-of-time compiled coupled kernel of a bit-rock law: the engine's ``advance`` of
``coupled_model.instance(law)`` as a CPython extension.

numba's AOT compiler (``numba.pycc``) compiles the same njit source that the host JIT-compiles
(the instance's ``advance.py_func`` and, through it, every kernel function it calls, the law's
included) into a plain extension module ``_coupled_aot_ext_<law>`` that needs neither numba nor
llvmlite at run time (only numpy). The DrillBit FMU ships it for the build platform
(``fmu-drill build``) and runs it
instead of the pure-Python kernel: JIT-compiled numba inside the FMU made hosts abort at exit
(docs/fmi.md). :func:`compile_extension` runs on the build host (it needs numba and a C
compiler); :func:`load` runs anywhere and returns None when the extension is missing or does not
import, so the caller falls back to the pure-Python kernel.

The exported ``advance`` has the signature and the in-place semantics of the njit kernel; its
buffers must be C-contiguous numpy arrays of the dtypes of :class:`.CoupledIntegrator`
(``S`` int64, all others float64); :meth:`.CoupledIntegrator.use_kernel` plugs it in.
"""

from __future__ import annotations

import hashlib
import importlib
import sys
from collections.abc import Callable
from pathlib import Path

EXT = "_coupled_aot_ext"  # + "_<law>" (ext_name)
SIGNATURE = ("i8(f8, f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], "
             "i8[::1], f8[::1], f8[::1])")  # (t_end, HT, HY, HFM, HFP, OUT, EV, S, FS, P)
# coupled_kernel.set_weight, exported beside advance: the DrillBit FMU's weight input from a
# string changes every step, and in Python its breaking-point queue cost ~30 us per step
SET_WEIGHT_SIGNATURE = "void(f8, f8[::1], f8[:, ::1], f8[:, ::1], i8[::1], f8[::1], f8[::1])"
# drillbit_model.step_row: the DrillBit FMU's whole step (inputs, kernel, outputs) in one call
STEP_ROW_SIGNATURE = ("i8(f8, f8, f8, b1, f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], "
                      "f8[:, ::1], f8[:, ::1], i8[::1], f8[::1], f8[::1], f8[::1], f8[::1], i8)")
_SOURCES = ("numerics", "physics", "jit.py", "ranges.py")  # kernel sources: any change
# invalidates a compiled module


def ext_name(law: str = "rgd") -> str:
    """The extension module's name for the law ``law``."""
    return EXT + "_" + "".join(c if c.isalnum() else "_" for c in law)


def source_key(law: str = "rgd") -> str:
    """Hash of the kernel sources (the law's included), the interpreter and numba's version
    (the build cache key)."""
    from importlib.metadata import version

    from ..physics.laws import get
    from .coupled_model import law_sources

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(f"{sys.version}|{sys.platform}|{version('numba')}|{SIGNATURE}|"
                       f"{SET_WEIGHT_SIGNATURE}|{STEP_ROW_SIGNATURE}|{law}".encode())
    for sub in _SOURCES:
        files = [root / sub] if sub.endswith(".py") else sorted((root / sub).rglob("*.py"))
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    for f in law_sources(get(law)):  # a third-party law's file (absolute)
        f = Path(f)
        if f.is_absolute() and f.exists():
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def compile_extension(out_dir: str | Path, law: str = "rgd") -> Path:
    """Compile the coupled kernel of ``law`` ahead of time into ``out_dir``; return the file.

    Needs numba with ``numba.pycc`` enabled in this process (not ``FMU_DRILL_NO_NUMBA``) and a
    C compiler. Raises ImportError or RuntimeError otherwise.
    """
    from numba.pycc import CC  # noqa: PLC0415 - build host only

    from ..physics.laws import get
    from .coupled_model import instance
    from .drillbit_model import rows

    G = instance(get(law))
    fn = getattr(G.advance, "py_func", None)
    if fn is None:
        raise RuntimeError("the coupled kernel is not numba-compiled in this process "
                           "(FMU_DRILL_NO_NUMBA set?): nothing to compile ahead of time")
    return pycc_compile(CC, ext_name(law), "advance", fn, SIGNATURE, out_dir,
                        extra=(("set_weight", G.set_weight.py_func, SET_WEIGHT_SIGNATURE),
                               ("step_row", rows(G.law)["step_row"].py_func,
                                STEP_ROW_SIGNATURE)))


def pycc_compile(CC, ext: str, name: str, fn, signature: str, out_dir: str | Path,
                 extra: tuple = (), target_cpu: str = "") -> Path:
    """Compile the njit source ``fn`` with numba.pycc's ``CC`` into the extension module
    ``ext`` (exporting ``name`` with ``signature``, and each (name, fn, signature) of
    ``extra``) in ``out_dir``; return the file. Shared by the coupled kernel and the string
    stepper. ``target_cpu``: LLVM's CPU name ("": numba.pycc's generic, portable code)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cc = CC(ext)
    cc.output_dir = str(out)
    cc.verbose = False
    if target_cpu:
        cc.target_cpu = target_cpu
    cc.export(name, signature)(fn)
    for n2, f2, sig2 in extra:
        cc.export(n2, sig2)(f2)
    cc.compile()
    files = sorted(out.glob(ext + ".*"))
    if not files:
        raise RuntimeError(f"numba.pycc produced no {ext} module in {out}")
    return files[0]


def load_extension(ext: str, name: str) -> tuple[Callable | None, str]:
    """(function ``name`` of the compiled module ``ext`` of this package, where it came
    from), or (None, why it is not available): the caller falls back."""
    try:
        mod = importlib.import_module(f"{__package__}.{ext}")
    except Exception as exc:  # noqa: BLE001 - missing or broken: the caller falls back
        return None, f"{type(exc).__name__}: {exc}"
    return getattr(mod, name), str(getattr(mod, "__file__", ext))


def load(law: str = "rgd") -> tuple[Callable | None, str]:
    """(the compiled ``advance`` of ``law``, where it came from), or (None, why it is not
    available)."""
    return load_extension(ext_name(law), "advance")


def load_set_weight(law: str = "rgd") -> Callable | None:
    """The compiled ``set_weight`` of the same extension, or None."""
    fn, _ = load_extension(ext_name(law), "set_weight")
    return fn


def load_step_row(law: str = "rgd") -> Callable | None:
    """The compiled ``step_row`` (the DrillBit's whole step) of the same extension, or None."""
    fn, _ = load_extension(ext_name(law), "step_row")
    return fn
