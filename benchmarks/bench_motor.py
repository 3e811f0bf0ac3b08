"""Benchmark of the four-FMU system with the mud motor (issue 18 item 4).

TopDrive + DrillString + MudMotor + DrillBit (``well-3km-motor``, SoftSpeed, 60 rpm at the
surface, 1 ms communication step, Gauss-Seidel, the drilling outputs and the motor's recorded
every step) against the three-FMU system of the same preset without its motor (the
baseline), interleaved A/B in the same run, median of ``--repeat`` fresh masters: wall and
CPU time (``time.process_time``), the real-time factors and the ratio four / three. The issue
asks >= 30x real time for the four FMUs. Also the MudMotor FMU alone (inputs held), per step.

Run: python benchmarks/bench_motor.py [--t-end 30] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

from fmu_drill.cosim.build import build_fmus
from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.string_system import make_string_master, string_starts
from fmu_drill.physics.string import load_string_preset

H = 1e-3


def _run(starts, d, t_end):
    with make_string_master(starts, d) as m:
        c0, w0 = time.process_time(), time.perf_counter()
        m.run(t_end, H)
        return time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    p = load_string_preset("well-3km-motor")
    four = string_starts(p, "softspeed", motor=p.motor)
    three = string_starts(p, "softspeed")
    with tempfile.TemporaryDirectory() as tmp:
        d = build_fmus(tmp)["DrillString"].parent
        rows = {"three": [], "four": []}
        for _ in range(a.repeat):  # A/B: the machine's load drifts over both
            rows["three"].append(_run(three, d, a.t_end))
            rows["four"].append(_run(four, d, a.t_end))
        mm = four["mudmotor"]
        with Master([FmuSpec("mudmotor", d / "MudMotor.fmu", mm)], []) as m:
            c0 = time.process_time()
            m.run(a.t_end, H)
            alone = (time.process_time() - c0) / (a.t_end / H)
    out = {}
    for k, v in rows.items():
        wall = statistics.median(r[0] for r in v)
        cpu = statistics.median(r[1] for r in v)
        out[k] = (a.t_end / wall, a.t_end / cpu)
        print(f"{k} FMUs: walls {', '.join(f'{r[0]:.2f}' for r in v)} s, CPU "
              f"{', '.join(f'{r[1]:.2f}' for r in v)} s; real-time factor (median) "
              f"{out[k][0]:.1f}x wall, {out[k][1]:.1f}x CPU; {wall / a.t_end * 1e3:.1f} us a "
              "step (wall)")
    print(f"ratio four / three (real-time factors, wall): {out['four'][0] / out['three'][0]:.2f}"
          f"; CPU: {out['four'][1] / out['three'][1]:.2f}")
    print(f"MudMotor alone through the master: {alone * 1e6:.1f} us a step (CPU)")
    print(f"target >= 30x for the four FMUs: {'met' if out['four'][0] >= 30 else 'NOT met'} "
          "in wall time")


if __name__ == "__main__":
    main()
