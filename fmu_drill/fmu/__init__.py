"""What runs inside the FMUs: the pythonfmu slaves (``slave``: the FMI state machine and value
array; ``drillbit_slave``, ``topdrive_slave``, ``drillstring_slave``). The host side (build,
master, SSP) is :mod:`fmu_drill.cosim`. See docs/fmi.md.

This package is bundled into the FMUs: keep its ``__init__`` free of heavy imports.
"""

from __future__ import annotations
