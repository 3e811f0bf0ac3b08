"""The linear roots against the three FMUs (issue 17 item 4, through the FMUs): a perturbed
steady drilling of TopDrive + DrillString + DrillBit grows at the rightmost root's rate
within 2 % and frequency within 0.5 % (the string as discretised at the step)."""

from __future__ import annotations

import numpy as np
from test_fmu_build import built_fmus

from fmu_drill.cosim.string_system import make_string_master, string_starts
from fmu_drill.numerics.drilling_system import DrillingSystem
from fmu_drill.numerics.stability import linear_from_preset
from fmu_drill.numerics.stability_check import fit_mode

STEP = 5e-4


def test_three_fmus_grow_at_the_rightmost_root(tmp_path_factory):
    fmus = built_fmus(tmp_path_factory)
    pert, window = 1e-7, (4.0, 6.5)
    s0 = linear_from_preset("well-3km", "softspeed", string_dt=STEP).roots(20.0).roots[0]
    st = string_starts("well-3km", "softspeed", step=STEP)
    st["drillbit"]["perturbation"] = pert
    ref = DrillingSystem.from_preset("well-3km", "softspeed", step=STEP, perturbation=pert)
    st["drillstring"]["torque_init"] = ref.string.torque_bottom  # the perturbed bit's torque
    with make_string_master(st, fmus["DrillString"].parent) as m:
        r = m.run(window[1], STEP)
    k = (r.t >= window[0] - 1e-12) & (r.t <= window[1] + 1e-12)
    y = r["drillbit.rop"][k] - ref.bit_params.V0
    s, rms = fit_mode(r.t[k], y, s0)
    re_err = abs(s.real - s0.real) / s0.real
    f_err = abs(s.imag - s0.imag) / s0.imag
    print(f"three FMUs: {s.real:.4f} 1/s, {s.imag / 2 / np.pi:.5f} Hz against "
          f"{s0.real:.4f}, {s0.imag / 2 / np.pi:.5f} ({re_err:.2%}, {f_err:.3%}), rms {rms:.3g}")
    assert np.all(r["drillbit.mode"][k] == 0)  # V+ throughout: the linear regime
    assert re_err < 0.02 and f_err < 0.005 and rms < 0.05
