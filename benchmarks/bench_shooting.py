"""Benchmark: shooting + Floquet at taubar = 4.5, lambda = 10, vbar0 = 1, Newton to 1e-10.

Target (issue 3): under 0.3 s from a simulated starting guess (a collocation tool in Octave
needs 0.3-0.4 s for one orbit with multipliers on the smoothed equation). Baselines measured
in the same process: the monodromy by finite differences of the history map (2 (m+2) runs of
the core integrator) and a 400-unit simulation measured for its period.

Run: python benchmarks/bench_shooting.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from fmu_drill_analyzers import AxialProblem
from fmu_drill_analyzers.floquet import monodromy_finite_difference
from fmu_drill_analyzers.shooting import shoot, simulate_guess

from fmu_drill.numerics.integrators import simulate
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import AxialParams, MethodOptions

P = AxialParams(4.5, 10.0, 1.0)
PROB = AxialProblem(P)


def timed(fn, repeat=5):
    out, ts = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts)


def main() -> None:
    shoot(PROB)  # compile / warm the caches
    short = 5 * (P.tau + 2.1)  # 5 periods: the guess is ~1e-5 off, Newton has work to do

    def run_short():
        return shoot(PROB, simulate_guess(PROB, t_end=short))

    res_s, t_s = timed(run_short)
    res_d, t_d = timed(lambda: shoot(PROB))
    res_n, t_n = timed(lambda: shoot(PROB, svd=False))
    print(f"shooting + Floquet, tau=4.5 lambda=10 v0=1, m={res_s.diagnostics['m']}, tol 1e-10")
    for name, r, t in (("guess: 5-period simulation", res_s, t_s),
                       ("guess: 30-period simulation (default)", res_d, t_d),
                       ("default, without the SVD diagnostics", res_n, t_n)):
        d = r.diagnostics
        res = ", ".join(f"{x:.1e}" for x in d["residual_history"])
        print(f"  {name:<40s} {t:7.3f} s  (target 0.3 s)  iterations {d['iterations']}, "
              f"residuals [{res}], T = {r.period:.12f}, "
              f"|mu_1 - 1| = {d['multiplier_one_error']:.1e}, "
              f"max |mu| others = {d['max_nontrivial_modulus']:.6f}")
    d = res_s.diagnostics
    print(f"  split of the 5-period case: guess {d['time_guess_s']:.3f} s, Newton "
          f"{d['time_newton_s']:.3f} s, Floquet {d['time_floquet_s']:.3f} s")

    # baselines in the same process
    m = res_d.diagnostics["m"]
    th = -P.tau + P.tau / m * np.arange(m + 1)
    y = np.interp(np.mod(th, res_d.period), res_d.orbit_t, res_d.orbit_w2)
    b = np.array(res_d.diagnostics["history_breaks"])
    free = AxialProblem(P, constraint=False)

    def fd():
        M = monodromy_finite_difference(free, y, res_d.orbit_w1[0], res_d.period, b)
        return np.linalg.eigvals(M)

    mu_fd, t_fd = timed(fd, repeat=1)
    (ms, t_sim) = timed(lambda: measure(simulate(P, MethodOptions(), t_end=400.0)), repeat=3)
    print("baselines (same process):")
    print(f"  finite-difference monodromy ({2 * (m + 2)} runs) + eig  {t_fd:7.3f} s   "
          f"ratio to shooting+Floquet {t_fd / t_s:6.1f}x")
    print(f"  400-unit simulation + measure                 {t_sim:7.3f} s   "
          f"ratio {t_sim / t_s:6.1f}x  (period {ms.period:.12f}, "
          f"shooting - simulation = {res_s.period - ms.period:.1e})")


if __name__ == "__main__":
    main()
