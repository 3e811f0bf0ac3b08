"""Driller's procedures in process (issue 16 item 5, part; studies/procedure.py,
docs/string.md "Procedures"): a TOML of steps, checked before any work, run with the
set-points ramped and held, the figure written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmu_drill.errors import ParameterError
from fmu_drill.physics.string import load_string_preset
from fmu_drill.studies.procedure import load_procedure, run_procedure
from tests.cli_checks import assert_one_line, run_cli

OFF = """
[procedure]
bottom = "off"
[[step]]
name = "ramp up"
duration = 15.0
rpm = 60.0
[[step]]
name = "hold"
duration = 15.0
[[step]]
name = "stop"
duration = 5.0
rpm = 0.0
[[step]]
name = "stopped"
duration = 10.0
"""

ON = """
[procedure]
bottom = "on"
[[step]]
name = "drill"
duration = 20.0
rpm = 60.0
wob = 45e3
[[step]]
name = "more weight"
duration = 60.0
wob = 52e3
"""


def _write(tmp_path, text, name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.fixture(scope="module")
def jwell():
    return load_string_preset("well-j-2500")


def test_off_bottom_procedure_ramps_holds_and_traps_torque(jwell, tmp_path):
    """Ramp to 60 rpm off bottom, hold, stop: the surface follows the set-point (hold: 60 rpm
    within 0.5 %), the torque is the soft-string rotating torque plus drag (2 %), and after the
    stop the wall friction holds the string still with most of its torque trapped in it."""
    proc = load_procedure(_write(tmp_path, OFF))
    r, starts = run_procedure(jwell, proc, controller="stiff")
    assert starts == pytest.approx([0.0, 15.0, 30.0, 35.0])
    hold = (r.t > 22.0) & (r.t <= 30.0)
    assert np.mean(r["omega_top"][hold]) * 30 / np.pi == pytest.approx(60.0, rel=5e-3)
    from fmu_drill.physics.torque_drag import torque_drag

    td = torque_drag(jwell).torque_rotating
    assert np.mean(r["torque_top"][hold]) == pytest.approx(td, rel=3e-2)
    end = r.t > 40.0
    # the string's faces and the lumped BHA's own contact (the end inertia) hold: exactly still
    assert np.all(r["omega_bit"][end] == 0.0)
    assert np.min(r["torque_top"][end]) > 0.5 * td  # trapped torque, held by the wall
    assert np.all(r["force_bottom"] == 0.0)


def test_on_bottom_procedure_steps_the_weight(jwell, tmp_path):
    proc = load_procedure(_write(tmp_path, ON))
    r, starts = run_procedure(jwell, proc)
    late = r.t > 50.0
    assert np.mean(r["force_bottom"][late]) == pytest.approx(52e3, rel=1e-2)
    early = (r.t > 10.0) & (r.t <= 20.0)
    assert np.mean(r["force_bottom"][early]) == pytest.approx(45e3, rel=2e-2)
    assert r["depth"][-1] > r["depth"][0]


LIFT = """
[procedure]
bottom = "on"
[[step]]
name = "drill"
duration = 10.0
rpm = 100.0
[[step]]
name = "pick up"
duration = 6.0
block_speed = -300.0
[[step]]
name = "hold"
duration = 6.0
block_speed = 0.0
[[step]]
name = "lower to tag"
duration = 20.0
block_speed = 90.0
[[step]]
name = "put on weight"
duration = 10.0
wob = 60e3
"""


def test_a_string_picked_up_lifts_the_bit_and_lowered_again_it_tags_where_it_left(
        tmp_path, capsys):
    """Drilling the J well, the block picked up at 300 m/h: the string pulls the bit off the
    rock (the rock's force on the bit is never negative; the string's is, while it pulls),
    the bit hangs above the bottom; lowered, it lands on the rock surface it left (within a
    revolution's cut of its deepest point) and drills on under the autodriller."""
    f = _write(tmp_path, LIFT)
    png = tmp_path / "lift.png"
    rc, out, err = run_cli(["string", "run", "--preset", "well-j-2500", "--procedure", str(f),
                            "--plot", str(png), "--json"], capsys)
    assert rc == 0, err
    steps = {s["name"]: s for s in json.loads(out)["steps"]}
    assert steps["drill"]["off_bottom_fraction"] == 0.0
    assert steps["pick up"]["off_bottom_fraction"] == 1.0 and steps["pick up"]["wob"] == 0.0
    assert steps["hold"]["off_bottom_fraction"] == 1.0
    assert steps["pick up"]["block_speed_m_per_h"] == pytest.approx(-300.0)
    assert steps["put on weight"]["off_bottom_fraction"] < 0.1
    assert steps["put on weight"]["wob"] > 30e3 and steps["put on weight"]["rop_m_per_h"] > 5.0
    assert png.stat().st_size > 20_000

    from fmu_drill.physics.coupled import OFF_BOTTOM_MODES

    r, starts = run_procedure(load_string_preset("well-j-2500"),
                              load_procedure(f))
    assert np.min(r["wob"]) >= 0.0  # the rock never pulls
    lifting = (r.t > 10.0) & (r.t < 16.0)
    assert np.min(r["force_bottom"][lifting]) < 0.0  # the string does, picking up
    off = np.isin(r["mode"], OFF_BOTTOM_MODES)
    assert np.all(off[(r.t > 13.0) & (r.t <= starts[3])])  # off bottom (after some bounces)
    deepest = float(np.max(r["depth"][r.t <= starts[3]]))
    assert float(np.min(r["depth"])) < deepest - 0.2  # it hung 0.2 m and more above
    k_land = int(np.argmax(~off & (r.t > starts[3])))  # back on the rock, lowered
    assert starts[3] < r.t[k_land] < starts[4]
    rev_cut = float(np.mean(r["rop"][r.t < 10.0])) * 60.0 / 100.0  # [m] per revolution
    assert deepest - rev_cut - 1e-3 < r["depth"][k_land] < deepest + 1e-3


def test_the_command_writes_the_figure_and_the_steps(tmp_path, capsys):
    f = _write(tmp_path, OFF)
    png = tmp_path / "p.png"
    rc, out, err = run_cli(["string", "run", "--preset", "well-j-2500", "--controller",
                            "stiff", "--procedure", str(f), "--plot", str(png), "--json"],
                           capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert [s["name"] for s in d["steps"]] == ["ramp up", "hold", "stop", "stopped"]
    assert d["surface_torque_max"] >= d["surface_torque_mean"] > 0.0
    assert d["hook_load_mean"] > 5e5
    assert png.stat().st_size > 20_000


BAD = [
    ("[[step]]\nduration = 5.0\ntorque = 3.0\n", ("step 1", "torque")),
    ("[[step]]\nrpm = 60.0\n", ("step 1", "duration")),
    ("[[step]]\nduration = -1.0\n", ("step 1", "duration")),
    ("[[step]]\nduration = 5.0\nrpm = 500.0\n", ("step 1", "rpm")),
    ("[[step]]\nduration = 5.0\nrpm = 'fast'\n", ("step 1", "rpm")),
    ("[[step]]\nduration = 5.0\nwob = 4e4\n", ("step 1", "wob")),  # off bottom
    ("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\nrpm = 60.0\nwob = 4e4\nrop = 9.0\n",
     ("step 1", "wob and rop")),
    ("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\nrpm = 60.0\nwob_max = 4e4\n",
     ("step 1", "wob_max")),
    ("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\n", ("step 1", "rpm")),
    ("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\nrpm = 0.0\n", ("step 1", "rpm")),
    ("[[step]]\nduration = 5.0\nblock_speed = -60.0\n", ("step 1", "block_speed")),  # off
    ("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\nrpm = 60.0\n"
     "block_speed = 5000.0\n", ("step 1", "block_speed", "3600")),
    ("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\nrpm = 60.0\nwob = 4e4\n"
     "block_speed = -60.0\n", ("step 1", "wob and block_speed")),
    ("[procedure]\nbottom = 'sideways'\n[[step]]\nduration = 5.0\n", ("bottom",)),
    ("[procedure]\nspeed = 3\n[[step]]\nduration = 5.0\n", ("procedure", "speed")),
    ("[[step]]\nduration = 6000.0\n[[step]]\nduration = 6000.0\n", ("duration",)),
    ("[procedure]\nbottom = 'off'\n", ("step",)),
    ("this is not toml = = =\n", ("p.toml",)),
]


@pytest.mark.parametrize("text,words", BAD)
def test_a_bad_procedure_is_refused_in_one_line_before_any_work(text, words, tmp_path,
                                                                  capsys):
    f = _write(tmp_path, text)
    png = tmp_path / "never.png"
    rc, out, err = run_cli(["string", "run", "--preset", "well-j-2500", "--procedure", str(f),
                            "--plot", str(png)], capsys)
    assert_one_line(rc, err, *words)
    assert not png.exists() and not list(tmp_path.glob("*.part*"))


@pytest.mark.parametrize("extra,name", [(["--rpm", "60"], "--rpm"), (["--wob", "4e4"], "--wob"),
                                        (["--autodriller", "wob=4e4"], "--autodriller"),
                                        (["--off-bottom"], "--procedure"),
                                        (["--t-end", "5"], "--procedure")])
def test_options_the_file_sets_are_refused_with_it(extra, name, tmp_path, capsys):
    f = _write(tmp_path, OFF)
    rc, _, err = run_cli(["string", "run", "--procedure", str(f), *extra], capsys)
    assert_one_line(rc, err, name)


def test_the_loader_names_the_step(tmp_path):
    with pytest.raises(ParameterError, match=r"step 2 \(slow\) rpm"):
        load_procedure(_write(tmp_path, "[[step]]\nduration = 1.0\n[[step]]\nname = 'slow'\n"
                              "duration = 1.0\nrpm = -3.0\n"))
