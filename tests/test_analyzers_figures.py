"""The figure commands write their PNG and return the numbers drawn."""

import numpy as np
from fmu_drill_analyzers import figures


def test_fig4_and_fig8_write_png(tmp_path):
    d4 = figures.fig4(str(tmp_path / "f4.png"))
    assert d4["converged"] and d4["w2_min"] == -1.0 and d4["sliding_nodes"] > 0
    d8 = figures.fig8(str(tmp_path / "f8.png"))
    assert d8["trivial_free"] == 2 and d8["trivial_constrained"] == 1
    for f in ("f4.png", "f8.png"):
        assert (tmp_path / f).read_bytes()[:4] == b"\x89PNG"


def test_fig7_cycles_share_the_period(tmp_path):
    d = figures.fig7(str(tmp_path / "f7.png"))
    T = np.array([c["period"] for c in d["cycles"]])
    inv = np.array([c["invariant"] for c in d["cycles"]])
    assert np.ptp(T) < 1e-8 * T[0] and np.ptp(inv) > 1.0


def test_fig9_slope_one(tmp_path):
    d = figures.fig9(str(tmp_path / "f9.png"), taus=[4.0, 6.0, 8.0])
    # T = tau + 2.0904522262 on [4, 8]: the slope is 1 to the shooting tolerance (measured
    # 4e-12 from periods converged to 1e-10 residual)
    assert d["max_abs_slope_minus_1_tau_4_to_8"] < 1e-9
