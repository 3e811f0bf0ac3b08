"""Driller's procedures through the FMUs (issue 16 items 4, 5, 7): the TopDrive FMU's tunable
set-point and its axial channel (the autodriller or the block by hand) set at each step of a
procedure; the three-FMU system equals the in-process one; an FMU state saved mid-procedure
and restored reruns the rest bit for bit; the TopDrive's tunables obey FMI 2.0."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_fmu_build import built_fmus

from fmu_drill.physics.string import load_string_preset
from fmu_drill.studies.procedure import ProcedureRun, load_procedure, run_procedure
from tests.cli_checks import assert_one_line, run_cli
from tests.test_procedure import LIFT, OFF

COLS = ("omega_top", "torque_top", "omega_bit", "wob", "hook_load", "depth", "block_velocity")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return built_fmus(tmp_path_factory)


@pytest.fixture(scope="module")
def jwell():
    return load_string_preset("well-j-2500")


@pytest.mark.parametrize("text", [LIFT, OFF], ids=["pick-up-and-tag", "off-bottom"])
def test_a_procedure_through_the_fmus_equals_the_one_in_process(text, jwell, fmus, tmp_path):
    """The same set-points at the same instants: the bit's modes (lift-off, landing, riding,
    sticking) sample for sample, the rest within 2e-6 of its range (measured 5.3e-7 after the
    52 s pick-up-and-tag procedure: the round-off of two codes of the same arithmetic)."""
    f = tmp_path / "p.toml"
    f.write_text(text)
    proc = load_procedure(f)
    a, sa = run_procedure(jwell, proc)
    b, sb = run_procedure(jwell, proc, through="fmus", fmus=fmus["DrillBit"].parent)
    assert sa == sb and np.allclose(a.t, b.t, rtol=0.0, atol=1e-9)
    assert np.array_equal(a["mode"], b["mode"])
    for c in COLS:
        scale = float(np.max(np.abs(a[c]))) or 1.0
        assert np.max(np.abs(a[c] - b[c])) < 2e-6 * scale, c


def test_an_fmu_state_saved_mid_procedure_reruns_bit_for_bit(jwell, fmus, tmp_path):
    """Saved after the pick-up (the bit off bottom, the block held by hand), the rest of the
    procedure (hold, lower to tag, put on weight: the autodriller engaged) run twice from the
    restored state: equal bit for bit."""
    f = tmp_path / "p.toml"
    f.write_text(LIFT)
    run = ProcedureRun(jwell, load_procedure(f), through="fmus",
                       fmus=fmus["DrillBit"].parent)
    try:
        run.run_step(0)
        run.run_step(1)
        state = run.get_state()
        for i in range(2, 5):
            run.run_step(i)
        first = run.result()
        run.set_state(state)
        for i in range(2, 5):
            run.run_step(i)
        second = run.result()
    finally:
        run.sys.close()
    assert np.array_equal(first.t, second.t)
    for c in (*COLS, "mode", "force_bottom"):
        assert np.array_equal(first[c], second[c]), c


def test_the_cosim_command_runs_a_procedure_through_the_fmus(fmus, tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text(LIFT)
    png = tmp_path / "p.png"
    rc, out, err = run_cli(["cosim", "--string", "well-j-2500", "--procedure", str(f),
                            "--fmus", str(fmus["DrillBit"].parent), "--plot", str(png),
                            "--json"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert d["through"] == "fmus"
    steps = {s["name"]: s for s in d["steps"]}
    assert steps["pick up"]["off_bottom_fraction"] == 1.0
    assert steps["put on weight"]["wob"] > 30e3
    assert png.stat().st_size > 20_000


@pytest.mark.parametrize("extra,words", [
    ([], ("--procedure", "--string")),  # without --string
    (["--string", "well-j-2500", "--rpm", "60"], ("--rpm", "--procedure")),
    (["--string", "well-j-2500", "--t-end", "5"], ("--t-end", "--procedure")),
    (["--string", "well-j-2500", "--off-bottom"], ("--off-bottom", "--procedure")),
])
def test_cosim_procedure_bad_combinations_are_refused(extra, words, tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text(LIFT)
    png = tmp_path / "never.png"
    rc, out, err = run_cli(["cosim", "--procedure", str(f), "--plot", str(png), *extra],
                           capsys)
    assert_one_line(rc, err, *words)
    assert not png.exists()


def test_a_bad_procedure_file_is_refused_before_any_fmu_runs(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("[procedure]\nbottom = 'on'\n[[step]]\nduration = 5.0\nrpm = 60.0\n"
                 "block_speed = 9000.0\n")
    rc, out, err = run_cli(["cosim", "--string", "well-j-2500", "--procedure", str(f)], capsys)
    assert_one_line(rc, err, "step 1", "block_speed")


def test_the_topdrive_tunables_follow_fmi(fmus):
    """omega_sp and the axial channel's set-points are tunable (accepted in step mode); a
    fixed parameter is refused there, an out-of-range tunable too (fmi2Error, not fatal)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = fmus["TopDrive"]
    md = read_model_description(str(path))
    var = {v.name: v for v in md.modelVariables}
    for k in ("omega_sp", "autodriller", "block_speed", "ad_wob_setpoint", "ad_rop_setpoint",
              "ad_wob_max"):
        assert var[k].variability == "tunable", k
    assert var["J"].variability == "fixed"
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), instanceName="td",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)
    f.setReal([var["block_speed"].valueReference], [-0.05])  # by hand: the block rises
    f.doStep(1e-3, 1e-3)
    assert f.getReal([var["block_velocity"].valueReference]) == [-0.05]
    from fmpy.fmi1 import FMICallException

    for call in (lambda: f.setReal([var["J"].valueReference], [10.0]),
                 lambda: f.setInteger([var["autodriller"].valueReference], [5])):
        with pytest.raises(FMICallException) as e:
            call()
        assert e.value.status == 3  # fmi2Error (never fmi2Fatal for a bad argument)
    f.terminate()
    f.freeInstance()
