"""What runs inside the FMUs: the pythonfmu slaves (``slave``: the FMI state machine and value
array; ``drillbit_slave``, ``topdrive_slave``, ``drillstring_slave``). The host side (build,
master, SSP) is :mod:`fmu_drill.cosim`. See docs/fmi.md.

Every FMU carries this package's ``__init__`` and exactly the modules its slave imports (the
import closure, :mod:`fmu_drill.cosim.bundle`): keep imports out of this file, or every FMU
carries what they reach.
"""
