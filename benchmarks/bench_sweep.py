"""Benchmark of the sweep runner (issue 10, item 7).

A 64-point coupled-model sweep (omega0 = 1..4 x v0 = 0.5..1.5, 8 x 8, anti-resonance base,
t_end = 300, the preset's run length), in two phases, each run a whole ``run_sweep`` call
(pool start or client connect, every point, writing and fsyncing every line), the results of
every run checked equal:

1. **speed-up**: 1 worker (in this process) and a local pool of 2, T1/T2 (target >= 1.8 on 2
   cores). No dask cluster exists during this phase: an idle LocalCluster's scheduler runs in
   this process and its nannies and workers beside it (0.06-0.07 CPU s per s), and keeping
   two of them alive during the local runs, as this benchmark did until 2026-12-20, took that
   CPU from the pool and lowered the measured speed-up from 2.04 to 1.70-1.78.
2. **dask overhead**: the pool of 2 against a dask.distributed LocalCluster with 2 worker
   processes (1 thread each), T_dask/T_pool - 1 (target <= 15 %): the workers as
   ``fmu-drill sweep --scheduler`` prepares them (allocator tuned, statistical profiler
   paused for the sweep), and as its baseline a cluster whose workers stay as dask's nanny
   starts them (``run_sweep(tune_workers=False)``: MALLOC_TRIM_THRESHOLD_ set, glibc's mmap
   threshold frozen at 128 KiB, every numpy temporary above it a fresh mmap; the profiler
   sampling every 10 ms). Each dask run starts its
   own cluster and warms its workers before the timing (start-up printed apart: a cluster is
   long-lived) and closes it after, so no cluster is alive during a pool run and only the
   timed one during a dask run (its idle background is part of its cost).

Each phase runs in rounds that go forwards and then backwards (A B B A, A B C C B A), so that a
drift of the machine's speed that is linear over a round cancels in every ratio; a round's
ratio is that of its sums, the headline the ratio of the sums over all rounds (the estimate
with the least variance), with the rounds' range beside it.

The speed of this VM's vCPUs drifts by itself (another tenant's load on the host): a fixed
compiled loop timed before every run gives the spread of the machine's speed during the
benchmark, printed with the results (on 2026-12-20 it moved between 1.0 and 1.6x its best
within 30 s on an idle guest, up to 2x during a benchmark). Ratios are trustworthy to about
the spread between neighbouring runs, not better.

CPU time is accounted too: this process (all its threads: client, scheduler) plus the pool's
workers (getrusage of the reaped children) or the dask worker processes (psutil).

Run: python benchmarks/bench_sweep.py [--rounds 2] [--t-end 300] [--side 8]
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
    prepare_worker,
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


def _cluster(spec, tuned: bool):
    """A started and warmed LocalCluster of 2 one-thread worker processes, its worker
    processes (psutil) and its start-up time [s]."""
    import psutil
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cl = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=40)
    with Client(cl.scheduler_address) as client:
        procs = [psutil.Process(pid) for pid in client.run(os.getpid).values()]
        client.run(prepare_worker if tuned else warm, spec)  # kernels loaded, as a
        # long-lived cluster has them (the local pool's fork inherits them from here)
    return cl, procs, time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="rounds of each phase (2)")
    ap.add_argument("--t-end", type=float, default=300.0)
    ap.add_argument("--side", type=int, default=8, help="grid side (side^2 points)")
    args = ap.parse_args()
    import logging

    logging.getLogger("distributed").setLevel(logging.WARNING)  # no INFO lines at close
    from fmu_drill.jit import njit

    calib = njit(_calibration_loop)
    calib(10)
    speeds: list[float] = []
    spec = SweepSpec("coupled", t_end=args.t_end)
    n = args.side
    points = build_points([parse_grid(f"omega0=1:4:{n}"), parse_grid(f"v0=0.5:1.5:{n}")])
    print(f"{len(points)}-point coupled sweep, t_end = {args.t_end:g}, cores: "
          f"{os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    warm(spec)
    runs = {"1 worker": {"workers": 1}, "pool of 2": {"workers": 2},
            "dask 2 workers": {"tune_workers": True},
            "dask, raw allocator": {"tune_workers": False}}
    times: dict[str, list[float]] = {k: [] for k in runs}
    cpus: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}  # (parent, workers)
    startups: list[float] = []
    idle: list[float] = []
    ref = None

    def one(name: str, out: Path) -> None:
        nonlocal ref
        speeds.append(machine_speed(calib))
        kw = dict(runs[name])
        cl = procs = None
        if name.startswith("dask"):
            cl, procs, st = _cluster(spec, kw["tune_workers"])
            startups.append(st)
            kw["scheduler"] = cl.scheduler_address
        try:
            def cpu():
                ch = resource.getrusage(resource.RUSAGE_CHILDREN)
                dk = sum(sum(p.cpu_times()[:2]) for p in procs) if procs else 0.0
                return time.process_time(), ch.ru_utime + ch.ru_stime, dk

            if procs and not idle:  # once: the idle background of a warmed cluster
                c0, w0 = cpu()[2], time.perf_counter()
                time.sleep(3.0)
                idle.append((cpu()[2] - c0) / (time.perf_counter() - w0))
            c0 = cpu()
            s = run_sweep(spec, points, out, progress=False, **kw)
            c1 = cpu()
        finally:
            if cl is not None:
                cl.close()
        times[name].append(s.wall_time)
        cpus[name].append((c1[0] - c0[0], c1[2] - c0[2] if procs else c1[1] - c0[1]))
        recs = [comparable(x) for x in load_sweep(out)[1]]
        if ref is None:
            ref = recs
        assert recs == ref, f"{name}: results differ from the first run"
        assert s.failed == 0 and len(recs) == len(points)

    def per_round(a: list[float], b: list[float]) -> list[float]:
        """Ratio of each round's sums (two runs of each configuration a round)."""
        return [sum(a[2 * r:2 * r + 2]) / sum(b[2 * r:2 * r + 2]) for r in range(args.rounds)]

    with tempfile.TemporaryDirectory() as d:
        j = 0
        for phase, names in (("speed-up", ["1 worker", "pool of 2"]),
                             ("dask overhead", ["pool of 2", "dask 2 workers",
                                                "dask, raw allocator"])):
            base = len(times["pool of 2"])
            for r in range(args.rounds):
                order = names + names[::-1]
                for name in order:
                    j += 1
                    one(name, Path(d) / f"{j}.jsonl")
                rt = {k: sum(times[k][-2:]) / 2 for k in names}
                print(f"{phase} round {r + 1} ({' -> '.join(order)}), mean of two runs: "
                      + ", ".join(f"{k} {v:.2f} s" for k, v in rt.items()), flush=True)
            if phase == "speed-up":
                pool_phase1 = times["pool of 2"][base:]
                times["pool of 2"] = []  # phase 2 has its own pool runs (its rounds' ratios)
    tot = {k: sum(v) for k, v in times.items()}
    sp_r = per_round(times["1 worker"], pool_phase1)
    sp_all = tot["1 worker"] / sum(pool_phase1)
    ov_r = [x - 1 for x in per_round(times["dask 2 workers"], times["pool of 2"])]
    ovr_r = [x - 1 for x in per_round(times["dask, raw allocator"], times["pool of 2"])]
    ov_all = tot["dask 2 workers"] / tot["pool of 2"] - 1
    ovr_all = tot["dask, raw allocator"] / tot["pool of 2"] - 1
    sq = sorted(x / min(speeds) for x in speeds)
    print(f"LocalCluster start-up and warm-up (2 worker processes, not in the timings): "
          f"{statistics.median(startups):.2f} s (median of {len(startups)}); idle warmed "
          f"workers use {idle[0]:.3f} CPU s per s together (heartbeats, monitors, profiler)")
    print(f"machine speed before each run (a fixed compiled loop, CPU time over its best): "
          f"median {statistics.median(sq):.2f}, max {sq[-1]:.2f} ({len(sq)} samples)")
    med = {k: statistics.median(v) for k, v in times.items() if v}
    print("median: " + ", ".join(f"{k} {v:.2f} s" for k, v in med.items()))
    print(f"SPEED-UP 2 workers vs 1: {sp_all:.2f} over all runs (rounds "
          f"{min(sp_r):.2f}-{max(sp_r):.2f}; target >= 1.8)")
    print(f"DASK OVERHEAD vs local pool: {100 * ov_all:+.1f} % over all runs (rounds "
          f"{100 * min(ov_r):+.1f} .. {100 * max(ov_r):+.1f} %; target <= 15 %)")
    print(f"  baseline, workers as dask's nanny starts them (allocator, profiler): "
          f"{100 * ovr_all:+.1f} % (rounds {100 * min(ovr_r):+.1f} .. "
          f"{100 * max(ovr_r):+.1f} %)")
    cm = {k: (statistics.median(a for a, _ in v), statistics.median(b for _, b in v))
          for k, v in cpus.items()}
    c1 = sum(cm["1 worker"])
    print("CPU time (median; parent + workers): " + ", ".join(
        f"{k} {a:.2f} + {b:.2f} = {a + b:.2f} s" for k, (a, b) in cm.items()))
    for k in ("pool of 2", "dask 2 workers", "dask, raw allocator"):
        a, b = cm[k]
        print(f"  {k}: CPU overhead {100 * ((a + b) / c1 - 1):+.1f} % of the serial run")
    print(f"all {sum(len(v) for v in times.values()) + len(pool_phase1)} runs gave equal "
          f"results; load average now {os.getloadavg()[0]:.2f}")
    print(json.dumps({"points": len(points), "times": times, "pool_phase1": pool_phase1,
                      "cpu": cpus, "speedup": sp_all,
                      "speedup_rounds": sp_r, "dask_overhead": ov_all,
                      "dask_overhead_rounds": ov_r, "dask_overhead_raw_allocator": ovr_all,
                      "machine_speed": speeds, "cluster_startup": startups}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
