"""__fmu_class__ FMU (FMI 2.0 co-simulation): __fmu_doc__.

All behaviour is in ``fmu_drill.fmu.__fmu_slave__`` (class ``__fmu_base__``); see docs/fmi.md.

This script is rendered at build time from ``models/fmu_slave_template.py`` (the one template
of the project's FMU scripts; ``fmu_drill.cosim.build.render_script``). Its module name
(``fmu_drill___fmu_lower___slave``) and the private name of its bundle (``__fmu_runtime__``)
are unique on purpose: FMU scripts of one module name clash in a host (FMI-NOTES.md), and so
would a shared helper module, which is why the loader below is part of every script.
"""

import importlib
import importlib.util
import os
import sys

_RUNTIME = "__fmu_runtime__"  # the bundle's private package name in the host
_SLAVE = "fmu.__fmu_slave__"  # the slave module inside the bundle
# the bundle's modules (its import closure, fmu_drill.cosim.bundle), jit first
_MODULES = "__fmu_modules__".split()


def _runtime():
    """fmu_drill as bundled in this FMU's resources, imported under a private name.

    The private name keeps the bundle apart from a host that has its own fmu_drill. numba is
    disabled while every bundled module is imported (``fmu_drill.jit`` reads
    FMU_DRILL_NO_NUMBA once, at its import; docs/fmi.md: with numba's JIT inside the FMU the
    host aborted at exit in 9-19 of 60 fresh processes, without it in none).
    """
    if _RUNTIME in sys.modules:
        return sys.modules[_RUNTIME]
    bundle = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fmu_drill")
    init = os.path.join(bundle, "__init__.py")
    if not os.path.isfile(init):
        raise ImportError(f"__fmu_class__ FMU: no bundled fmu_drill beside {__file__}")
    old = os.environ.get("FMU_DRILL_NO_NUMBA")
    os.environ["FMU_DRILL_NO_NUMBA"] = "1"
    try:
        spec = importlib.util.spec_from_file_location(_RUNTIME, init,
                                                      submodule_search_locations=[bundle])
        mod = importlib.util.module_from_spec(spec)
        sys.modules[_RUNTIME] = mod
        spec.loader.exec_module(mod)
        for sub in _MODULES:
            importlib.import_module(f"{_RUNTIME}.{sub}")
    except BaseException:
        for name in [m for m in sys.modules if m == _RUNTIME or m.startswith(_RUNTIME + ".")]:
            del sys.modules[name]
        raise
    finally:
        if old is None:
            os.environ.pop("FMU_DRILL_NO_NUMBA", None)
        else:
            os.environ["FMU_DRILL_NO_NUMBA"] = old
    return mod


def _slave_base():
    return importlib.import_module(f"{_runtime().__name__}.{_SLAVE}").__fmu_base__


# pythonfmu 0.7 executes this script again at every instantiation (in this module's globals,
# with fresh locals) and keeps every class that run defines alive for good (a list of its MRO
# that it never frees): a class defined anew per instance is a leak of a few kB per instance
# (docs/fmi.md, "Memory"). The class made at the first import is therefore reused.
if "__fmu_class__" in globals():
    __fmu_class__ = globals()["__fmu_class__"]
else:
    class __fmu_class__(_slave_base()):
        """The __fmu_class__ FMU (all behaviour in fmu_drill.fmu.__fmu_slave__)."""
