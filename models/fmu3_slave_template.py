"""__fmu_class__ FMU (FMI 3.0 co-simulation): __fmu_doc__.

All behaviour is in ``fmu_drill.fmu.__fmu_slave__`` (class ``__fmu_base__``, the FMI 2.0
slave), behind ``fmu_drill.fmu.slave3`` (pythonfmu3); see docs/fmi.md, "FMI 3.0".

This script is rendered at build time from ``models/fmu3_slave_template.py``
(``fmu_drill.cosim.build3.render_script3``); its loader is the one of
``models/fmu_slave_template.py``, copied in at that time (one definition). Its module name
(``fmu_drill___fmu_lower___slave3``) and the private name of its bundle (``__fmu_runtime__``)
differ from the FMI 2.0 FMU's, so both FMUs of one component run in the same host.
"""
# ruff: noqa: F821 (importlib, _runtime and _slave_base come with the loader, rendered in below)

# __fmu_loader__

def _fmi3_base():
    """The FMI 3.0 slave class over the FMI 2.0 slave class of this FMU."""
    rt = _runtime().__name__
    return importlib.import_module(f"{rt}.fmu.slave3").fmi3_slave(_slave_base())


# pythonfmu3 finds the FMU's class with a regular expression over this file: a line that
# starts with "class <Name>(" and names Fmi3Slave among the bases, hence the name below.
# pythonfmu3 imports this script once per process (it does not execute it again per instance).
Fmi3Slave = _fmi3_base()


class __fmu_class__(Fmi3Slave):
    """The __fmu_class__ FMU, FMI 3.0 (all behaviour in fmu_drill.fmu.__fmu_slave__)."""
