"""``fmu-drill coupled simulate`` and ``fmu-drill presets``."""

from __future__ import annotations

import json

from fmu_drill.cli import main

KEYS = ("regime", "ssi", "stick_fraction", "bounce_fraction", "rop", "mse", "freq_axial",
        "freq_torsional", "steps")


def test_simulate_preset_json(capsys, tmp_path):
    png = tmp_path / "ar.png"
    assert main(["coupled", "simulate", "--preset", "anti-resonance", "--json", "--plot",
                 str(png)]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in KEYS:
        assert k in d
    assert d["regime"] == "anti-resonance" and png.stat().st_size > 10000


def test_simulate_explicit_parameters(capsys):
    assert main(["coupled", "simulate", "--n", "1", "--psi", "0.03", "--lambda", "1",
                 "--beta", "0.3", "--omega0", "1.25", "--v0", "0.1", "--t-end", "300",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["regime"] == "equilibrium"


def test_bad_input_is_one_line_and_exit_2(capsys):
    assert main(["coupled", "simulate", "--n", "4", "--psi", "-1", "--lambda", "1", "--beta",
                 "0.3", "--omega0", "1", "--v0", "1"]) == 2
    err = capsys.readouterr().err
    assert "psi" in err and err.count("\n") == 1
    assert main(["coupled", "simulate", "--preset", "nope"]) == 2
    assert "preset" in capsys.readouterr().err
    assert main(["coupled", "simulate", "--n", "4"]) == 2
    assert "--psi" in capsys.readouterr().err


def test_presets_command(capsys):
    assert main(["presets", "--json"]) == 0
    names = {p["name"] for p in json.loads(capsys.readouterr().out)["presets"]}
    assert {"anti-resonance", "stick-slip", "field"} <= names


def test_preset_is_a_listed_name_or_a_toml_path(capsys, tmp_path):
    from fmu_drill.physics.coupled import presets_dir

    own = tmp_path / "mine.toml"
    own.write_text((presets_dir() / "equilibrium.toml").read_text())
    assert main(["coupled", "simulate", "--preset", str(own), "--t-end", "20", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["preset"] == str(own)
    for bad in ("../presets/equilibrium", str(tmp_path), str(tmp_path / "none.toml")):
        assert main(["coupled", "simulate", "--preset", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "anti-resonance" in err and ".toml" in err, err


def test_outputs_appear_only_on_success(capsys, tmp_path):
    out = tmp_path / "c.npz"
    assert main(["coupled", "simulate", "--preset", "equilibrium", "--t-end", "20", "--json",
                 "--out", str(out)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["c.npz"]
    assert main(["coupled", "simulate", "--preset", "equilibrium", "--out", str(tmp_path)]) == 2
    assert "--out" in capsys.readouterr().err
