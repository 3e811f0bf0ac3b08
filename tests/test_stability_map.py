"""Stability maps (issue 17 item 3): each point is the certified root set of its own
configuration, on one process or a pool, over rpm x wob or any two preset parameters."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cli_checks import run_cli

from fmu_drill.numerics.stability import linear_from_preset
from fmu_drill.studies.stability_map import MapSpec, configure, stability_map


def test_map_points_are_their_root_sets_and_the_pool_agrees():
    spec = MapSpec("well-3km", "rpm", (50.0, 90.0, 130.0), "wob", (40e3, 60e3), fmax=8.0)
    serial = stability_map(spec, workers=1)
    pooled = stability_map(spec, workers=2)
    np.testing.assert_array_equal(serial["rmax"], pooled["rmax"])
    np.testing.assert_array_equal(serial["count"], pooled["count"])
    assert serial["certified"].all()
    for j, w in enumerate(spec.ys):
        for i, r in enumerate(spec.xs):
            rs = linear_from_preset("well-3km", rpm=r, wob=w).roots(8.0, -1.0)
            assert serial["rmax"][j, i] == rs.roots[0].real
            assert serial["count"][j, i] == rs.unstable_count


def test_two_preset_parameters_cross_the_stability_boundary():
    """Damping x cutting stiffness on a short string (200 m of pipe, ZTorque): stable at
    high damping and low eps, unstable at low damping and high eps."""
    spec = MapSpec("well-2km", "damping", (0.05, 5.0), "eps", (10e6, 60e6),
                   controller="ztorque", fmax=10.0,
                   fixed={"pipe_length": 200.0, "axial_damping": 5.0})
    m = stability_map(spec)
    assert m["rmax"][0, 1] < 0 < m["rmax"][1, 0]  # (eps 10 MPa, k 5) stable; (60, 0.05) not
    assert m["count"][0, 1] == 0 and m["count"][1, 0] > 0
    p, rpm, wob, _ = configure(spec.preset, {"damping": 5.0, "eps": 10e6, "pipe_length": 200.0})
    assert p.string.sections[0].length == 200.0 and p.bit["eps"] == 10e6
    assert all(s.damping == 5.0 for s in p.string.sections) and rpm is None and wob is None


def test_cli_map_json(capsys, tmp_path):
    png = tmp_path / "map.png"
    rc, out, err = run_cli(["stability-map", "--x", "rpm=60:100:2", "--y", "wob=40000:50000:2",
                            "--fmax", "5", "--simulate", "4", "--json", "--plot", str(png)],
                           capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert np.array(d["rmax"]).shape == (2, 2) and d["uncertified"] == 0
    assert all(isinstance(v, str) for row in d["regime"] for v in row)
    assert png.stat().st_size > 10_000
    assert math.isfinite(d["wall_time"])


def test_sigterm_stops_the_map_and_its_workers():
    """SIGTERM during a map on 2 workers: `fmu-drill: terminated`, exit 143, no traceback,
    no worker left."""
    import os
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-m", "fmu_drill", "stability-map", "--x",
                             "rpm=40:160:40", "--y", "wob=35000:80000:40", "--workers", "2"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    workers = []
    t0 = time.time()
    while time.time() - t0 < 60 and len(workers) < 2:
        time.sleep(0.5)
        out = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True)
        workers = [int(x) for x in out.stdout.split()]
    assert len(workers) == 2
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143 and err.strip() == "fmu-drill: terminated", err
    time.sleep(0.5)
    for w in workers:
        try:
            os.kill(w, 0)
            alive = True
        except ProcessLookupError:
            alive = False
        assert not alive, w


def _without_fmu_bundles(monkeypatch):
    """Drop the resources folders of FMUs loaded in this process from sys.path (as
    tests/test_sweep.py does): dask's spawned workers inherit sys.path and would import an
    FMU's bundled copy of fmu_drill (the suite's FMU tests load some before this one)."""
    import sys
    from pathlib import Path

    import fmu_drill

    real = Path(fmu_drill.__file__).resolve().parent
    keep = [p for p in sys.path
            if not ((Path(p or ".") / "fmu_drill").is_dir()
                    and (Path(p or ".") / "fmu_drill").resolve() != real)]
    monkeypatch.setattr(sys, "path", keep)


def test_dask_local_cluster_equals_one_process(monkeypatch):
    distributed = pytest.importorskip("distributed")
    _without_fmu_bundles(monkeypatch)
    spec = MapSpec("well-2km", "rpm", (50.0, 90.0), "wob", (40e3, 50e3, 60e3), fmax=5.0)
    local = stability_map(spec)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = stability_map(spec, scheduler=cluster.scheduler_address)
    np.testing.assert_array_equal(local["rmax"], remote["rmax"])
    np.testing.assert_array_equal(local["count"], remote["count"])
