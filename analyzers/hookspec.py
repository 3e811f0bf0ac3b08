"""Hook specification of the analyzer plugins: every hook is declared here, once.

An analyzer plugin is a module (or object) with functions marked ``@hookimpl`` and named
after the hooks below, registered under the entry-point group ``fmu_drill.analyzers``::

    [project.entry-points."fmu_drill.analyzers"]
    my_analyzer = "my_package.my_module"

The built-in analyzers (shooting, floquet, dfm, fdm) are registered exactly that way, so they
prove the interface. The docstring of each hook is its contract.
"""

from __future__ import annotations

from dataclasses import dataclass

import pluggy

from fmu_drill.ranges import FRICTIONS

PROJECT = "fmu_drill"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@dataclass(frozen=True)
class AnalyzerInfo:
    """What ``fmu-drill plugins`` lists: name (the CLI word), one-line summary, whether the
    analyzer returns Floquet multipliers, and the friction treatments it accepts."""

    name: str
    summary: str
    multipliers: bool = False
    methods: tuple[str, ...] = FRICTIONS


@hookspec
def fmu_drill_analyzers() -> list[AnalyzerInfo]:
    """Return the analyzers this plugin provides (one :class:`AnalyzerInfo` each).

    Names must be unique across all plugins (the manager refuses duplicates); they are the
    words of ``fmu-drill analyze NAME``. Must be cheap: no computation, no heavy imports.
    """


@hookspec
def fmu_drill_analyzer_options(name: str, parser) -> None:
    """Add the options of analyzer ``name`` to its ``argparse`` parser (do nothing for a name
    that is not yours). The common options (tau, lambda, v0, method, eps, constraint, json,
    plot) already exist; every added option's ``dest`` becomes a keyword of ``settings`` in
    :func:`fmu_drill_analyze`. Option help must state units and allowed ranges."""


@hookspec(firstresult=True)
def fmu_drill_analyze(name: str, problem, guess, settings: dict):
    """Run analyzer ``name`` on ``problem`` and return an
    :class:`~analyzers.result.AnalysisResult`; return None for a name that is not yours.

    problem: :class:`~analyzers.problem.AxialProblem` (parameters, method, constraint (34));
    guess: None, a :class:`~fmu_drill.numerics.trajectory.Trajectory` or a previous AnalysisResult
    (continuation); settings: analyzer-specific keywords (defaults when absent).
    Contract: bad settings raise :class:`~fmu_drill.errors.ParameterError` naming the setting
    and its range; a method that fails (no convergence, no solution, singular matrix) returns
    a result with ``converged=False`` and a ``reason`` - it does not raise; the result says
    how it was computed (``diagnostics``). The call must terminate (bounded iterations).
    """
