"""Limit-cycle analyzers of the axial equation (27)-(28), as pluggy plugins.

``analyze(name, problem)`` runs one; ``analyzers()`` lists those found (built-ins and
third-party plugins of the entry-point group ``fmu_drill.analyzers``). See docs/analyzers.md.
"""

from .hookspec import AnalyzerInfo, hookimpl
from .manager import analyze, analyzers, make_manager
from .problem import AxialProblem
from .result import AnalysisResult

__all__ = ["AnalysisResult", "AnalyzerInfo", "AxialProblem", "analyze", "analyzers",
           "hookimpl", "make_manager"]
