"""The functions compiled without reference counting (fmu_drill/jit.py: the template
instances of ``instantiate``, and the string stepper's and the fused loop's ``njit(nrt=False)``).

numba's ``_nrt=False`` drops the reference counts of the arrays a function passes around,
which is safe only while the function neither allocates an array (numba refuses to compile
that) nor returns one (its caller would release a reference it was never given). This checks
the second condition on every signature compiled by a cold run (a fresh numba cache: a
function loaded from the cache compiles no callee, so only a cold run types them all) of the
axial model, the coupled model (RGD) and the fused drilling-system loop with its bit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
from numba.core import types

from fmu_drill import jit

pytestmark = pytest.mark.skipif(not jit.ENABLED, reason="numba is not installed")

COLD = textwrap.dedent("""
    import json
    from numba.core import types
    from fmu_drill import jit
    from fmu_drill.numerics.coupled_integrator import CoupledIntegrator
    from fmu_drill.numerics.drilling_system import DrillingSystem
    from fmu_drill.numerics.integrators import AxialIntegrator
    from fmu_drill.physics.axial import AxialParams, MethodOptions
    from fmu_drill.physics.coupled import as_dimensionless, load_preset
    AxialIntegrator(AxialParams(4.5, 10.0, 1.0), MethodOptions(h=0.01)).advance(5.0)
    CoupledIntegrator(as_dimensionless(load_preset("anti-resonance"))).advance(5.0)
    DrillingSystem.from_preset("well-3km", "softspeed", step=1e-3).run(0.01)
    # the string stepper with the wall friction (face pass, exchange), off bottom (the end
    # inertia's contact) and a partial step
    DrillingSystem.from_preset("well-j-2500", "softspeed", step=1e-3).run(0.01)
    DrillingSystem.from_preset("well-j-2500", "stiff", step=1e-3, off_bottom=True,
                               start="rest").run(0.01)
    from fmu_drill.numerics.string_kernel import StringModel
    from fmu_drill.physics.string import load_string_preset
    StringModel(load_string_preset("well-j-2500").string, dt=1e-3,
                friction=True).advance(0.0015)
    out = []
    for disp in jit.NO_NRT:
        for cres in disp.overloads.values():
            out.append([disp.py_func.__qualname__, disp.targetoptions.get("_nrt"),
                        str(cres.signature.return_type),
                        has_array(cres.signature.return_type)])
    print("RESULT " + json.dumps(out))
""")


def _has_array(t) -> bool:
    if isinstance(t, (types.ArrayCompatible, types.Buffer)):
        return True
    if isinstance(t, types.BaseTuple):
        return any(_has_array(x) for x in t.types)
    if isinstance(t, types.Optional):
        return _has_array(t.type)
    return False


def test_has_array_sees_an_array_inside_a_tuple():
    arr = types.float64[:]
    assert _has_array(arr)
    assert _has_array(types.Tuple((types.float64, types.UniTuple(arr, 2))))
    assert _has_array(types.Optional(arr))
    assert not _has_array(types.UniTuple(types.float64, 5))
    assert not _has_array(types.Tuple((types.int64, types.UniTuple(types.float64, 2))))


def test_no_instance_compiled_without_nrt_returns_an_array(tmp_path):
    import inspect

    code = inspect.getsource(_has_array).replace("_has_array", "has_array") + COLD
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("FMU_DRILL_NO_NUMBA", None)
    r = subprocess.run([sys.executable, "-c", "from numba.core import types\n" + code],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = json.loads([x for x in r.stdout.splitlines() if x.startswith("RESULT ")][-1][7:])
    bad = [row for row in rows if row[3]]
    assert not bad, bad
    assert all(row[1] is False for row in rows)
    names = [row[0] for row in rows]
    # a cold run types the engine's loop of each model (axial, coupled, the bit's) and the
    # hooks it calls
    assert sum(n.startswith("advance__") for n in names) >= 2
    assert any(n.startswith("step__") for n in names) and any(n.startswith("locate__")
                                                            for n in names)
    assert len(names) >= 20
    # and the string stepper's functions that take views of the lines (jit.njit(nrt=False))
    for stem in ("face_pass__", "exchange__", "exchange_lines__", "ring_steps__",
                 "partial_step__", "advance_to__", "_end_contact__", "system_steps__"):
        assert any(stem in n for n in names), stem
