"""Plugin manager: loads the analyzers registered under the entry-point group
``fmu_drill.analyzers`` (built-ins and third-party alike) and dispatches to them."""

from __future__ import annotations

import importlib.metadata

import numpy as np
import pluggy

from fmu_drill.errors import ParameterError

from . import hookspec
from .result import failure

ENTRY_POINT_GROUP = "fmu_drill.analyzers"


def make_manager(extra_plugins=(), entry_points: bool = True) -> pluggy.PluginManager:
    """A fresh manager with the hook specification, the entry-point plugins and ``extra``."""
    pm = pluggy.PluginManager(hookspec.PROJECT)
    pm.add_hookspecs(hookspec)
    pm.broken = {}  # entry-point name -> error: a broken plugin must not break the others
    if entry_points:
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            if pm.has_plugin(ep.name) or pm.is_blocked(ep.name):
                continue
            try:
                pm.register(ep.load(), name=ep.name)
            except Exception as exc:  # noqa: BLE001 - third-party code: report, go on
                pm.broken[ep.name] = f"{type(exc).__name__}: {exc}"
    for plugin in extra_plugins:
        pm.register(plugin)
    return pm


_DEFAULT: pluggy.PluginManager | None = None


def default_manager() -> pluggy.PluginManager:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = make_manager()
    return _DEFAULT


def analyzers(pm: pluggy.PluginManager | None = None) -> dict:
    """{name: (AnalyzerInfo, plugin name)} of every analyzer found; duplicate names raise."""
    pm = pm or default_manager()
    out = {}
    for impl in pm.hook.fmu_drill_analyzers.get_hookimpls():
        for info in impl.function() or ():
            if info.name in out:
                raise RuntimeError(f"analyzer name {info.name!r} is provided twice "
                                   f"({out[info.name][1]} and {impl.plugin_name})")
            out[info.name] = (info, impl.plugin_name)
    return dict(sorted(out.items()))


def analyze(name: str, problem, guess=None, pm: pluggy.PluginManager | None = None,
            **settings):
    """Run analyzer ``name``; an unknown name raises ParameterError listing the known ones.

    Errors of the method (not of the input) become a result with ``converged=False``.
    """
    pm = pm or default_manager()
    known = analyzers(pm)
    if name not in known:
        raise ParameterError("analyzer", name, "one of " + ", ".join(known))
    try:
        result = pm.hook.fmu_drill_analyze(name=name, problem=problem, guess=guess,
                                           settings=settings)
    except ParameterError:
        raise
    except (ArithmeticError, RuntimeError, ValueError, MemoryError,
            np.linalg.LinAlgError) as exc:
        return failure(name, f"{type(exc).__name__}: {exc}", problem)
    if result is None:
        return failure(name, f"plugin {known[name][1]} returned no result", problem)
    return result
