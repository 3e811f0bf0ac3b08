"""Sweeps used as a hostile user would (issue 15, item 9): grids too large to build, points
whose records would fill the memory, a sweep killed mid-run (its pool workers must die with
it), two runs on one file, a scheduler address that is not a dask scheduler, settings that no
point can run, files that are not sweep files. Each case: one line, exit 2 (130/143 for an
interruption), nothing left behind, memory bounded."""

from __future__ import annotations

import hashlib
import http.server
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import pytest
from cli_checks import assert_one_line as _one_line
from cli_checks import run_cli as _cli
from hypothesis import given, settings
from hypothesis import strategies as st

from fmu_drill.errors import ParameterError
from fmu_drill.studies.sweep import (
    GridAxis,
    PointSet,
    SweepSpec,
    build_points,
    header,
    load_sweep,
    locked,
    parse_grid,
    run_point,
    run_sweep,
)
from fmu_drill.studies.sweep_points import canonical


# -- grids too large to build ----------------------------------------------------------------
def test_a_grid_of_1e9_points_is_refused_before_anything_is_built():
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(ParameterError, match=r"--grid tau N .*\[1, 1000000\]"):
        parse_grid("tau=1:2:1000000000")
    with pytest.raises(ParameterError, match="at most 1000000 points in all"):
        build_points([parse_grid("tau=1:2:1000"), parse_grid("lambda=1:2:1001")])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert time.perf_counter() - t0 < 2.0
    assert peak < 64 << 20, peak  # one axis of 1000 floats, not 1e9 (7.5 GB) or 1e6 dicts


