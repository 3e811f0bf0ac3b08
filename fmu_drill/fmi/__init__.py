"""FMI 2.0 co-simulation: pythonfmu slaves (``slave``), FMU build (``build``), the fmpy master
(``master``) and the SSP system file (``ssp``). See docs/fmi.md.

This package is bundled into the FMUs: keep its ``__init__`` free of heavy imports.
"""

from __future__ import annotations


def drillbit_classes():
    """(SIParams, DrillBitModel): the coupled model the DrillBit FMU wraps (issue 4)."""
    from ..numerics.drillbit_model import DrillBitModel
    from ..physics.coupled import SIParams

    return SIParams, DrillBitModel
