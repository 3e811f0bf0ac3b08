"""Sweeps: the JSON-lines file, resume (also after killing a real sweep process), dask equals
the local pool, bad input (one line, exit 2, before any work), failing points, regime maps."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fmu_drill.cli import main
from fmu_drill.errors import ParameterError
from fmu_drill.studies.sweep import (
    SweepSpec,
    build_points,
    comparable,
    load_sweep,
    mmap_served,
    parse_grid,
    prepare_worker,
    read_list,
    resume_worker,
    run_sweep,
)

GRID = ["omega0=1:3:2", "v0=0.5:1:2"]
T_END = 30.0


def _points(grid=GRID):
    return build_points([parse_grid(g) for g in grid])


def _lines(path):
    return [json.loads(s) for s in path.read_text().splitlines()]


def test_grid_forms():
    assert parse_grid("omega0=1:2:3").values == (1.0, 1.5, 2.0)
    ax = parse_grid("v0=0.1:10:3:log")
    assert ax.spacing == "log" and ax.values == pytest.approx((0.1, 1.0, 10.0))
    assert parse_grid("psi=7").values == (7,)
    assert parse_grid("method=filippov,smooth").values == ("filippov", "smooth")
    assert parse_grid("x=2:2:1").values == (2.0,)
    pts = build_points([parse_grid("a=1:2:2"), parse_grid("b=5,6,7")])
    assert pts[:4] == [{"a": 1.0, "b": 5}, {"a": 1.0, "b": 6}, {"a": 1.0, "b": 7},
                       {"a": 2.0, "b": 5}] and len(pts) == 6


def test_list_files(tmp_path):
    j = tmp_path / "p.jsonl"
    j.write_text('{"omega0": 1.5, "v0": 1}\n\n{"omega0": 2, "v0": 0.5}\n')
    c = tmp_path / "p.csv"
    c.write_text("omega0,v0,method\n1.5,1,filippov\n2,0.5,smooth\n")
    assert read_list(j) == [{"omega0": 1.5, "v0": 1}, {"omega0": 2, "v0": 0.5}]
    assert read_list(c)[1] == {"omega0": 2, "v0": 0.5, "method": "smooth"}
    pts = build_points([parse_grid("beta=0.1,0.3")], read_list(j))
    assert len(pts) == 4 and pts[1] == {"omega0": 1.5, "v0": 1, "beta": 0.3}


def test_jsonl_content_and_resume(tmp_path):
    spec = SweepSpec("coupled", t_end=T_END)
    pts = _points()
    out = tmp_path / "s.jsonl"
    s = run_sweep(spec, pts, out, workers=1, progress=False)
    assert (s.points, s.computed, s.done_before, s.failed) == (4, 4, 0, 0)
    head, *recs = _lines(out)
    assert head["fmu_drill_sweep"] == 1 and head["model"] == "coupled"
    assert head["points"] == 4 and head["names"] == ["omega0", "v0"] and head["id"] == s.id
    assert sorted(r["index"] for r in recs) == [0, 1, 2, 3]
    for r in recs:
        assert r["params"] == pts[r["index"]] and r["error"] is None
        for key in ("regime", "ssi", "stick_fraction", "rop", "mse", "freq_torsional",
                    "dimensionless", "steps", "elapsed"):
            assert key in r
        assert r["regime"] in ("stick-slip", "bit-bouncing", "torsional-oscillation",
                               "anti-resonance", "equilibrium", "unbounded")
        assert r["dimensionless"]["omega0"] == r["params"]["omega0"]
    full = {r["index"]: comparable(r) for r in recs}
    # everything done: a resume computes nothing and writes nothing
    size = out.stat().st_size
    s2 = run_sweep(spec, pts, out, resume=True, progress=False)
    assert (s2.computed, s2.done_before) == (0, 4) and out.stat().st_size == size
    # cut the file after two records plus half a line (as a kill during a write would)
    text = out.read_text().splitlines(keepends=True)
    out.write_text("".join(text[:3]) + text[3][: len(text[3]) // 2])
    s3 = run_sweep(spec, pts, out, workers=1, resume=True, progress=False)
    assert (s3.computed, s3.done_before) == (2, 2)
    _, recs3 = load_sweep(out)
    assert [r["index"] for r in recs3] == [0, 1, 2, 3]
    assert {r["index"]: comparable(r) for r in recs3} == full
    assert len(out.read_text().splitlines()) == 5  # header + 4, the cut line gone


def test_kill_mid_sweep_and_resume(tmp_path):
    """A real `fmu-drill sweep` process (pool of 2) is killed after a few points are on disk;
    the resumed run loses and repeats nothing and equals an uninterrupted run."""
    grid = ["omega0=1:3:4", "v0=0.5:1.5:4"]
    out = tmp_path / "killed.jsonl"
    cmd = [sys.executable, "-m", "fmu_drill", "sweep", "coupled", "--grid", grid[0],
           "--grid", grid[1], "--t-end", "200", "--workers", "2", "--out", str(out),
           "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 4:  # header + 3 points
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the sweep ended before it could be killed: " + \
            proc.stderr.read().decode()[-500:]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers
        proc.wait()
        proc.stderr.close()
    before = out.read_bytes()
    n_before = before.count(b"\n") - 1
    assert 3 <= n_before < 16
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    after = out.read_bytes()
    assert after.startswith(before[: before.rfind(b"\n") + 1])  # finished lines untouched
    head, recs = load_sweep(out)
    idx = [rec["index"] for rec in recs]
    assert idx == list(range(16)), "a point was lost or repeated"
    assert len(after.splitlines()) == 17
    ref = tmp_path / "ref.jsonl"
    run_sweep(SweepSpec("coupled", t_end=200.0), _points(grid), ref, workers=1,
              progress=False)
    head_ref, recs_ref = load_sweep(ref)
    assert head_ref == head
    assert [comparable(a) for a in recs] == [comparable(b) for b in recs_ref]


def _without_fmu_bundles(monkeypatch):
    """Drop the resources folders of FMUs loaded in this process from sys.path: pythonfmu puts
    them there, and dask's spawned workers (which inherit sys.path) would import the FMU's
    bundled copy of fmu_drill instead of this one."""
    import fmu_drill

    real = Path(fmu_drill.__file__).resolve().parent
    keep = [p for p in sys.path
            if not ((Path(p or ".") / "fmu_drill").is_dir()
                    and (Path(p or ".") / "fmu_drill").resolve() != real)]
    monkeypatch.setattr(sys, "path", keep)


def _profiler_running(dask_worker=None) -> bool:
    return dask_worker.periodic_callbacks["profile"].is_running()


def test_dask_local_cluster_equals_local(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    _without_fmu_bundles(monkeypatch)
    spec = SweepSpec("coupled", t_end=T_END)
    pts = _points(["omega0=1:3:3", "v0=0.5:1:2"])
    local = tmp_path / "local.jsonl"
    run_sweep(spec, pts, local, workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        d = tmp_path / "dask.jsonl"
        s = run_sweep(spec, pts, d, scheduler=cluster.scheduler_address, progress=False)
        # the nanny starts each worker with MALLOC_TRIM_THRESHOLD_ set (glibc's mmap
        # threshold frozen at 128 KiB); the sweep tuned them: 1 MiB comes from the heap
        with distributed.Client(cluster.scheduler_address) as client:
            served = client.run(mmap_served)
            env = client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_")
            # the workers' statistical profiler was paused for the sweep and runs again
            prof = client.run(_profiler_running)
            paused = client.run(prepare_worker, spec)  # as the sweep prepares a worker
            prof_paused = client.run(_profiler_running)
            resumed = client.run(resume_worker)
            prof_after = client.run(_profiler_running)
    assert set(env.values()) == {"65536"}  # the condition the tuning is for is really there
    assert list(served.values()) == [False, False]
    assert list(paused.values()) == [True, True]  # the allocator tuned
    assert list(prof.values()) == [True, True] == list(prof_after.values())
    assert list(prof_paused.values()) == [False, False]
    assert list(resumed.values()) == [["profile", "profile-cycle"]] * 2
    assert s.workers == 2 and s.computed == 6
    h1, r1 = load_sweep(local)
    h2, r2 = load_sweep(d)
    assert h1 == h2
    assert [comparable(a) for a in r1] == [comparable(b) for b in r2]
    assert all(r["error"] is None for r in r2)


def test_allocator_tuning_under_dask_environment():
    """In a process started as dask's nanny starts its workers (MALLOC_TRIM_THRESHOLD_ set),
    a 1 MiB numpy array is a fresh mmap; after tune_allocator it comes from the heap."""
    code = ("from fmu_drill.studies.sweep import mmap_served, tune_allocator; "
            "a = mmap_served(); ok = tune_allocator(); print(a, ok, mmap_served())")
    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["True", "True", "False"]


def test_dask_workers_with_other_code_are_refused(tmp_path, monkeypatch):
    """Workers that import another fmu_drill (here the copy bundled in an FMU) are refused
    before any point runs: their results could differ."""
    distributed = pytest.importorskip("distributed")
    import fmu_drill.studies.sweep_dask as sw

    monkeypatch.setattr(sw, "code_digest", lambda: "not-the-workers")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            monkeypatch.setattr(sw, "worker_code", lambda: ("other", "/elsewhere"))
            out = tmp_path / "x.jsonl"
            with pytest.raises(ParameterError, match="workers running this fmu_drill"):
                run_sweep(SweepSpec("coupled", t_end=T_END), _points(), out, client=client,
                          progress=False)
    assert not out.exists()


def test_failing_point_is_recorded(tmp_path):
    """Below the full contact force (31.1 kN on the field preset) the bit cannot cut: that
    point is recorded with its error and the others run."""
    out = tmp_path / "f.jsonl"
    s = run_sweep(SweepSpec("coupled", preset="field", t_end=20.0),
                  build_points([parse_grid("wob=20e3,45e3,60e3")]), out, workers=2,
                  progress=False)
    assert (s.computed, s.failed) == (3, 1)
    _, recs = load_sweep(out)
    bad, ok1, ok2 = recs
    assert bad["error"].startswith("ParameterError: W0 = 20000") and "contact" in bad["error"]
    assert "regime" not in bad and bad["params"] == {"wob": 20e3}
    assert ok1["error"] is None and ok1["wob"] == 45e3 and ok1["rpm"] == pytest.approx(60.0,
                                                                                      rel=1e-3)
    assert ok2["error"] is None and ok2["regime"]


def _run_cli(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


BAD = [
    (["coupled", "--grid", "foo=1:2:3"], "foo", "omega0"),  # unknown name lists the valid ones
    (["coupled", "--grid", "omega0=2:2:3"], "empty", None),
    (["coupled", "--grid", "omega0=3:1:4"], "reversed", None),
    (["coupled", "--grid", "omega0=1:2:0"], ">= 1", None),
    (["coupled", "--grid", "omega0=1:2:x"], "integer", None),
    (["coupled", "--grid", "omega0"], "NAME=START:STOP:N", None),
    (["coupled", "--preset", "field", "--grid", "omega0=1:2:2"], "omega0", "rpm"),
    (["coupled", "--preset", "field", "--grid", "rpm=30:60:2", "--set", "Omega0=3"],
     "rpm", "Omega0"),
    (["coupled", "--preset", "nosuch", "--grid", "v0=1:2:2"], "preset", "field"),
    (["cosim", "--preset", "stick-slip", "--grid", "rpm=30:60:2"], "SI preset", None),
    (["axial", "--grid", "tau=3:4:2", "--analyzer", "nosuch"], "shooting", None),
    (["coupled", "--grid", "v0=1:2:2", "--workers", "0"], "workers", None),
    (["coupled", "--grid", "v0=1:2:2", "--scheduler", "tcp://127.0.0.1:9"], "scheduler",
     "reachable"),
    (["coupled", "--grid", "v0=1:2:2", "--list", "/nonexistent.jsonl"], "--list", None),
]


@pytest.mark.parametrize("argv,word,word2", BAD, ids=[" ".join(b[0][1:3]) for b in BAD])
def test_bad_input_one_line_exit_2(tmp_path, capsys, argv, word, word2):
    out = tmp_path / "o.jsonl"
    t0 = time.monotonic()
    rc, so, se = _run_cli(["sweep", *argv, "--out", str(out), "--no-progress"], capsys)
    assert rc == 2 and so == ""
    assert se.count("\n") == 1 and se.startswith("fmu-drill: error: ") and word in se
    if word2:
        assert word2 in se
    assert not out.exists()  # before any work: nothing written
    assert time.monotonic() - t0 < 15


def test_bad_resume_and_existing_out(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    base = ["sweep", "coupled", "--t-end", "10", "--out", str(out), "--no-progress",
            "--workers", "1"]
    rc, _, se = _run_cli(base + ["--grid", "v0=1:2:2"], capsys)
    assert rc == 0, se
    content = out.read_bytes()
    rc, so, se = _run_cli(base + ["--grid", "v0=1:2:2"], capsys)  # exists, no --resume
    assert rc == 2 and se.count("\n") == 1 and "--resume" in se
    rc, so, se = _run_cli(base + ["--grid", "v0=1:3:2", "--resume"], capsys)  # other points
    assert rc == 2 and se.count("\n") == 1 and "another sweep" not in se and "points_hash" in se
    rc, so, se = _run_cli(base[:3] + ["20"] + base[4:] + ["--grid", "v0=1:2:2", "--resume"],
                          capsys)  # other t_end
    assert rc == 2 and "spec" in se
    assert out.read_bytes() == content  # never touched
    rc, so, se = _run_cli(base + ["--grid", "v0=1:2:2", "--resume", "--json"], capsys)
    assert rc == 0 and json.loads(so)["computed"] == 0


def test_spec_errors_are_parameter_errors():
    with pytest.raises(ParameterError, match="one of axial, coupled, cosim"):
        SweepSpec("nosuch")
    with pytest.raises(ParameterError, match="not also a column"):
        build_points([parse_grid("v0=1:2:2")], [{"v0": 3}])


def test_axial_and_analyzer_sweeps(tmp_path):
    pts = build_points([parse_grid("tau=3:5:2")])
    out = tmp_path / "a.jsonl"
    run_sweep(SweepSpec("axial", t_end=100.0), pts, out, workers=1, progress=False)
    _, recs = load_sweep(out)
    assert all(r["error"] is None and r["bounded"] for r in recs)
    assert recs[1]["period"] == pytest.approx(5.0 + 2.0904522262, abs=1e-4)  # T = tau + 2.09
    out2 = tmp_path / "sh.jsonl"
    run_sweep(SweepSpec("axial", analyzer="shooting"), pts[1:], out2, workers=1,
              progress=False)
    _, (rec,) = load_sweep(out2)
    assert rec["converged"] and rec["period"] == pytest.approx(7.0904522262, abs=1e-8)
    assert rec["max_multiplier"] == pytest.approx(0.108, abs=1e-3)  # the next after 1


def test_regime_map_from_sweep(tmp_path, capsys):
    out = tmp_path / "m.jsonl"
    png = tmp_path / "m.png"
    rc, so, se = _run_cli(["sweep", "coupled", "--grid", "omega0=1.5:5:2", "--grid",
                           "v0=0.5:1:2", "--t-end", "60", "--out", str(out), "--map",
                           str(png), "--json", "--workers", "2"], capsys)
    assert rc == 0, se
    res = json.loads(so)
    assert png.stat().st_size > 10_000
    assert sum(res["regimes"].values()) == 4
    png2 = tmp_path / "again.png"
    rc, so, se = _run_cli(["regime-map", str(out), "--out", str(png2), "--json"], capsys)
    assert rc == 0 and json.loads(so)["x"] == "v0" and png2.exists()
    rc, so, se = _run_cli(["regime-map", str(out), "--x", "psi", "--y", "v0"], capsys)
    assert rc == 2 and "omega0, v0" in se


def test_cosim_sweep(tmp_path):
    out = tmp_path / "c.jsonl"
    s = run_sweep(SweepSpec("cosim", t_end=0.5), build_points([parse_grid("rpm=60,90")]), out,
                  workers=2, progress=False)
    assert s.failed == 0
    _, recs = load_sweep(out)
    assert [r["rpm"] for r in recs] == pytest.approx([60.0, 90.0])
    assert all(r["omega_bit_mean"] > 0 and r["steps"] == 500 for r in recs)
