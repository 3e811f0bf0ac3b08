"""Independent importer: libcosim (libcosimpy) runs DrillBit alone and the two-FMU system
from the SSP file, and gets the results of the fmpy master (Jacobi coupling, as libcosim's
fixed-step algorithm)."""

from __future__ import annotations

import numpy as np
import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from test_fmu_build import built_fmus

from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.ssp import write_ssp
from fmu_drill.cosim.system import CONNECTIONS

H = 1e-3
NS = 1_000_000  # libcosim counts time in nanoseconds
N = 500


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


def _series(ex, obs, slave, names):
    vs = {v.name.decode(): v.reference for v in ex.slave_variables(slave)}
    out = []
    for _ in range(N):
        ex.step()
        out.append(obs.last_real_values(slave, [vs[n] for n in names]))
    return np.array(out)


def test_drillbit_alone_in_libcosim_equals_fmpy_master(fmus):
    names = ["omega_bit", "torque_string", "rop", "t_n"]
    ex = CosimExecution.from_step_size(step_size=NS)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus["DrillBit"]),
                                             instance_name="drillbit"))
    vs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    ex.real_initial_value(idx, vs["perturbation"], 1.0)
    ex.real_initial_value(idx, vs["omega_top"], 7.0)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    got = _series(ex, obs, idx, names)
    with Master([FmuSpec("drillbit", fmus["DrillBit"], {"perturbation": 1.0,
                                                        "omega_top": 7.0})], [],
                algorithm="jacobi", record=[f"drillbit.{n}" for n in names]) as m:
        r = m.run(N * H, H)
    ref = np.column_stack([r[f"drillbit.{n}"][1:] for n in names])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0)


def test_two_fmu_system_from_ssp_in_libcosim_equals_fmpy_master(fmus, tmp_path):
    start = {"drillbit": {"perturbation": 1.0}, "topdrive": {"controller": 0}}
    ssp = write_ssp(tmp_path / "drilling.ssp", fmus["DrillBit"].parent, start)
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=NS)
    slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    names = ["omega_bit", "torque_string"]
    db = {v.name.decode(): v.reference for v in ex.slave_variables(slaves["drillbit"])}
    td = {v.name.decode(): v.reference for v in ex.slave_variables(slaves["topdrive"])}
    got, top = [], []
    for _ in range(N):
        ex.step()
        got.append(obs.last_real_values(slaves["drillbit"], [db[n] for n in names]))
        top.append(obs.last_real_values(slaves["topdrive"], [td["omega_top"]])[0])
    with Master([FmuSpec("topdrive", fmus["TopDrive"], start["topdrive"]),
                 FmuSpec("drillbit", fmus["DrillBit"], start["drillbit"])], CONNECTIONS,
                algorithm="jacobi") as m:
        r = m.run(N * H, H)
    ref = np.column_stack([r[f"drillbit.{n}"][1:] for n in names])
    np.testing.assert_allclose(np.array(got), ref, rtol=1e-12, atol=0)
    np.testing.assert_allclose(top, r["topdrive.omega_top"][1:], rtol=1e-12, atol=0)
    assert np.ptp(ref[:, 0]) > 1e-3  # the run is not trivial: the bit speed oscillates
