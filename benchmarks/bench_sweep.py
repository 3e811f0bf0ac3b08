"""Benchmark of the sweep runner (issue 10, item 7).

A 64-point coupled-model sweep (omega0 = 1..4 x v0 = 0.5..1.5, 8 x 8, anti-resonance base,
t_end = 300, the preset's run length), run in the same process:

1. with 1 worker (in this process) and with a local pool of 2: speed-up T1/T2
   (target >= 1.8 on 2 cores);
2. on a dask.distributed LocalCluster with 2 worker processes (1 thread each), started before
   the timing (its start-up is printed apart): overhead T_dask/T_pool - 1 (target <= 15 %);
   baseline in the same run: a second LocalCluster whose workers keep the allocator as dask's
   nanny leaves it (``run_sweep(tune_workers=False)``: MALLOC_TRIM_THRESHOLD_ set, so glibc's
   mmap threshold is frozen at 128 KiB and every numpy temporary above it is a fresh mmap).

Each timed run is a whole ``run_sweep`` call: pool start (or client connect), loading the
compiled kernels in the workers, every point, writing and fsyncing every line. A round runs
the four configurations forwards and then backwards (A B C D D C B A), so that a drift of the
machine's speed that is linear over a round cancels in every ratio; a round's ratio is the ratio
of the two runs' sums, the headline the ratio of the sums over all rounds (the estimate with
the least variance), with the rounds' range beside it. The results of all runs must be equal
(checked).

The speed of this VM's vCPUs drifts by itself (another tenant's load on the host): a fixed
compiled loop timed before every run gives the spread of the machine's speed during the
benchmark, printed with the results (on 2026-12-20 it moved between 1.0 and 1.6x its best
within 30 s on an idle guest). Ratios within a round are trustworthy to about the spread
between neighbouring runs, not better.

On a shared machine wall-clock ratios move with the other load (the load average is
printed). So the CPU time of every run is accounted as well, which the other load does not
change much: this process (all its threads: client, the LocalCluster's scheduler and nannies)
plus the pool's workers (getrusage of the reaped children) or the dask worker processes
(psutil). From it: the runner's CPU overhead against the serial run, and the speed-up that
2 free cores would give, ``cpu_1 / max(cpu_total/2, cpu_parent)`` (an estimate that assumes
the points split evenly; 64 points of similar cost do).

Run: python benchmarks/bench_sweep.py [--rounds 3] [--t-end 300] [--side 8]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from fmu_drill.studies.sweep import (
    SweepSpec,
    build_points,
    comparable,
    load_sweep,
    parse_grid,
    run_sweep,
    warm,
)


def _calibration_loop(n):
    x = 0.0
    for i in range(n):
        x = x * 0.999999 + (i % 7) * 1e-3
    return x


def machine_speed(fn, n: int = 5_000_000) -> float:
    """Seconds of CPU time of a fixed compiled loop (the machine's speed now, one core)."""
    c0 = time.process_time()
    fn(n)
    return time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="rounds of A B C D D C B A (2)")
    ap.add_argument("--t-end", type=float, default=300.0)
    ap.add_argument("--side", type=int, default=8, help="grid side (side^2 points)")
    args = ap.parse_args()
    import logging

    from distributed import LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)  # no INFO lines at close

    from fmu_drill.jit import njit

    calib = njit(_calibration_loop)
    calib(10)
    speeds = []
    spec = SweepSpec("coupled", t_end=args.t_end)
    n = args.side
    points = build_points([parse_grid(f"omega0=1:4:{n}"), parse_grid(f"v0=0.5:1.5:{n}")])
    print(f"{len(points)}-point coupled sweep, t_end = {args.t_end:g}, cores: "
          f"{os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    warm(spec)
    import psutil
    from distributed import Client

    clusters, procs = {}, {}
    for key in ("tuned", "raw"):
        t0 = time.perf_counter()
        clusters[key] = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=":0", silence_logs=40)
        print(f"LocalCluster start-up (2 worker processes): {time.perf_counter() - t0:.2f} s "
              "(not in the timings)")
        client = Client(clusters[key].scheduler_address)
        procs[key] = [psutil.Process(pid) for pid in client.run(os.getpid).values()]
        client.run(warm, spec)  # the cluster is long-lived: its workers load the compiled
        client.close()  # kernels once, as the local pool's fork inherits them from here

    def cpu_now(key=None):
        ch = resource.getrusage(resource.RUSAGE_CHILDREN)
        dk = sum(sum(p.cpu_times()[:2]) for p in procs[key]) if key else 0.0
        return time.process_time(), ch.ru_utime + ch.ru_stime, dk

    c0, t0 = cpu_now("tuned")[2], time.perf_counter()
    time.sleep(5.0)
    idle = (cpu_now("tuned")[2] - c0) / (time.perf_counter() - t0)
    print(f"idle dask workers use {idle:.3f} CPU s per s together (heartbeats, monitors)")
    # "dask 2 workers" is run_sweep's dask path as users get it (each worker's allocator
    # tuned, sweep.tune_allocator); "dask, raw allocator" leaves the workers as dask's nanny
    # starts them (MALLOC_TRIM_THRESHOLD_ set, glibc's mmap threshold frozen at 128 KiB)
    runs = {"1 worker": {"workers": 1}, "pool of 2": {"workers": 2},
            "dask 2 workers": {"scheduler": clusters["tuned"].scheduler_address},
            "dask, raw allocator": {"scheduler": clusters["raw"].scheduler_address,
                                    "tune_workers": False}}
    which = {"dask 2 workers": "tuned", "dask, raw allocator": "raw"}
    times: dict[str, list[float]] = {k: [] for k in runs}
    cpus: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}  # (parent, workers)
    ref = None
    try:
        with tempfile.TemporaryDirectory() as d:
            for r in range(args.rounds):
                order = list(runs) + list(runs)[::-1]
                for j, name in enumerate(order):
                    speeds.append(machine_speed(calib))
                    out = Path(d) / f"{r}-{j}-{name.replace(' ', '_').replace(',', '')}.jsonl"
                    c0 = cpu_now(which.get(name))
                    s = run_sweep(spec, points, out, progress=False, **runs[name])
                    c1 = cpu_now(which.get(name))
                    times[name].append(s.wall_time)
                    wk = c1[2] - c0[2] if name in which else c1[1] - c0[1]
                    cpus[name].append((c1[0] - c0[0], wk))
                    recs = [comparable(x) for x in load_sweep(out)[1]]
                    if ref is None:
                        ref = recs
                    assert recs == ref, f"{name}: results differ from the first run"
                    assert s.failed == 0 and len(recs) == len(points)
                rt = {k: sum(times[k][-2:]) for k in runs}  # this round's two runs each
                t1, t2, td, tr = (rt[k] / 2 for k in runs)
                print(f"round {r + 1} ({' -> '.join(order)}), mean of two runs: 1 worker "
                      f"{t1:.2f} s, pool of 2 {t2:.2f} s, dask {td:.2f} s, dask raw {tr:.2f} s; "
                      f"speed-up {t1 / t2:.2f}, dask overhead {100 * (td / t2 - 1):+.1f} % "
                      f"(raw {100 * (tr / t2 - 1):+.1f} %)", flush=True)
    finally:
        for c in clusters.values():
            c.close()
    med = {k: statistics.median(v) for k, v in times.items()}
    tot = {k: sum(v) for k, v in times.items()}

    def per_round(a, b):
        return [sum(times[a][2 * r:2 * r + 2]) / sum(times[b][2 * r:2 * r + 2])
                for r in range(args.rounds)]

    sp = per_round("1 worker", "pool of 2")
    ov = [x - 1 for x in per_round("dask 2 workers", "pool of 2")]
    ovr = [x - 1 for x in per_round("dask, raw allocator", "pool of 2")]
    sp_all = tot["1 worker"] / tot["pool of 2"]
    ov_all = tot["dask 2 workers"] / tot["pool of 2"] - 1
    ovr_all = tot["dask, raw allocator"] / tot["pool of 2"] - 1
    best_speed = min(speeds)
    sq = sorted(x / best_speed for x in speeds)
    print(f"machine speed before each run (a fixed compiled loop, CPU time over its best): "
          f"median {statistics.median(sq):.2f}, max {sq[-1]:.2f} ({len(sq)} samples)")
    print(f"median: 1 worker {med['1 worker']:.2f} s, pool of 2 {med['pool of 2']:.2f} s, "
          f"dask {med['dask 2 workers']:.2f} s")
    print(f"SPEED-UP 2 workers vs 1: {sp_all:.2f} over all runs (rounds "
          f"{min(sp):.2f}-{max(sp):.2f}; target >= 1.8)")
    print(f"DASK OVERHEAD vs local pool: {100 * ov_all:+.1f} % over all runs (rounds "
          f"{100 * min(ov):+.1f} .. {100 * max(ov):+.1f} %; target <= 15 %)")
    print(f"  baseline, workers as dask's nanny starts them (allocator not tuned): "
          f"{100 * ovr_all:+.1f} % (rounds {100 * min(ovr):+.1f} .. {100 * max(ovr):+.1f} %)")
    best = {k: min(v) for k, v in times.items()}
    print(f"best: 1 worker {best['1 worker']:.2f} s, pool of 2 {best['pool of 2']:.2f} s, "
          f"dask {best['dask 2 workers']:.2f} s: speed-up "
          f"{best['1 worker'] / best['pool of 2']:.2f}"
          f", dask overhead {100 * (best['dask 2 workers'] / best['pool of 2'] - 1):+.1f} %")
    cm = {k: (statistics.median(a for a, _ in v), statistics.median(b for _, b in v))
          for k, v in cpus.items()}
    c1 = sum(cm["1 worker"])
    print("CPU time (median; parent + workers): " + ", ".join(
        f"{k} {a:.2f} + {b:.2f} = {a + b:.2f} s" for k, (a, b) in cm.items()))
    for k in ("pool of 2", "dask 2 workers", "dask, raw allocator"):
        a, b = cm[k]
        est = c1 / max((a + b) / 2, a)
        print(f"  {k}: CPU overhead {100 * ((a + b) / c1 - 1):+.1f} % of the serial run; "
              f"speed-up on 2 free cores (estimate) {est:.2f}")
    da, db = cm["dask 2 workers"]
    pa, pb = cm["pool of 2"]
    bg = idle * statistics.median(times["dask 2 workers"])
    print(f"  dask against the pool, CPU: {100 * ((da + db) / (pa + pb) - 1):+.1f} %; without "
          f"the idle background over the (loaded) wall time ({bg:.2f} s): "
          f"{100 * ((da + db - bg) / (pa + pb) - 1):+.1f} %")
    print(f"all {2 * len(runs) * args.rounds} runs gave equal results; load average now "
          f"{os.getloadavg()[0]:.2f}")
    print(json.dumps({"points": len(points), "times": times, "cpu": cpus, "speedup": sp_all,
                      "speedup_rounds": sp, "dask_overhead": ov_all, "dask_overhead_rounds": ov,
                      "dask_overhead_raw_allocator": ovr_all, "machine_speed": speeds}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
