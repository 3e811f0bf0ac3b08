"""``fmu-drill stability``: the JSON keys of issue 17 item 2 and the figure."""

from __future__ import annotations

import json

from cli_checks import run_cli

from fmu_drill.numerics.stability import linear_from_preset


def test_json_keys_and_values(capsys, tmp_path):
    png = tmp_path / "roots.png"
    nyq = tmp_path / "nyquist.png"
    rc, out, err = run_cli(["stability", "--preset", "well-2km", "--fmax", "10", "--json",
                            "--plot", str(png), "--roots", "5", "--nyquist", str(nyq)],
                           capsys)
    assert rc == 0, err
    d = json.loads(out)
    for k in ("roots", "rightmost", "unstable_count", "certified", "fmax_hz"):
        assert k in d
    assert d["fmax_hz"] == 10.0 and d["certified"] is True and len(d["roots"]) == 5
    assert {"re", "freq_hz"} <= set(d["roots"][0]) and d["rightmost"] == d["roots"][0]
    res = [r["re"] for r in d["roots"]]
    assert res == sorted(res, reverse=True)
    rs = linear_from_preset("well-2km").roots(10.0)
    assert d["unstable_count"] == rs.unstable_count
    assert abs(d["rightmost"]["re"] - rs.roots[0].real) < 1e-9
    assert png.stat().st_size > 10_000 and nyq.stat().st_size > 10_000
    assert set(d["margins"]) == {"axial", "torsional"}


def test_text_output_and_families(capsys):
    for fam in ("axial", "torsional"):
        rc, out, err = run_cli(["stability", "--family", fam, "--fmax", "5",
                                "--controller", "ztorque", "--hook", "velocity"], capsys)
        assert rc == 0, err
        assert "unstable_count" in out and "certified" in out
