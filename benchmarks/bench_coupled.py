"""Benchmark of the coupled model (8)-(11).

1. t = 0..1000 of the anti-resonance preset at the default step h and at h/2: wall time
   (numba, compile excluded by a warm-up run) and the relative change of the fundamental
   frequencies of u' and phi' (target: < 1e-3; wall time target: < 2 s per run).
2. The SI facade as the FMU drives it: 10 s of the field preset at 1 ms communication steps,
   set_inputs + advance + outputs per step; real-time factor. Run it once more with
   FMU_DRILL_NO_NUMBA=1 for the pure-Python path used inside the FMU.

Usage: python benchmarks/bench_coupled.py [--skip-long]
"""

from __future__ import annotations

import sys
import time

from fmu_drill.jit import ENABLED
from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions, default_step
from fmu_drill.numerics.drillbit_model import DrillBitModel
from fmu_drill.numerics.metrics import coupled_metrics
from fmu_drill.physics.coupled import load_preset


def long_run():
    p = load_preset("anti-resonance")
    CoupledIntegrator(p).advance(1.0)  # warm-up (numba compile / cache load)
    h0 = default_step(p)
    res = []
    for h in (h0, h0 / 2):
        t0 = time.perf_counter()
        it = CoupledIntegrator(p, CoupledOptions(h=h))
        it.advance(1000.0)
        wall = time.perf_counter() - t0
        m = coupled_metrics(it.trajectory())
        res.append((h, wall, it.steps, m))
        print(f"anti-resonance t=0..1000  h={h:.5g}  steps={it.steps}  wall={wall:.3f} s  "
              f"regime={m.regime}  freq_axial={m.freq_axial:.7f}  "
              f"freq_torsional={m.freq_torsional:.7f}")
    (_, _, _, a), (_, _, _, b) = res
    da = abs(a.freq_axial - b.freq_axial) / b.freq_axial
    dt = abs(a.freq_torsional - b.freq_torsional) / b.freq_torsional
    print(f"relative change under step halving: axial {da:.2e}, torsional {dt:.2e} "
          f"(target < 1e-3: {'ok' if max(da, dt) < 1e-3 else 'MISSED'})")
    print(f"wall time at the default step: {res[0][1]:.3f} s (target < 2 s: "
          f"{'ok' if res[0][1] < 2 else 'MISSED'})")


def facade_run(seconds: float = 10.0, dt: float = 1e-3):
    p = load_preset("field")
    m = DrillBitModel(p, perturbation=1.0)
    m.advance(dt)
    n = int(round(seconds / dt))
    t0 = time.perf_counter()
    for k in range(2, n + 2):
        m.set_inputs(p.Omega0)
        m.advance(k * dt)
        m.outputs()
    wall = time.perf_counter() - t0
    print(f"DrillBitModel field preset, {seconds:g} s at {dt * 1e3:g} ms steps "
          f"(numba {'on' if ENABLED else 'off'}): wall {wall:.3f} s, "
          f"{seconds / wall:.1f}x real time, {wall / n * 1e6:.1f} us per step, "
          f"internal steps {m.integrator.steps} (h = {m.h * 1e3:.3g} ms)")


if __name__ == "__main__":
    if "--skip-long" not in sys.argv:
        long_run()
    facade_run()
    facade_run(dt=1e-2)
