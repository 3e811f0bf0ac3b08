"""An FMI 2.0 co-simulation FMU opened through fmpy's low-level API, for the tests that drive
one FMU by hand: instantiated, its experiment set up at t = 0, in initialization mode with its
start values set (Real), and by default out of it again."""

from __future__ import annotations

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def open_fmu2(path, name: str, start: dict | None = None, exit_init: bool = True):
    """(the FMU2Slave, {variable name: value reference}, the model description)."""
    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in (start or {}).items():
        f.setReal([vr[k]], [v])
    if exit_init:
        f.exitInitializationMode()
    return f, vr, md
