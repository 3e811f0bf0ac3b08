"""What a sweep's size costs (issue 15, item 9; docs/studies.md "Size and memory").

1. **Points**: building a grid of N points (``build_points``), checking their names and
   kinds (``check_points``) and hashing them for the header (``header``): seconds and the
   peak RSS of a fresh process, for N = 1e4, 1e5, 1e6 (the cap); cost per point (linear).
2. **Resume**: ``prepare_output`` on a file of N finished records (one flag per point kept):
   seconds and peak RSS, N = 1e4, 1e5.
3. **One long point**: an axial point with t_end = 1e5 in a fresh process, as the sweep now
   runs it (a trailing window of the record) and with the whole record kept (what a point did
   before), peak RSS (``wait4``) and wall time of each, and their ratio.

Run: python benchmarks/bench_sweep_size.py [--max 1e6] [--skip-point]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmu_drill.studies.sweep import (
    SweepSpec,
    build_points,
    check_points,
    header,
    parse_grid,
    prepare_output,
)

POINT = """
import sys, time
from fmu_drill.studies.sweep import SweepSpec, run_point
import fmu_drill.studies.sweep_models as m
keep_all = sys.argv[1] == "all"
if keep_all:  # the record kept whole, as a sweep point did before
    from fmu_drill.numerics import integrators
    real = integrators.AxialIntegrator
    integrators.AxialIntegrator = lambda *a, keep=None, keep_nodes=None, **k: real(*a, **k)
t0 = time.perf_counter()
rec = run_point(SweepSpec("axial"), 0, {"tau": 4.5, "t_end": 1e5})
print(rec["error"], rec["period"], time.perf_counter() - t0)
"""


def points_cost(n: int) -> dict:
    side = int(round(n ** 0.5))
    spec = SweepSpec("axial")
    t0 = time.perf_counter()
    pts = build_points([parse_grid(f"tau=1:2:{side}"), parse_grid(f"lambda=1:2:{n // side}")])
    check_points(spec, pts)
    head = header(spec, pts)
    dt = time.perf_counter() - t0
    return {"points": len(pts), "seconds": dt, "us_per_point": 1e6 * dt / len(pts),
            "hash": head["points_hash"]}


def resume_cost(n: int, folder: Path) -> dict:
    spec = SweepSpec("axial")
    pts = build_points([parse_grid(f"tau=1:2:{n}")])
    head = header(spec, pts)
    path = folder / f"resume-{n}.jsonl"
    with open(path, "w") as f:
        f.write(json.dumps(head) + "\n")
        for i in range(n):
            f.write(json.dumps({"index": i, "params": pts[i], "error": None, "period": 6.59,
                                "w1_min": -4.1, "w2_max": 3.1, "elapsed": 0.01}) + "\n")
    t0 = time.perf_counter()
    done = prepare_output(path, head, pts, resume=True)
    dt = time.perf_counter() - t0
    assert len(done) == n
    return {"records": n, "file_MB": path.stat().st_size / 2**20, "seconds": dt}


def in_child(kind: str, n: int) -> dict:
    """Run one case in a fresh process (this script with --child): its result and peak RSS."""
    proc = subprocess.Popen([sys.executable, __file__, "--child", kind, str(n)],
                            stdout=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    res = json.loads(proc.stdout.read())
    res["peak_rss_MB"] = usage.ru_maxrss / 1024
    return res


def point_cost(keep: str) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", POINT, keep], stdout=subprocess.PIPE,
                            text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    out = proc.stdout.read().split()
    return {"keep": keep, "wall_s": time.perf_counter() - t0, "peak_rss_MB":
            usage.ru_maxrss / 1024, "period": float(out[1]), "run_s": float(out[2])}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max", type=float, default=1e6, help="largest grid (1e6, the cap)")
    ap.add_argument("--skip-point", action="store_true", help="skip the long-point runs")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        kind, n = args.child[0], int(args.child[1])
        with tempfile.TemporaryDirectory() as d:
            res = points_cost(n) if kind == "points" else resume_cost(n, Path(d))
        print(json.dumps(res))
        return
    print(f"load average {os.getloadavg()[0]:.2f}; each case in a fresh process (peak RSS "
          "includes the imports, ~100 MB)")
    for n in [n for n in (10**4, 10**5, 10**6) if n <= args.max]:
        r = in_child("points", n)
        print(f"points {r['points']:>8}: {r['seconds']:.2f} s ({r['us_per_point']:.1f} us a "
              f"point), peak RSS {r['peak_rss_MB']:.0f} MB")
    for n in (10**4, 10**5):
        r = in_child("resume", n)
        print(f"resume {r['records']:>7} records ({r['file_MB']:.1f} MB): "
              f"{r['seconds']:.2f} s, peak RSS {r['peak_rss_MB']:.0f} MB")
    if not args.skip_point:
        window, whole = point_cost("window"), point_cost("all")
        for r in (window, whole):
            print(f"axial point t_end 1e5, record {r['keep']:>6}: peak RSS "
                  f"{r['peak_rss_MB']:.0f} MB, run {r['run_s']:.1f} s (process "
                  f"{r['wall_s']:.1f} s), period {r['period']:.12f}")
        print(f"ratios whole/window: RSS {whole['peak_rss_MB'] / window['peak_rss_MB']:.1f}, "
              f"run time {whole['run_s'] / window['run_s']:.1f}; period difference "
              f"{abs(whole['period'] - window['period']):.1e}")


if __name__ == "__main__":
    main()
