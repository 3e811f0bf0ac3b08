"""``fmu-drill well show|torque-drag`` (fmu_drill/cli/well.py): JSON, plots, the deviated-well
presets' numbers (docs/well.md) and bad input (one line, exit 2, no output file)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_checks import assert_one_line, run_cli

from fmu_drill.physics import torque_drag as td
from fmu_drill.physics.string import list_string_presets, load_string_preset, strings_dir

PNG = b"\x89PNG\r\n\x1a\n"

# docs/well.md: (tvd at TD, horizontal displacement [m], max DLS [deg/30 m]) and the off-bottom
# soft-string numbers at the preset's friction (static, pick-up, slack-off hook loads [kN],
# rotating and break-off torque [kN m])
WELLS = {
    "well-j-2500": ((2196.196, 632.889, 3.0), (589.85, 683.09, 522.09, 5.983, 8.974)),
    "well-3d-3000": ((2421.708, 1187.325, 3.629), (654.96, 833.14, 535.24, 10.074, 15.111)),
    "well-h-3000": ((1543.775, 1603.775, 5.0), (342.78, 466.14, 200.97, 8.167, 12.251)),
    "well-3km": ((3000.0, 0.0, 0.0), (870.54, 870.54, 870.54, 0.0, 0.0)),
}


def _json(argv, capsys):
    rc, out, err = run_cli(argv, capsys)
    assert rc == 0, err
    return json.loads(out)


@pytest.mark.parametrize("name", sorted(WELLS))
def test_the_presets_numbers(name, capsys):
    (tvd, hd, dls), (hs, hp, hso, tr, tb) = WELLS[name]
    show = _json(["well", "show", "--preset", name, "--json"], capsys)
    assert show["tvd_at_td"] == pytest.approx(tvd, abs=1e-3)
    assert show["horizontal_displacement"] == pytest.approx(hd, abs=1e-3)
    assert show["max_dls"] == pytest.approx(dls, abs=1e-3)
    p = load_string_preset(name)
    assert show["stations"] == p.well.trajectory.stations.tolist()
    assert [(s["md_top"], s["md_bottom"]) for s in show["sections"]][-1][1] == p.length
    r = _json(["well", "torque-drag", "--preset", name, "--json"], capsys)
    got = (r["hook_load_static"] / 1e3, r["hook_load_pickup"] / 1e3,
           r["hook_load_slackoff"] / 1e3, r["torque_rotating"] / 1e3, r["torque_breakoff"] / 1e3)
    np.testing.assert_allclose(got, (hs, hp, hso, tr, tb), atol=0.006)
    assert r["hook_load_rotating"] == r["hook_load_static"]
    assert r["on_bottom"] is False and r["mu"] == p.well.friction_dynamic


def test_the_closed_forms_of_the_j_and_horizontal_geometry(capsys):
    """TVD and displacement of a build of radius R = 30/(rate in rad) beside the
    circle: J well 1500 + R sin 60 + 400 cos 60, R (1 - cos 60) + 400 sin 60."""
    R = 30 / (3 * math.pi / 180)
    s = _json(["well", "show", "--preset", "well-j-2500", "--json"], capsys)
    assert s["tvd_at_td"] == pytest.approx(1500 + R * math.sin(math.pi / 3) + 200, abs=1e-9)
    assert s["horizontal_displacement"] == pytest.approx(R / 2 + 400 * math.sin(math.pi / 3),
                                                         abs=1e-9)
    R = 30 / (5 * math.pi / 180)
    s = _json(["well", "show", "--preset", "well-h-3000", "--json"], capsys)
    assert s["tvd_at_td"] == pytest.approx(1200 + R, abs=1e-9)
    assert s["horizontal_displacement"] == pytest.approx(R + 1260, abs=1e-9)


def test_presets_lists_the_deviated_wells(capsys):
    names = {n: d for n, d, _ in list_string_presets()}
    for n in ("well-j-2500", "well-3d-3000", "well-h-3000"):
        assert names[n] and "\n" not in names[n]
    rc, out, _ = run_cli(["presets"], capsys)
    assert rc == 0 and all(n in out for n in ("well-j-2500", "well-3d-3000", "well-h-3000"))
    j = load_string_preset("well-j-2500")
    assert j.length == 2500.0 and j.lumped_length == 30.0
    assert (j.well.friction_static, j.well.friction_dynamic) == (0.3, 0.2)
    assert isinstance(load_string_preset("well-3d-3000").well.trajectory.stations, np.ndarray)


def test_torque_drag_json_profiles_mu_and_wob(capsys):
    r = _json(["well", "torque-drag", "--preset", "well-j-2500", "--mu", "0.25", "--wob",
               "45e3", "--bit-torque", "5e3", "--dx", "2", "--json"], capsys)
    lib = td.torque_drag(load_string_preset("well-j-2500"), mu=0.25, wob=45e3, bit_torque=5e3,
                         dx=2.0, mu_static=0.25)
    for k in ("hook_load_static", "hook_load_pickup", "hook_load_slackoff",
              "hook_load_rotating", "torque_rotating"):
        assert r[k] == getattr(lib, k), k
    assert r["torque_breakoff"] == r["torque_rotating"]  # --mu sets both coefficients
    assert r["on_bottom"] and r["mu"] == 0.25 and r["wob"] == 45e3
    prof = r["profiles"]["pickup"]
    assert set(prof) == {"md", "tension", "torque", "normal_force"}
    assert prof["md"][0] == 0.0 and prof["md"][-1] == 2500.0
    assert prof["tension"][-1] == -45e3 and prof["tension"][0] == r["hook_load_pickup"]
    assert r["profiles"]["rotating"]["torque"][-1] == 5e3
    assert set(r["profiles"]) == {"static", "pickup", "slackoff", "rotating", "breakoff"}
    # on bottom the hook carries less by the weight on bit (static: exactly)
    off = _json(["well", "torque-drag", "--preset", "well-j-2500", "--json"], capsys)
    assert off["hook_load_static"] - r["hook_load_static"] == pytest.approx(45e3, rel=1e-12)


def test_plots_are_written(tmp_path, capsys):
    a, b = tmp_path / "well.png", tmp_path / "td.png"
    s = _json(["well", "show", "--preset", "well-3d-3000", "--json", "--plot", str(a)], capsys)
    r = _json(["well", "torque-drag", "--preset", "well-h-3000", "--json", "--plot", str(b)],
              capsys)
    assert s["plot"] == str(a) and r["plot"] == str(b)
    for f in (a, b):
        assert f.read_bytes()[:8] == PNG and f.stat().st_size > 20000
    assert sorted(x.name for x in tmp_path.iterdir()) == ["td.png", "well.png"]
    rc, out, _ = run_cli(["well", "show", "--preset", "well-j-2500"], capsys)
    assert rc == 0 and "max_dls" in out and "drill collars: md 2300.0 - 2470.0 m" in out


BASE = "well-3km"


def _bad_preset(tmp_path, well: str, csv: str | None = None) -> str:
    src = (strings_dir() / f"{BASE}.toml").read_text()
    p = tmp_path / "bad.toml"
    p.write_text(src + "\n[well]\n" + well)
    if csv is not None:
        (tmp_path / "s.csv").write_text(csv)
    return str(p)


J = "[[0, 0, 0], [1500, 0, 0], [2100, 60, 0], [3000, 60, 0]]"
BAD = [  # ([well] table, csv text or None, words the one line names)
    ("survey = [[0, 0, 0], [1500, 0, 0], [1400, 10, 0], [3000, 60, 0]]\n", None,
     ("survey station 3 (md 1400 m) md = 1400.0", "strictly increasing")),
    ("survey = [[0, 0, 0], [1500, 190, 0], [3000, 60, 0]]\n", None,
     ("survey station 2 (md 1500 m) inclination = 190.0", "[0, 180] deg")),
    ("survey = [[5, 0, 0], [3000, 60, 0]]\n", None, ("survey station 1 (md 5 m) md", "0 m")),
    ("survey = [[0, 0, 0], [2000, 30, 0]]\n", None,
     ("[well] survey (md of its last station) = 2000.0", ">= 3000 m", "string's length")),
    (f"survey = {J}\nfriction_static = -0.1\n", None, ("friction_static = -0.1", "[0, 1]")),
    (f"survey = {J}\nfriction_static = 0.2\nfriction_dynamic = 0.3\n", None,
     ("friction_dynamic = 0.3", "friction_static = 0.2")),
    (f"survey = {J}\nfriction = 0.3\n", None, ("['friction']", "keys among survey")),
    (f"survey = {J}\nstribeck_speed = -1.0\n", None, ("stribeck_speed = -1.0", "m/s")),
    ("survey = \"s.csv\"\n", "md,inc,azi\n0,0,0\n1500,0,0\n2100,6o,0\n3000,60,0\n",
     ("s.csv: line 4: '2100,6o,0' is not three numbers",)),
    ("survey = \"s.csv\"\n", "md,inc,azi\n0,0,0\n1500,0,0\n1499,10,0\n3000,60,0\n",
     ("s.csv: line 4: survey station 3 (md 1499 m) md", "strictly increasing")),
    ("survey = \"s.csv\"\n", "depth,inc,azi\n0,0,0\n3000,60,0\n",
     ("s.csv: line 1: header", "md, inc, azi")),
    ("survey = \"missing.csv\"\n", None, ("missing.csv: no such file",)),
]


@pytest.mark.parametrize("command", ["show", "torque-drag"])
@pytest.mark.parametrize("well, csv, words", BAD)
def test_bad_well_one_line_exit_2_no_output(tmp_path, capsys, command, well, csv, words):
    preset = _bad_preset(tmp_path, well, csv)
    plot = tmp_path / "out" / "f.png"
    plot.parent.mkdir()
    rc, out, err = run_cli(["well", command, "--preset", preset, "--json", "--plot", str(plot)],
                           capsys)
    assert_one_line(rc, err, *words)
    assert out == "" and list(plot.parent.iterdir()) == []


@pytest.mark.parametrize("argv, words", [
    (["--mu", "1.5"], ("--mu", "'1.5' is out of range", "[0, 1]")),
    (["--mu", "-0.1"], ("--mu", "[0, 1]")),
    (["--wob", "-5"], ("--wob", "[0, 1e7] N")),
    (["--bit-torque", "nan"], ("--bit-torque", "not finite")),
    (["--dx", "0"], ("--dx", "[0.01, 100] m")),
    (["--plot", "x.txt"], ("--plot", ".png")),
])
def test_bad_options_one_line(capsys, argv, words):
    rc, _, err = run_cli(["well", "torque-drag", "--preset", "well-j-2500", *argv], capsys)
    assert_one_line(rc, err, *words)


def test_bad_preset_name(capsys):
    rc, _, err = run_cli(["well", "show", "--preset", "nope"], capsys)
    assert_one_line(rc, err, "--preset", "'nope'", "well-j-2500")
