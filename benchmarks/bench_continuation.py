"""Benchmark: the whole axial branch from the Hopf point to the threshold (lambda = 10,
v0 = 1, Filippov) by pseudo-arclength continuation, >= 100 points with multipliers, target
< 10 s; baseline in the same run: natural continuation (shooting from the previous cycle,
``shooting.continuation``) over the same delays with the same history mesh.

    python benchmarks/bench_continuation.py
"""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from analyzers.continuation import Settings, continue_branch
from analyzers.problem import AxialProblem
from analyzers.shooting import continuation as natural
from fmu_drill.physics.axial import AxialParams


def main() -> None:
    cfg = Settings(m=100)
    continue_branch(10.0, 1.0, p_max=3.0, settings=Settings(m=100, max_points=5))  # JIT warm-up
    t0 = time.perf_counter()
    br = continue_branch(10.0, 1.0, settings=cfg)
    t_arc = time.perf_counter() - t0
    n = len(br.points)
    print(f"pseudo-arclength: {n} points with multipliers, Hopf {br.hopf.tau:.10f} -> "
          f"threshold {br.threshold.value:.5f} (bracket {br.threshold.bracket[0]:.5f}.."
          f"{br.threshold.bracket[1]:.5f}), {t_arc:.2f} s total "
          f"(branch {br.timings['branch_s']:.2f} s, threshold {br.timings['threshold_s']:.2f} s)"
          f" -> {'OK' if n >= 100 and t_arc < 10 else 'MISSED'} (target >= 100 points, < 10 s)")
    taus = np.array([p.tau for p in br.points if p.tau > 2.25])
    taus = np.unique(np.round(taus, 10))
    t0 = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        res = natural(AxialProblem(AxialParams(float(taus[0]), 10.0, 1.0)), taus, m=100,
                      svd=False)
    t_nat = time.perf_counter() - t0
    ok = sum(r.converged for r in res)
    print(f"natural continuation (shooting from the previous cycle, same delays, m = 100): "
          f"{ok}/{taus.size} converged, {t_nat:.2f} s; ratio natural/arclength "
          f"{t_nat / max(br.timings['branch_s'], 1e-9):.2f} (branch time only)")


if __name__ == "__main__":
    main()
