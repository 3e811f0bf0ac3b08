"""The co-simulation host: FMU build (``build``: scripts from the template, status guard,
compiled kernels; ``bundle``: what each FMU carries, the import closure of its slave), the
fmpy master (``master``, with its C loop ``master_loop.c``; ``instance``: one FMU as the
master drives it; ``record``: what a run keeps; ``interrupt``: signals taken between steps),
the SSP writer and reader/runner (``ssp``, ``ssp_reader`` with ``ssp_checks``), the two- and
three-FMU systems (``system``, ``string_system``), the co-simulation record as an orbit
(``trajectory``) and the DrillBit Jacobian check (``jacobian_check``). Nothing here runs
inside an FMU (that is :mod:`fmu_drill.fmu`).
"""
