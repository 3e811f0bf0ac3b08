"""The ``stability`` analyzer plugin (issue 17 item 5): found through the entry point, the
same root set as the library, and the bit linearized from the DrillBit model's exported
Jacobians equal to the RGD law's coefficients (roots to 1e-9)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import run_cli
from fmu_drill_analyzers.manager import analyze, analyzers, default_manager

from fmu_drill.numerics.stability import linear_from_preset


def test_found_through_the_entry_point():
    assert "stability" in analyzers(default_manager())


def test_same_roots_and_the_exported_jacobians_agree():
    res = analyze("stability", None, None, string_preset="well-2km", fmax=10.0,
                  bit_jacobians=True)
    assert res.converged
    rs = linear_from_preset("well-2km").roots(10.0)
    d = res.diagnostics
    assert d["result"]["unstable_count"] == rs.unstable_count
    assert d["result"]["rightmost"]["re"] == pytest.approx(rs.roots[0].real, rel=1e-12)
    assert res.period == pytest.approx(2 * np.pi / rs.roots[0].imag, rel=1e-12)
    bj = d["bit_jacobians"]
    for k in ("k_c", "k_t", "rho", "C"):
        assert bj["coefficients"][k] == pytest.approx(bj["law"][k], rel=1e-10)
    assert bj["coefficients"]["delayed_k_c"] == pytest.approx(bj["law"]["k_c"], rel=1e-10)
    assert bj["certified"] and bj["unstable_count"] == rs.unstable_count
    assert bj["max_root_difference"] < 1e-9


def test_cli(capsys, tmp_path):
    png = tmp_path / "a.png"
    rc, out, err = run_cli(["analyze", "stability", "--string-preset", "well-3km",
                            "--fmax", "5", "--json", "--plot", str(png)], capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert d["analyzer"] == "stability" and d["converged"] is True
    assert "all_roots" not in d["diagnostics"] and png.stat().st_size > 10_000


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from test_fmu_build import built_fmus

    return built_fmus(tmp_path_factory)


def test_the_jacobians_read_from_a_built_drillbit_fmu_agree(fmus):
    """Through the FMU itself: its J_A_i_j, J_B_i_j outputs (read with fmpy at steady
    drilling) give the RGD law's coefficients to 1e-10 and the in-process roots to 1e-9."""
    path = str(fmus["DrillBit"])
    res = analyze("stability", None, None, string_preset="well-2km", fmax=10.0, bit_fmu=path)
    bj = res.diagnostics["bit_jacobians"]
    assert bj["from"] == path
    for k in ("k_c", "k_t", "rho", "C"):
        assert bj["coefficients"][k] == pytest.approx(bj["law"][k], rel=1e-10)
    assert bj["certified"] and bj["max_root_difference"] < 1e-9


def test_the_cli_refuses_a_bit_fmu_that_is_not_one(capsys, tmp_path):
    from cli_checks import assert_one_line

    bad = tmp_path / "x.txt"
    bad.write_text("no")
    rc, out, err = run_cli(["analyze", "stability", "--bit-fmu", str(bad)], capsys)
    assert_one_line(rc, err, "--bit-fmu")
