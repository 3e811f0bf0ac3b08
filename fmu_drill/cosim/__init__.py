"""The co-simulation host: FMU build (``build``: bundle, status guard, compiled kernels), the
fmpy master (``master``, with its C loop ``master_loop.c``), the SSP writer and reader/runner
(``ssp``, ``ssp_reader`` with ``ssp_checks``), the two- and three-FMU systems (``system``,
``string_system``), the co-simulation record as an orbit (``trajectory``), the DrillBit
Jacobian check (``jacobian_check``) and signals taken between steps (``interrupt``).
Nothing here runs inside an FMU (that is :mod:`fmu_drill.fmu`).
"""
