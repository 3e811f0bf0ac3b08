"""Benchmark: the whole axial branch from the Hopf point to the threshold (lambda = 10,
v0 = 1, Filippov) by pseudo-arclength continuation, >= 100 points with multipliers, target
< 10 s; baseline in the same run: natural continuation (shooting from the previous cycle,
``shooting.continuation``) over the same delays with the same history mesh.

Wall and CPU time (``time.process_time``) are both printed: the machine is shared, and the
CPU time is much less sensitive to the load than the wall time.

    python benchmarks/bench_continuation.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from fmu_drill_analyzers.continuation import Settings, continue_branch
from fmu_drill_analyzers.problem import AxialProblem
from fmu_drill_analyzers.shooting import continuation as natural
from threadpoolctl import threadpool_limits

from fmu_drill.physics.axial import AxialParams


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1, help="runs of the branch (best taken)")
    args = ap.parse_args()
    cfg = Settings(m=100)
    continue_branch(10.0, 1.0, p_max=3.0, settings=Settings(m=100, max_points=5))  # JIT warm-up
    runs = [timed(lambda: continue_branch(10.0, 1.0, settings=cfg)) for _ in range(args.repeat)]
    br, t_arc, c_arc = min(runs, key=lambda r: r[1])
    n = len(br.points)
    print(f"pseudo-arclength: {n} points with multipliers, Hopf {br.hopf.value:.10f} -> "
          f"threshold {br.threshold.value:.5f} (bracket {br.threshold.bracket[0]:.5f}.."
          f"{br.threshold.bracket[1]:.5f}), {t_arc:.2f} s wall, {c_arc:.2f} s CPU "
          f"(branch {br.timings['branch_s']:.2f} s, threshold {br.timings['threshold_s']:.2f} s;"
          f" {br.timings['map_runs']} map runs, {br.timings['jacobians']} Jacobians)"
          f" -> {'OK' if n >= 100 and t_arc < 10 else 'MISSED'} (target >= 100 points, < 10 s)")
    taus = np.array([p.value for p in br.points if p.value > 2.25])
    taus = np.unique(np.round(taus, 10))

    def nat():
        with threadpool_limits(limits=1, user_api="blas"):
            return natural(AxialProblem(AxialParams(float(taus[0]), 10.0, 1.0)), taus, m=100,
                           svd=False)

    res, t_nat, c_nat = timed(nat)
    ok = sum(r.converged for r in res)
    print(f"natural continuation (shooting from the previous cycle, same delays, m = 100): "
          f"{ok}/{taus.size} converged, {t_nat:.2f} s wall, {c_nat:.2f} s CPU; ratio "
          f"natural/arclength {t_nat / max(t_arc, 1e-9):.2f} wall, "
          f"{c_nat / max(c_arc, 1e-9):.2f} CPU")


if __name__ == "__main__":
    main()
