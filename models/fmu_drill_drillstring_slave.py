"""DrillString FMU (FMI 2.0 co-simulation): the distributed torsional drill string.

Wraps ``fmu_drill.numerics.string_kernel.StringModel`` (docs/string.md). Inputs: the top-drive
speed and the bit's string torque; outputs: the surface torque and the bottom speed, angles,
twist, energy. See docs/fmi.md.

The module name is unique on purpose (FMI-NOTES.md: scripts with one name clash in a host).
The bundle loader below is the same in every FMU script on purpose too: it runs before the
bundled package is importable, and a shared helper module would clash between two FMUs.
"""

import importlib
import importlib.util
import os
import sys

_RUNTIME = "_fmu_drill_rt_drillstring"


def _runtime():
    """fmu_drill as bundled in this FMU's resources, imported under a private name.

    The private name keeps the bundle apart from a host that has its own fmu_drill; numba is
    disabled while it is imported, the physics included (docs/fmi.md: with numba inside the FMU
    the host aborted at exit in 9-19 of 60 fresh processes; without it in none).
    Without a bundle (building from the source tree) the installed package is used.
    """
    bundle = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fmu_drill")
    if not os.path.isfile(os.path.join(bundle, "__init__.py")):
        return importlib.import_module("fmu_drill")
    if _RUNTIME in sys.modules:
        return sys.modules[_RUNTIME]
    old = os.environ.get("FMU_DRILL_NO_NUMBA")
    os.environ["FMU_DRILL_NO_NUMBA"] = "1"
    try:
        spec = importlib.util.spec_from_file_location(
            _RUNTIME, os.path.join(bundle, "__init__.py"), submodule_search_locations=[bundle])
        mod = importlib.util.module_from_spec(spec)
        sys.modules[_RUNTIME] = mod
        spec.loader.exec_module(mod)
        # every module that imports fmu_drill.jit must be imported here, while numba
        # is disabled: jit reads FMU_DRILL_NO_NUMBA once, at its import
        for sub in ("jit", "fmu.slave", "fmu.drillstring_slave", "physics.string",
                    "numerics.string_kernel", "numerics.string_aot"):
            importlib.import_module(f"{_RUNTIME}.{sub}")
    finally:
        if old is None:
            os.environ.pop("FMU_DRILL_NO_NUMBA", None)
        else:
            os.environ["FMU_DRILL_NO_NUMBA"] = old
    return mod


def _slave_base():
    return importlib.import_module(
        _runtime().__name__ + ".fmu.drillstring_slave").DrillStringSlave


# pythonfmu 0.7 executes this script again at every instantiation (in this module's globals,
# with fresh locals) and keeps every class that run defines alive for good (a list of its MRO
# that it never frees): a class defined anew per instance is a leak of a few kB per instance
# (docs/fmi.md, "Memory"; this script did that: 4.2 kB per cycle against 0.3-1.1 for the
# others). The class made at the first import is therefore reused.
if "DrillString" in globals():
    DrillString = globals()["DrillString"]
else:
    class DrillString(_slave_base()):
        """The DrillString FMU (all behaviour in fmu_drill.fmu.drillstring_slave)."""
