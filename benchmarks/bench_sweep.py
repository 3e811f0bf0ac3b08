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
compiled kernels in the workers, every point, writing and fsyncing every line. The four
runs are repeated in rounds (order rotated each round) and the medians, the best times and
the per-round ratios are printed; the results of all runs must be equal (checked).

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=300.0)
    ap.add_argument("--side", type=int, default=8, help="grid side (side^2 points)")
    args = ap.parse_args()
    from distributed import LocalCluster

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
                order = list(runs)[r % 4:] + list(runs)[:r % 4]
                for name in order:
                    out = Path(d) / f"{r}-{name.replace(' ', '_').replace(',', '')}.jsonl"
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
                t1, t2, td, tr = (times[k][-1] for k in runs)
                print(f"round {r + 1} ({' -> '.join(order)}): 1 worker {t1:.2f} s, pool of 2 "
                      f"{t2:.2f} s, dask {td:.2f} s, dask raw {tr:.2f} s; speed-up "
                      f"{t1 / t2:.2f}, dask overhead {100 * (td / t2 - 1):+.1f} % (raw "
                      f"{100 * (tr / t2 - 1):+.1f} %)", flush=True)
    finally:
        for c in clusters.values():
            c.close()
    med = {k: statistics.median(v) for k, v in times.items()}
    sp = [a / b for a, b in zip(times["1 worker"], times["pool of 2"], strict=True)]
    ov = [a / b - 1 for a, b in zip(times["dask 2 workers"], times["pool of 2"], strict=True)]
    print(f"median: 1 worker {med['1 worker']:.2f} s, pool of 2 {med['pool of 2']:.2f} s, "
          f"dask {med['dask 2 workers']:.2f} s")
    print(f"speed-up 2 workers vs 1: median {statistics.median(sp):.2f} (rounds "
          f"{min(sp):.2f}-{max(sp):.2f}; target >= 1.8)")
    print(f"dask overhead vs local pool: median {100 * statistics.median(ov):+.1f} % (rounds "
          f"{100 * min(ov):+.1f} .. {100 * max(ov):+.1f} %; target <= 15 %)")
    ovr = [a / b - 1 for a, b in zip(times["dask, raw allocator"], times["pool of 2"],
                                     strict=True)]
    print(f"  baseline, workers as dask's nanny starts them (allocator not tuned): median "
          f"{100 * statistics.median(ovr):+.1f} % (rounds {100 * min(ovr):+.1f} .. "
          f"{100 * max(ovr):+.1f} %)")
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
    print(f"all {len(runs) * args.rounds} runs gave equal results; load average now "
          f"{os.getloadavg()[0]:.2f}")
    print(json.dumps({"points": len(points), "times": times, "cpu": cpus, "speedup": sp,
                      "dask_overhead": ov, "dask_overhead_raw_allocator": ovr}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
