"""fmu-drill: drill-string stick-slip dynamics with the Richard-Germay-Detournay bit-rock model.

Layout: ``physics`` (model equations), ``numerics`` (delay history, integrators),
``trajectory``/``measure`` (results and measurements), ``fmi`` (FMUs, master),
``studies`` (sweeps, metrics), ``cli`` (command line). Analyzer plugins live in the
separate top-level package ``analyzers``.
"""

__version__ = "0.1.0"
