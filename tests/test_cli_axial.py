"""The command line, as a user calls it (a subprocess per call)."""

import json
import subprocess
import sys

import numpy as np

from fmu_drill.numerics.trajectory import Trajectory


def fmu_drill(*args):
    return subprocess.run([sys.executable, "-m", "fmu_drill", *args], capture_output=True,
                          text=True, timeout=300)


def test_axial_simulate_json_reports_the_cycle(tmp_path):
    out, png = tmp_path / "a.npz", tmp_path / "a.png"
    r = fmu_drill("axial", "simulate", "--tau", "4.5", "--lambda", "10", "--v0", "1", "--json",
                  "--out", str(out), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("method", "period", "w1_min", "w1_max", "w2_min", "w2_max", "bounded",
                "sliding_fraction", "invariant_drift", "steps", "wall_time"):
        assert key in d
    assert d["method"] == "filippov" and d["bounded"] is True
    assert abs(d["period"] - 6.590452226) < 1e-8
    assert d["invariant_drift"] < 1e-12 and d["steps"] > 40000
    assert 0.3 < d["sliding_fraction"] < 0.6
    assert png.stat().st_size > 10_000
    tr = Trajectory.load(out)
    assert np.isclose(tr.t[-1], 400.0)


def test_each_method_runs_from_the_cli():
    for method, extra in (("switch", ["--eta", "1e-4"]), ("smooth", ["--eps", "300"])):
        r = fmu_drill("axial", "simulate", "--tau", "3", "--lambda", "5", "--v0", "1",
                      "--method", method, "--t-end", "100", "--json", *extra)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["method"] == method


def test_bad_input_prints_one_line_and_exits_with_status_2():
    for args, name in ((["--tau", "-1", "--lambda", "1", "--v0", "1"], "tau"),
                       (["--tau", "3", "--lambda", "nan", "--v0", "1"], "lambda"),
                       (["--tau", "3", "--lambda", "1", "--v0", "1", "--t-end", "0"], "t-end"),
                       (["--tau", "3", "--lambda", "1", "--v0", "1", "--h", "5"], "h")):
        r = fmu_drill("axial", "simulate", *args)
        assert r.returncode == 2
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and name in lines[0] and "Traceback" not in r.stderr


def test_non_numbers_zeno_and_directories_are_one_line(tmp_path):
    base = ["axial", "simulate", "--tau", "4.5", "--lambda", "10", "--v0", "1", "--t-end", "20"]
    for extra, needle in ((["--tau", "abc"], "--tau: 'abc' is not a number; allowed: in (0, 1e6]"),
                          (["--method", "switch", "--eta", "10"], "--eta 10"),
                          (["--out", str(tmp_path)], "--out: "),
                          (["--plot", str(tmp_path / "no" / "a.png")], "does not exist")):
        r = fmu_drill(*base, *extra)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert needle in r.stderr and "Traceback" not in r.stderr and "usage" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_help_states_units_and_ranges():
    r = fmu_drill("axial", "simulate", "--help")
    assert r.returncode == 0
    assert "pi/sqrt(2)" in r.stdout and "> 0" in r.stdout
    top = fmu_drill("--help")
    assert top.returncode == 0 and "axial" in top.stdout
