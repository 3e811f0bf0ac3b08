"""The DrillBit FMU accepts the string pulling the bit (issue 16 item 4): a negative
``wob_in`` lifts the bit off the rock (outputs off_bottom 1, wob 0) instead of an error; set
positive again, the bit lands. The FMU's compiled and pure-Python kernels agree bit for bit,
and both equal the in-process bit model (the same code) to round-off."""

from __future__ import annotations

from dataclasses import fields

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from test_fmu_build import built_fmus

from fmu_drill.numerics.drillbit_model import DrillBitModel
from fmu_drill.physics.coupled import SIParams

H = 1e-3
OUTS = ("omega_bit", "wob", "rop", "depth", "torque_bit")


def _weight(k):
    """Drilling at 45 kN (1 s), the string pulling at -5 kN (0.5 s), lowered at 20 kN."""
    return 45e3 if k < 1000 else (-5e3 if k < 1500 else 20e3)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _fmu_rows(path, compiled: bool):
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: float(v.start) for v in md.modelVariables
             if v.causality == "parameter" and v.type in ("Real", "Integer")}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), instanceName="db",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setBoolean([vr["compiled_kernel"]], [compiled])
    f.setBoolean([vr["wob_from_input"]], [True])
    f.exitInitializationMode()
    refs = [vr[k] for k in OUTS]
    rows = []
    for k in range(3500):
        f.setReal([vr["omega_top"], vr["wob_in"]], [6.283, _weight(k)])
        f.doStep(k * H, H)  # (fmpy raises on a status other than fmi2OK)
        rows.append(tuple(f.getReal(refs)) + tuple(f.getBoolean([vr["off_bottom"]])))
    f.terminate()
    f.freeInstance()
    return rows, start


def test_the_drillbit_fmu_lifts_off_when_the_string_pulls_and_lands_again(fmus):
    rows, start = _fmu_rows(fmus["DrillBit"], compiled=True)
    assert not any(r[-1] for r in rows[:1000])  # drilling
    pulled = rows[1000:1500]
    assert any(r[-1] for r in pulled) and all(r[1] >= 0.0 for r in rows)
    assert pulled[-1][-1] and pulled[-1][1] == 0.0  # off bottom, no weight on bit
    assert pulled[-1][3] < rows[999][3]  # the bit rose
    # lowered, it lands on the rock again (and bounces: the lone bit at a constant weight,
    # no string to take up its motion, lands at 0.25 m/s)
    landed = [r for r in rows[1500:] if not r[-1]]
    assert landed and all(r[1] > 0.0 for r in landed)
    plain, _ = _fmu_rows(fmus["DrillBit"], compiled=False)
    assert plain == rows  # the FMU's two kernels, bit for bit
    # the in-process bit model with the FMU's parameters and the same inputs
    p = SIParams(**{f.name: (int(start[f.name]) if f.name == "n" else start[f.name])
                    for f in fields(SIParams)})
    m = DrillBitModel(p)
    for k in range(3500):
        m.set_inputs(6.283, _weight(k))
        m.advance((k + 1) * H)
        o = m.outputs()
        for i, name in enumerate(OUTS):
            assert o[name] == pytest.approx(rows[k][i], rel=1e-9, abs=1e-9 * p.W0), (k, name)
