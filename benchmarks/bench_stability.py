"""What the stability analysis costs (issue 17 item 6; docs/stability.md "Cost").

* One certified root set (rightmost roots up to 20 Hz, Newton to 1e-10, the argument
  principle's count) of well-3km, well-5km and the J well (wall friction: 29 segments a
  family) from the preset (the linearization included): median of 5, wall and CPU time;
  beside it, for scale, 10 s of the in-process simulation of the same preset (fused loop,
  1 ms) in the same process.
* A 40 x 40 map (rpm 40-160 x wob 35-80 kN, well-3km, SoftSpeed, coupled, roots up to
  10 Hz) on 2 worker processes, and the first 4 rows of it on 1 process (the ratio: the
  pool's speed-up on this machine).

Run: python benchmarks/bench_stability.py [--size 40] [--fmax 10]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from fmu_drill.numerics.drilling_system import DrillingSystem
from fmu_drill.numerics.stability import linear_from_preset
from fmu_drill.physics.string import as_preset
from fmu_drill.studies.stability_map import MapSpec, stability_map


def _timed(f, n=5):
    w, c = [], []
    for _ in range(n):
        t0, p0 = time.perf_counter(), time.process_time()
        out = f()
        w.append(time.perf_counter() - t0)
        c.append(time.process_time() - p0)
    return statistics.median(w), statistics.median(c), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=40)
    ap.add_argument("--fmax", type=float, default=10.0)
    a = ap.parse_args()
    print(f"load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name in ("well-3km", "well-5km", "well-j-2500"):
        p = as_preset(name)
        linear_from_preset(p).roots(20.0)  # warm (the preset's first mode for SoftSpeed)
        w, c, rs = _timed(lambda p=p: linear_from_preset(p).roots(20.0))
        print(f"{name}: one certified root set to 20 Hz: {w:.3f} s wall, {c:.3f} s CPU "
              f"({rs.roots.size} roots, {rs.unstable_count} unstable, certified "
              f"{rs.certified}, {rs.points} contour points)")
        sys_ = DrillingSystem.from_preset(p)
        sys_.run(0.1)  # compile
        t0 = time.process_time()
        sys_.run(sys_.t + 10.0)
        print(f"  for scale: 10 s of simulation of it {time.process_time() - t0:.3f} s CPU")
    n = a.size
    spec = MapSpec("well-3km", "rpm", tuple(np.linspace(40, 160, n)), "wob",
                   tuple(np.linspace(35e3, 80e3, n)), fmax=a.fmax)
    t0 = time.perf_counter()
    m = stability_map(spec, workers=2)
    wall2 = time.perf_counter() - t0
    part = MapSpec("well-3km", "rpm", spec.xs, "wob", spec.ys[:4], fmax=a.fmax)
    t0, p0 = time.perf_counter(), time.process_time()
    m1 = stability_map(part, workers=1)
    wall1 = (time.perf_counter() - t0) * n / 4
    cpu1 = (time.process_time() - p0) * n / 4
    same = np.array_equal(m1["rmax"], m["rmax"][:4])
    print(f"{n} x {n} map to {a.fmax:g} Hz on 2 workers: {wall2:.1f} s wall "
          f"({wall2 / n / n * 1e3:.1f} ms a point; {int(np.sum(~m['certified']))} not "
          f"certified); one process, scaled from 4 rows: {wall1:.1f} s wall, {cpu1:.1f} s "
          f"CPU; pool speed-up {wall1 / wall2:.2f}; rows equal: {same}")


if __name__ == "__main__":
    main()
