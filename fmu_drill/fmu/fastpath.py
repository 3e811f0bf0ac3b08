"""The status guard's fast path, slave side: the constants shared with ``fmi2_guard.c`` and
:func:`attach_fast_path`, which registers a slave's value array (and its fast doStep) with the
guard. See docs/fmi.md, "Where the time goes". Used by :mod:`.slave`.
"""

from __future__ import annotations

import ctypes
import os
import sys

# The status guard's fast path (fmi2_guard.c, "3."): the values live in one array of doubles
# that the guard reads and writes directly for the calls the slave would accept without a
# message. Layout shared with fmi2_guard.c (FAST_VERSION, K_*, C_*).
FAST_VERSION = 2
STEP_FLUSH = 16  # fast doStep: messages were logged (the guard delivers them)
_STEP_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double, ctypes.c_double)
# methods the fast path stands in for: a subclass that overrides one of them gets no fast path
_VALUE_METHODS = ("get_real", "get_integer", "get_boolean", "set_real", "_get", "_set",
                  "_invalid", "_set_mode")
K_REAL, K_INTEGER, K_BOOLEAN, K_INPUT, K_LAZY = 0, 1, 2, 4, 8
K_TYPE = {"Real": K_REAL, "Integer": K_INTEGER, "Boolean": K_BOOLEAN}
C_MODE, C_NBAD, C_SIZE = 0, 1, 8
FAST_ENV = "FMU_DRILL_FMI_FAST"  # "0": every call goes through Python (the reference path)


def attach_fast_path(slave, resources: str, base: type) -> bool:
    """Register ``slave``'s value array with its status guard (the FMU's already-loaded
    Linux binary beside ``resources``), for the instance pythonfmu is creating on this thread.
    False (everything through Python, same results) without a guard, on another platform, or
    with ``FMU_DRILL_FMI_FAST=0``, or when the class of ``slave`` overrides a value method or
    doStep of ``base`` (the slave base class, :class:`.slave.FmuSlave`)."""
    if os.environ.get(FAST_ENV, "1") == "0" or not sys.platform.startswith("linux"):
        return False
    cls = type(slave)
    if any(getattr(cls, m) is not getattr(base, m) for m in _VALUE_METHODS):
        return False  # a subclass that reads or writes values its own way: all through Python
    path = os.path.join(os.path.dirname(os.path.abspath(resources)), "binaries", "linux64",
                        f"{slave.modelName}.so")
    try:  # only if the host has loaded it (RTLD_NOLOAD): the same library, not a second copy
        lib = ctypes.CDLL(path, mode=os.RTLD_NOW | os.RTLD_NOLOAD)
    except OSError:
        return False
    try:
        attach = getattr(lib, "fmu_drill_guard_attach", None)  # None: no guard (plain pythonfmu)
        if attach is None:
            return False
        attach.restype = ctypes.c_int
        attach.argtypes = ([ctypes.c_int] + [ctypes.c_void_p] * 5
                           + [ctypes.c_size_t, ctypes.c_void_p])
        # kept alive by the slave; a subclass with its own do_step: every step through Python
        slave._step_fn = (_STEP_FN(slave._fast_do_step) if cls.do_step is base.do_step
                          else None)
        return bool(attach(FAST_VERSION, slave._vals.ctypes.data, slave._kind.ctypes.data,
                           slave._lo.ctypes.data, slave._hi.ctypes.data,
                           slave._ctl.ctypes.data, len(slave._vals),
                           ctypes.cast(slave._step_fn, ctypes.c_void_p) if slave._step_fn
                           else None))
    finally:
        import _ctypes

        _ctypes.dlclose(lib._handle)  # give back the reference RTLD_NOLOAD took
