"""The registry of bit-rock laws: every law found through the entry-point group
``fmu_drill.laws`` (built-ins and third-party alike), by name.

Inside an FMU the package runs under a private name with numba off (fmu_drill.fmu): a built-in
law's entry point (a module of ``fmu_drill``) is then loaded from this copy of the package, and
a third-party law's module is imported afresh under a private name while numba is off, so
that its kernel functions are plain Python there as well.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import os
import sys

from ...errors import ParameterError
from . import hookspec

ENTRY_POINT_GROUP = "fmu_drill.laws"
DEFAULT = "rgd"
_PACKAGE = __name__.rsplit(".physics", 1)[0]  # "fmu_drill", or the FMU's private name
_BUNDLED = _PACKAGE != "fmu_drill"

_MANAGER = None
_LAWS: dict | None = None


def _load(ep):
    """The plugin module of entry point ``ep``: a built-in from this copy of the package;
    inside an FMU a third-party module imported afresh with numba off."""
    module = ep.value.split(":")[0]
    if module == "fmu_drill" or module.startswith("fmu_drill."):
        return importlib.import_module(_PACKAGE + module[len("fmu_drill"):])
    if not _BUNDLED:
        return ep.load()
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise ImportError(f"no module {module}")
    name = f"{_PACKAGE}._law_{module.replace('.', '_')}"
    if name in sys.modules:
        return sys.modules[name]
    old = os.environ.get("FMU_DRILL_NO_NUMBA")
    os.environ["FMU_DRILL_NO_NUMBA"] = "1"
    try:
        spec2 = importlib.util.spec_from_file_location(name, spec.origin)
        mod = importlib.util.module_from_spec(spec2)
        sys.modules[name] = mod
        spec2.loader.exec_module(mod)
    finally:
        if old is None:
            os.environ.pop("FMU_DRILL_NO_NUMBA", None)
        else:
            os.environ["FMU_DRILL_NO_NUMBA"] = old
    return mod


class _Builtins:
    """Stands in for pluggy's manager where pluggy is missing (an FMU in a bare host): the
    built-in laws only."""

    def __init__(self):
        from . import rgd, velocity_weakening

        self.broken = {}
        self._plugins = {"rgd": rgd, "velocity-weakening": velocity_weakening}

    def hookimpls(self):
        return [(name, mod, mod.fmu_drill_bit_laws) for name, mod in self._plugins.items()]


def manager():
    """The plugin manager (built once): the hook specification and every entry point."""
    global _MANAGER
    if _MANAGER is None:
        try:
            import pluggy
        except ImportError:  # pragma: no cover - see _Builtins
            _MANAGER = _Builtins()
            return _MANAGER
        pm = pluggy.PluginManager(hookspec.PROJECT)
        pm.add_hookspecs(hookspec)
        pm.broken = {}  # entry-point name -> error: a broken plugin must not break the others
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            if pm.has_plugin(ep.name) or pm.is_blocked(ep.name):
                continue
            try:
                pm.register(_load(ep), name=ep.name)
            except Exception as exc:  # noqa: BLE001 - third-party code: report, go on
                pm.broken[ep.name] = f"{type(exc).__name__}: {exc}"
        if not any(p for p in pm.get_plugins()):  # no entry points (source tree not
            from . import rgd, velocity_weakening  # installed): the built-ins

            pm.register(rgd, name="rgd")
            pm.register(velocity_weakening, name="velocity-weakening")
        _MANAGER = pm
    return _MANAGER


def laws() -> dict:
    """{name: BitLaw} of every law found, sorted by name; a duplicate name raises."""
    global _LAWS
    if _LAWS is None:
        from dataclasses import replace

        pm = manager()
        if isinstance(pm, _Builtins):
            impls = pm.hookimpls()
        else:
            impls = [(i.plugin_name, i.plugin, i.function)
                     for i in pm.hook.fmu_drill_bit_laws.get_hookimpls()]
        out = {}
        for plugin_name, plugin, function in impls:
            for law in function() or ():
                if law.name in out:
                    raise RuntimeError(f"bit-rock law {law.name!r} is provided twice "
                                       f"({out[law.name].origin} and {plugin_name})")
                origin = getattr(plugin, "__name__", plugin_name)
                if origin.startswith(_PACKAGE + "."):
                    origin = "fmu_drill" + origin[len(_PACKAGE):]
                out[law.name] = replace(law, origin=f"{plugin_name} ({origin})")
        _LAWS = dict(sorted(out.items()))
    return _LAWS


def get(name: str | None = None):
    """The law ``name`` (None: the default, ``rgd``); an unknown name raises ParameterError
    listing the known ones."""
    name = DEFAULT if name is None else name
    found = laws()
    if name not in found:
        raise ParameterError("law", name, "one of " + ", ".join(found))
    return found[name]


def broken() -> dict:
    """{entry-point name: error} of law plugins that failed to load."""
    return dict(manager().broken)


def law_of(params):
    """The law whose parameter classes ``params`` is an instance of."""
    for law in laws().values():
        if isinstance(params, (law.dim_class, law.si_class)):
            return law
    raise ParameterError("params", type(params).__name__, "the parameters of a bit-rock law "
                         "(" + ", ".join(laws()) + ")")
