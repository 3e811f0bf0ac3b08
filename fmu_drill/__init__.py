"""fmu-drill: drill-string stick-slip dynamics with the Richard-Germay-Detournay bit-rock model.

Layers, lowest first (docs/architecture.md; enforced by import-linter): base modules
(``errors``, ``jit``, ``ranges``, ``jsonutil``), ``physics`` (equations and laws),
``numerics`` (history, kernels, integrators, trajectories, measures, metrics), ``plotting``,
then ``fmi`` and the separate top-level package ``analyzers`` (independent of each other),
``studies`` (sweeps) and ``cli`` (command line).
"""

__version__ = "0.1.0"
