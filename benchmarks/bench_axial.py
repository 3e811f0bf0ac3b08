"""Benchmark: ``axial simulate`` at tau = 4.5, lambda = 10, v0 = 1 on t = 0..400.

Prints the wall time of the integration (JIT compilation reported apart), steps per second,
and the period error against a much finer reference run (h/8); the baseline, run in the same
process, is the project's pure-Python RK4 DDE solver (same scheme, no compilation) on the same
equation with the arctan smoothing (eps = 1e3), as a generic DDE code would have to treat it.
Target (issue 2): period to 1e-6 in under 0.07 s.

    python benchmarks/bench_axial.py
"""

from __future__ import annotations

import time

import numpy as np

from fmu_drill.numerics.dde import solve_dde
from fmu_drill.numerics.integrators import AxialIntegrator
from fmu_drill.numerics.measure import measure
from fmu_drill.physics.axial import AxialParams, MethodOptions

P = AxialParams(4.5, 10.0, 1.0)
T_END = 400.0


def run(h: float, method: str = "filippov"):
    integ = AxialIntegrator(P, MethodOptions(method=method, h=h))
    integ.advance(T_END)
    return integ, measure(integ.trajectory())


def main() -> None:
    t0 = time.perf_counter()
    run(0.01)  # JIT compilation (cached on disk after the first run ever)
    compile_s = time.perf_counter() - t0
    _, ref = run(0.00125)
    print(f"reference period (h = 0.00125): {ref.period:.12f}")
    print(f"first call incl. JIT load/compile: {compile_s:.2f} s")
    print(f"{'h':>8} {'wall [s]':>9} {'steps':>8} {'steps/s':>10} {'period error':>13}")
    best = None
    for h in (0.04, 0.02, 0.01):
        walls = []
        for _ in range(5):
            integ, m = run(h)
            walls.append(integ.wall_time)
        w = min(walls)
        err = abs(m.period - ref.period)
        print(f"{h:8.4f} {w:9.4f} {integ.steps:8d} {integ.steps / w:10.3g} {err:13.2e}")
        if err < 1e-6 and best is None:
            best = (h, w, err)

    # baseline: generic pure-Python RK4 DDE solver, smoothed friction, same process
    lam, v0, eps = P.lambda_, P.v0, 1e3

    def f(t, y, yd):
        g = 0.5 * lam * (1 - 2 / np.pi * np.arctan(eps * (y[1] + v0)))
        return np.array([yd[1] - y[1], y[0] + g])

    amp = 0.1 * v0
    hist = lambda th: np.array([0.0, amp * np.sin(np.sqrt(2) * th)])  # noqa: E731
    tb = time.perf_counter()
    t_base = 40.0
    solve_dde(f, P.tau, hist, t_base, 1.0 / (lam * eps / np.pi))  # RK4 stability-limited step
    base = (time.perf_counter() - tb) * T_END / t_base
    print(f"baseline: pure-Python RK4 DDE, arctan eps=1e3, stability-limited step: "
          f"{base:.1f} s for t = 0..{T_END:g} (extrapolated from t = 0..{t_base:g})")
    if best:
        h, w, err = best
        print(f"RESULT: period error {err:.1e} < 1e-6 at h = {h} in {w * 1e3:.1f} ms "
              f"(target 70 ms: {'met' if w < 0.07 else 'NOT met'}); "
              f"speed-up over the baseline: {base / w:.0f}x")
        jit = jitcdde_run()
        if jit is not None:
            print(f"jitcdde (compiled C, adaptive Bogacki-Shampine, the arctan smoothing eps = "
                  f"1e3, rtol = atol = 1e-8, sampled every 0.01): {jit * 1e3:.1f} ms for t = "
                  f"0..{T_END:g}; ratio jitcdde / this kernel: {jit / w:.2f}")
    long_run()


def jitcdde_run(rtol: float = 1e-8) -> float | None:
    """Wall time [s] of jitcdde (pip install -e '.[bench]') on the same run: t = 0..400 with the
    arctan smoothing (a generic DDE code cannot take the set-valued law), the same initial
    history, sampled every 0.01 (the best of three; its C compilation excluded); None when
    jitcdde is missing."""
    try:
        import symengine
        from jitcdde import jitcdde, t, y
    except ImportError:
        print("jitcdde baseline: not installed (pip install -e '.[bench]')")
        return None
    lam, v0, eps, tau = P.lambda_, P.v0, 1e3, P.tau
    f = [y(1, t - tau) - y(1),
         y(0) + 0.5 * lam * (1 - 2 / symengine.pi * symengine.atan(eps * (y(1) + v0)))]
    amp = 0.1 * v0
    best = np.inf
    for _ in range(3):
        dde = jitcdde(f, verbose=False)
        dde.past_from_function(lambda s: [0.0, amp * np.sin(np.sqrt(2) * s)])
        dde.compile_C(simplify=False, verbose=False)
        dde.set_integration_parameters(rtol=rtol, atol=rtol, max_step=0.5)
        dde.adjust_diff()
        ts = np.arange(0.01, T_END + 1e-9, 0.01)
        t0 = time.perf_counter()
        for s in ts:
            dde.integrate(s)
        best = min(best, time.perf_counter() - t0)
    return best


def long_run(t_end: float = 1.0e5, h: float = 0.01) -> None:
    """README: 1e7 steps without any buffer growing (tests/test_axial_state.py checks the
    buffers; this times the same run, nothing recorded). The 400-unit run above, timed in the
    same process, is the per-step baseline: the ratio of the two rates is printed."""
    integ = AxialIntegrator(P, MethodOptions(h=h), record_stride=0)
    t0 = time.perf_counter()
    c0 = time.process_time()
    integ.advance(t_end)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    short, _ = run(h)
    rate, short_rate = integ.steps / wall, short.steps / short.wall_time
    print(f"long run: {integ.steps:.3g} steps (t = 0..{t_end:g}, h = {h}) in {wall:.2f} s wall, "
          f"{cpu:.2f} s CPU: {rate:.3g} steps/s, {rate / short_rate:.2f}x the 400-unit run's "
          f"rate ({short_rate:.3g} steps/s)")


if __name__ == "__main__":
    main()