def test_the_cap_follows_the_environment(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("FMU_DRILL_MAX_POINTS", "10")
    assert len(build_points([parse_grid("tau=1:2:10")])) == 10
    with pytest.raises(ParameterError, match="at most 10 points"):
        build_points([parse_grid("tau=1:2:5"), parse_grid("lambda=1,2,3")])
    rows = tmp_path / "rows.jsonl"
    rows.write_text("".join(json.dumps({"tau": 1 + k / 10}) + "\n" for k in range(11)))
    out = tmp_path / "o.jsonl"
    rc, so, se = _cli(["sweep", "axial", "--list", str(rows), "--out", str(out)], capsys)
    _one_line(rc, se, "--list", "at most 10 points")
    rc, so, se = _cli(["sweep", "axial", "--grid", "tau=1:2:11", "--out", str(out)], capsys)
    _one_line(rc, se, "--grid tau N", "FMU_DRILL_MAX_POINTS")
    assert not out.exists()


def _listed(axes, rows):
    import itertools

    grid = [dict(zip([a.name for a in axes], v, strict=True))
            for v in itertools.product(*(a.values for a in axes))] if axes else [{}]
    return [{**r, **g} for r in (rows or [{}]) for g in grid]


@settings(max_examples=60, deadline=None)
@given(sizes=st.lists(st.integers(1, 4), min_size=0, max_size=3),
       nrows=st.integers(0, 3), data=st.data())
def test_point_set_is_the_product_it_replaces(sizes, nrows, data):
    """PointSet gives the points, their order, names and hash of the list it replaces."""
    axes = [GridAxis(f"a{k}", tuple(data.draw(st.floats(-1e3, 1e3)) for _ in range(n)))
            for k, n in enumerate(sizes)]
    rows = [{"r": data.draw(st.integers(0, 9)), **({"s": "x"} if k % 2 else {})}
            for k in range(nrows)]
    if not axes and not rows:
        return
    pts = build_points(axes, rows or None)
    ref = _listed(axes, rows)
    assert isinstance(pts, PointSet) and len(pts) == len(ref)
    assert list(pts) == ref and pts[-1] == ref[-1] and pts[1:3] == ref[1:3]
    head = header(SweepSpec("axial"), pts)
    assert head["points_hash"] == hashlib.sha256(canonical(ref).encode()).hexdigest()[:16]
    assert head["names"] == list(dict.fromkeys(k for p in ref for k in p))
    assert head == header(SweepSpec("axial"), ref)


# -- a point keeps a window of its record ------------------------------------------------------
def test_a_long_axial_point_keeps_a_window_and_the_same_period():
    spec = SweepSpec("axial")
    rec = run_point(spec, 0, {"tau": 4.5, "t_end": 3000.0})
    assert rec["error"] is None
    kept = rec["kept"]
    assert kept["t_start"] == pytest.approx(2000.0) and not kept["complete"]
    from fmu_drill.numerics.integrators import AxialIntegrator
    from fmu_drill.numerics.measure import measure
    from fmu_drill.physics.axial import AxialParams

    integ = AxialIntegrator(AxialParams(4.5, 10.0, 1.0))  # the whole record
    integ.advance(3000.0)
    full = measure(integ.trajectory()).to_dict()
    assert rec["period"] == pytest.approx(full["period"], abs=1e-9)
    assert rec["steps"] == integ.steps


def test_a_sweep_point_of_t_end_1e5_stays_within_a_few_hundred_mb(tmp_path):
    """Before: the point kept its whole record, 2.1 GB of RSS per worker at t_end = 1e5.

    The peak is the sweep's and its worker's, measured by a small launcher process: a child
    forked from the test run itself would count the test run's pages it had before its exec
    (ru_maxrss is a high-water mark that survives exec)."""
    out = tmp_path / "long.jsonl"
    err = tmp_path / "err.txt"
    launcher = ("import resource, subprocess, sys\n"
                "r = subprocess.run(sys.argv[2:], stdout=subprocess.DEVNULL,\n"
                "                   stderr=open(sys.argv[1], 'w'))\n"
                "print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n")
    r = subprocess.run([sys.executable, "-c", launcher, str(err), sys.executable, "-m",
                        "fmu_drill",
                        "sweep", "axial", "--grid", "tau=4.5", "--t-end", "1e5", "--workers",
                        "1", "--out", str(out), "--no-progress", "--json"],
                       capture_output=True, text=True, timeout=600)
    code, peak_kb = (int(x) for x in r.stdout.split())
    assert code == 0, err.read_text()
    peak_mb = peak_kb / 1024
    assert peak_mb < 600, peak_mb  # measured 198-213 MB (the whole record: 2026-2154 MB)
    _, (rec,) = load_sweep(out)
    assert rec["period"] == pytest.approx(6.5904522262, abs=1e-9)
    assert rec["kept"]["t_start"] == pytest.approx(99000.0)


def test_settle_is_honoured_by_cosim_points():
    """It was silently ignored (the metrics always over the second half)."""
    spec = SweepSpec("cosim", t_end=0.5)
    half, late = run_point(spec, 0, {}), run_point(spec, 1, {"settle": 0.8})
    assert half["error"] is None and late["error"] is None, (half["error"], late["error"])
    assert half["t_settle"] == pytest.approx(0.25) and late["t_settle"] == pytest.approx(0.4)


# -- workers die with the sweep -----------------------------------------------------------------
def _children(pid: int) -> list[int]:
    return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig, code, word", [(signal.SIGKILL, -9, None),
                                             (signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_pool_workers_die_with_the_sweep(tmp_path, sig, code, word):
    """The sweep process alone (not its group) gets the signal mid-sweep; its two pool
    workers must be gone within a few seconds (before: they ran on for good)."""
    out = tmp_path / "s.jsonl"
    err = tmp_path / "err.txt"
    with open(err, "w") as ferr:  # not a pipe: a surviving worker would hold it open
        proc = subprocess.Popen(
            [sys.executable, "-m", "fmu_drill", "sweep", "coupled", "--grid", "omega0=1:3:8",
             "--t-end", "400", "--workers", "2", "--out", str(out), "--no-progress"],
            stdout=subprocess.DEVNULL, stderr=ferr, start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    workers = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 2:  # header + a point
                workers = _children(proc.pid)
                break
            time.sleep(0.01)
        assert len(workers) == 2 and proc.poll() is None, err.read_text()
        proc.send_signal(sig)
        assert proc.wait(timeout=60) == code
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(_running(w) for w in workers):
            time.sleep(0.05)
        alive = [w for w in workers if _running(w)]
    finally:
        for w in [*workers, proc.pid]:
            if _running(w):
                os.kill(w, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived the sweep"
    if word:
        assert err.read_text() == f"fmu-drill: {word}\n"
    _, recs = load_sweep(out)  # what was written is whole and resumable
    assert recs and all(r["error"] is None for r in recs)


def test_the_watchdog_ends_a_worker_whose_parent_died(tmp_path):
    """Without the kernel's parent-death signal (other platforms) the watchdog ends the
    worker within about a second of its parent's death."""
    flag = tmp_path / "orphan.pid"
    code = (
        "import os, sys, time\n"
        "from fmu_drill.studies.sweep_pool import die_with_parent\n"
        "if os.fork() == 0:\n"
        "    die_with_parent(os.getppid(), use_prctl=False)\n"
        f"    open({str(flag)!r}, 'w').write(str(os.getpid()))\n"
        "    time.sleep(60)\n"
        "    os._exit(0)\n"
        "time.sleep(1.0)\n"
        "os._exit(0)\n")
    subprocess.run([sys.executable, "-c", code], timeout=60, check=True)
    pid = int(flag.read_text())
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and _running(pid):
        time.sleep(0.05)
    try:
        assert not _running(pid)
    finally:
        if _running(pid):
            os.kill(pid, signal.SIGKILL)


# -- two runs on one file ----------------------------------------------------------------------
def test_a_second_run_on_a_locked_file_is_refused(tmp_path, capsys):
    out = tmp_path / "l.jsonl"
    argv = ["sweep", "coupled", "--grid", "omega0=1:2:2", "--t-end", "5", "--out", str(out),
            "--no-progress", "--workers", "1"]
    rc, _, se = _cli(argv, capsys)
    assert rc == 0, se
    content = out.read_bytes()
    with locked(out):  # another sweep writing it
        rc, so, se = _cli([*argv, "--resume"], capsys)
        _one_line(rc, se, "--out", "lock")
        with pytest.raises(ParameterError, match="lock"):
            run_sweep(SweepSpec("coupled", t_end=5.0), build_points([parse_grid(
                "omega0=1:2:2")]), out, resume=True, progress=False)
    assert out.read_bytes() == content  # untouched
    fresh = tmp_path / "fresh.jsonl"
    with locked(fresh):  # a new file being started by another run
        rc, so, se = _cli([*argv[:-5], str(fresh), "--no-progress"], capsys)
        _one_line(rc, se, "lock")
    assert not fresh.exists()  # created empty by the lock, removed with it


# -- a scheduler address that is not a dask scheduler ---------------------------------------
class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *a):
        pass


def _serve(handler_cls=None, raw: bytes | None = None):
    """A tiny local server on a free port: an HTTP server, or one that sends ``raw`` and
    closes every connection."""
    if raw is None:
        srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler_cls or _Quiet)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        return srv, srv.server_address[1], srv.shutdown
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    stop = threading.Event()

    def loop():
        sock.settimeout(0.2)
        while not stop.is_set():
            try:
                c, _ = sock.accept()
            except OSError:
                continue
            c.sendall(raw)
            c.close()

    threading.Thread(target=loop, daemon=True).start()
    return sock, sock.getsockname()[1], lambda: (stop.set(), sock.close())


@pytest.mark.parametrize("raw", [None, b"HTTP/1.1 400 Bad Request\r\n\r\n", b"\x00" * 64],
                         ids=["http-server", "answers-and-closes", "garbage"])
def test_a_scheduler_address_that_is_not_a_scheduler(raw, tmp_path, capsys):
    pytest.importorskip("distributed")
    _, port, stop = _serve(raw=raw)
    out = tmp_path / "s.jsonl"
    try:
        t0 = time.monotonic()
        rc, so, se = _cli(["sweep", "coupled", "--grid", "omega0=1:2:2", "--t-end", "1",
                           "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out),
                           "--no-progress"], capsys)
        took = time.monotonic() - t0
    finally:
        stop()
    _one_line(rc, se, "--scheduler", "dask scheduler")
    assert so == "" and took < 12, took  # ~3 s: the probe's timeout, not a hang
    assert not out.exists()


# -- settings no point can run: refused before any work -------------------------------------
SETTINGS = [
    (["coupled", "--grid", "omega0=1:2:2", "--set", "h=abc"], "--set h", "(0, 1]"),
    (["axial", "--grid", "tau=1:2:2", "--set", "method=nosuch"], "--set method", "filippov"),
    (["axial", "--grid", "tau=1:2:2", "--set", "h=2"], "--set h", "(0, 1]"),
    (["axial", "--grid", "tau=1:2:2", "--set", "tau=-1"], "--set tau", "(0, 1e6]"),
    (["coupled", "--grid", "omega0=1:2:2", "--set", "frozen=maybe"], "--set frozen", "true"),
    (["coupled", "--grid", "omega0=1:2:2", "--set", "settle=1"], "--set settle", "[0, 0.95]"),
    (["coupled", "--grid", "omega0=1:2:2", "--set", "n=2.5"], "--set n", "integer"),
    (["coupled", "--preset", "field", "--grid", "rpm=30:60:2", "--set", "wob=abc"],
     "--set wob", "N"),
    (["coupled", "--preset", "field", "--grid", "wob=4e4:5e4:2", "--set", "rpm=1e5"],
     "--set rpm", "rev/min"),
    (["cosim", "--grid", "rpm=30:60:2", "--set", "controller=pid"], "--set controller",
     "softspeed"),
    (["cosim", "--grid", "rpm=30:60:2", "--set", "algorithm=newton"], "--set algorithm",
     "jacobi"),
    (["cosim", "--grid", "rpm=30:60:2", "--set", "step=1"], "--set step", "[1e-6, 0.1] s"),
    (["cosim", "--grid", "rpm=30:60:2", "--set", "topdrive.k_soft=-1"],
     "--set topdrive.k_soft", "[1e-6, 1000]"),
    (["cosim", "--grid", "rpm=30:60:2", "--t-end", "1e6"], "--t-end", "(0, 100000] s"),
    (["axial", "--grid", "method=filippov,nosuch"], "--grid method", "smooth"),
    (["axial", "--grid", "h=a,b"], "--grid h", "(0, 1]"),
    (["coupled", "--grid", "omega0=1,fast"], "--grid omega0", "(0.001, 1000]"),
]


@pytest.mark.parametrize("argv, name, allowed", SETTINGS, ids=[" ".join(a[3:]) or a[0]
                                                               for a, _, _ in SETTINGS])
def test_settings_no_point_can_run_are_refused_before_any_work(argv, name, allowed, tmp_path,
                                                              capsys):
    out = tmp_path / "o.jsonl"
    t0 = time.monotonic()
    rc, so, se = _cli(["sweep", *argv, "--out", str(out), "--no-progress"], capsys)
    _one_line(rc, se, f"{name} = ", allowed)
    assert so == "" and not out.exists() and time.monotonic() - t0 < 10


def test_a_sweep_whose_every_point_failed_exits_1(tmp_path, capsys):
    """Values in range for the grid but below the full contact force (31.1 kN) at every
    point: the file records each failure, and the command says that nothing worked."""
    out = tmp_path / "f.jsonl"
    rc, so, se = _cli(["sweep", "coupled", "--preset", "field", "--grid", "wob=1e4,2e4",
                       "--t-end", "1", "--out", str(out), "--no-progress", "--workers", "1",
                       "--json"], capsys)
    _one_line(rc, se, "every point of the sweep failed", "contact force", str(out), code=1)
    assert json.loads(so)["failed"] == 2
    rc, so, se = _cli(["sweep", "coupled", "--preset", "field", "--grid", "wob=1e4,45e3",
                       "--t-end", "1", "--out", str(tmp_path / "g.jsonl"), "--no-progress",
                       "--workers", "1", "--json"], capsys)
    assert rc == 0 and se == "" and json.loads(so)["failed"] == 1


def test_the_summary_counts_the_workers_that_ran(tmp_path):
    pts = build_points([parse_grid("tau=4:5:3")])
    s = run_sweep(SweepSpec("axial", t_end=10.0), pts, tmp_path / "w.jsonl", workers=64,
                  progress=False)
    assert (s.computed, s.workers) == (3, 3)
    s = run_sweep(SweepSpec("axial", t_end=10.0), pts, tmp_path / "w.jsonl", workers=64,
                  resume=True, progress=False)
    assert (s.computed, s.workers) == (0, 0)
    s = run_sweep(SweepSpec("axial", t_end=10.0), pts[:1], tmp_path / "one.jsonl",
                  workers=64, progress=False)
    assert (s.computed, s.workers) == (1, 1)


# -- files that are not sweep files -----------------------------------------------------------
@pytest.mark.parametrize("content", [os.urandom(3000), b"\xff\xfe\x00garbage\n",
                                     b'{"fmu_drill_sweep": 1}\n[1, 2]\n', b"not json\n{}\n"],
                         ids=["random-bytes", "utf16-bom", "array-line", "text-lines"])
def test_binary_or_foreign_sweep_files_are_named(content, tmp_path, capsys):
    f = tmp_path / "x.jsonl"
    f.write_bytes(content)
    rc, so, se = _cli(["regime-map", str(f), "--out", str(tmp_path / "m.png")], capsys)
    _one_line(rc, se, str(f), "sweep file")
    rc, so, se = _cli(["sweep", "coupled", "--grid", "omega0=1:2:2", "--t-end", "1", "--out",
                       str(f), "--resume", "--no-progress"], capsys)
    _one_line(rc, se, "--resume", str(f))
    assert "codec" not in se and "Errno" not in se
    assert f.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.jsonl"]
