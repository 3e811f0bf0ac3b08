"""Ahead-of-time compiled string stepper: :func:`.string_kernel.wave_steps` as an extension.

The same scheme as :mod:`.coupled_aot` (docs/fmi.md "The compiled kernel"): numba's AOT
compiler (``numba.pycc``) compiles the stepper into a plain CPython extension
``_string_aot_ext`` that needs only numpy at run time. The DrillString FMU ships it for the
build platform and runs it instead of the vectorised-numpy stepper (numba's JIT stays out of the
FMUs). The compiled function has the signature and the in-place semantics of ``wave_steps``;
its arrays must be C-contiguous (W, SJ float64 2-D; junc int64; P, S float64), as
:class:`.string_kernel.StringModel` allocates them.

What is compiled is :func:`wave_steps_loops`: ``wave_steps`` with each whole-array statement
written as a loop over the cells, the same IEEE operations in the same order (tests: equal bit
for bit, damping, section changes, end inertia, imposed top torque and steps at CFL < 1
included). ``wave_steps`` itself is written with array slices so that it runs as vectorised
numpy; compiled by numba.pycc those slices cost 11.6 us per step on well-3km (934 cells)
against 3.6 us for the loops (same machine, same run). The loop form is not meant to run
uncompiled (a Python loop over every cell).
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable
from pathlib import Path

from .coupled_aot import load_extension, pycc_compile
from .string_kernel import (
    BOT_VELOCITY,
    P_BOTKIND,
    P_DAMPED,
    P_DT,
    P_JB,
    P_NSTEPS,
    P_NU,
    P_TBOT,
    P_TOPKIND,
    P_TOPVAL,
    S_OMB,
    S_PHIB,
    S_PHIT,
    S_T,
    TOP_VELOCITY,
    W_A,
    W_AIN,
    W_B,
    W_BIN,
    W_HK,
    W_Z,
)

EXT = "_string_aot_ext"
SIGNATURE = "void(f8[:, ::1], i8[::1], f8[:, ::1], f8[::1], f8[::1])"  # (W, junc, SJ, P, S)
_SOURCES = ("numerics/string_kernel.py", "numerics/string_aot.py", "jit.py")


def wave_steps_loops(W, junc, SJ, P, S):
    """:func:`.string_kernel.wave_steps` with its array statements as loops (see above)."""
    a = W[W_A]
    b = W[W_B]
    ain = W[W_AIN]
    bin_ = W[W_BIN]
    Z = W[W_Z]
    hk = W[W_HK]
    nsteps = int(P[P_NSTEPS])
    nu = P[P_NU]
    top_kind = int(P[P_TOPKIND])
    top_val = P[P_TOPVAL]
    t_bot = P[P_TBOT]
    jb = P[P_JB]
    h = nu * P[P_DT]
    damped = P[P_DAMPED] != 0.0
    bot_kind = int(P[P_BOTKIND])
    n = a.shape[0]
    z0 = Z[0]
    zb = Z[n - 1]
    for _ in range(nsteps):
        b0 = b[0]
        if top_kind == TOP_VELOCITY:
            w_top0 = top_val
            a_top = 2.0 * top_val - b0
        else:
            a_top = b0 + 2.0 * top_val / z0
            w_top0 = 0.5 * (a_top + b0)
        a_n = a[n - 1]
        if bot_kind == BOT_VELOCITY:
            w_b0 = t_bot
        elif jb > 0.0:
            w_b0 = S[S_OMB]
        else:
            w_b0 = a_n - t_bot / zb
        ain[0] = a_top
        for i in range(1, n):
            ain[i] = a[i - 1]
        for i in range(n - 1):
            bin_[i] = b[i + 1]
        bin_[n - 1] = 2.0 * w_b0 - a_n
        for k in range(junc.shape[0]):
            j = junc[k]
            w = SJ[0, k] * a[j - 1] + SJ[1, k] * b[j]
            ain[j] = 2.0 * w - b[j]
            bin_[j - 1] = 2.0 * w - a[j - 1]
        if nu == 1.0:
            for i in range(n):
                a[i] = ain[i]
                b[i] = bin_[i]
        else:
            for i in range(n):
                a[i] += nu * (ain[i] - a[i])
                b[i] += nu * (bin_[i] - b[i])
        if damped:  # omega = (a + b)/2 times exp(-k h), torque kept
            for i in range(n):
                d = (a[i] + b[i]) * hk[i]
                a[i] += d
                b[i] += d
        a_n1 = a[n - 1]
        if bot_kind == BOT_VELOCITY:
            w_b1 = t_bot
        elif jb > 0.0:
            c0 = jb / h
            w_b1 = ((c0 - 0.5 * zb) * w_b0 + 0.5 * zb * (a_n + a_n1) - t_bot) / (c0 + 0.5 * zb)
        else:
            w_b1 = a_n1 - t_bot / zb
        if jb > 0.0:
            S[S_OMB] = w_b1
        if top_kind == TOP_VELOCITY:
            w_top1 = top_val
        else:
            w_top1 = b[0] + top_val / z0
        S[S_PHIT] += 0.5 * h * (w_top0 + w_top1)
        S[S_PHIB] += 0.5 * h * (w_b0 + w_b1)
        S[S_T] += h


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
    """Compile :func:`wave_steps_loops` ahead of time into ``out_dir``; return the file.

    Needs numba with ``numba.pycc`` and a C compiler.
    """
    from numba.pycc import CC  # noqa: PLC0415 - build host only

    return pycc_compile(CC, EXT, "wave_steps", wave_steps_loops, SIGNATURE, out_dir)


def load() -> tuple[Callable | None, str]:
    """(the compiled ``wave_steps``, where it came from), or (None, why it is not there)."""
    return load_extension(EXT, "wave_steps")


__all__ = ["EXT", "SIGNATURE", "wave_steps_loops", "source_key", "compile_extension", "load"]
