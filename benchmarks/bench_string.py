"""Benchmark of the in-process drilling system with the distributed string (issue 9, item 10).

100 s of drilling on ``well-3km`` (>= 100 cells: one CFL-1 cell per 1 ms of travel time,
about 940 cells), 1 ms communication step, SoftSpeed: real-time factor, median of three.
Baseline in the same run: today's two-body system (top drive + DrillBit model, the same bit
and step, no string) and the string stepper alone, so that the ratios are meaningful on a
loaded machine. Target: >= 500x (not reached: see docs/string.md).

Run: python benchmarks/bench_string.py [--t-end 100]
"""

from __future__ import annotations

import argparse
import statistics
import time

from fmu_drill.numerics.drilling_system import DrillingSystem
from fmu_drill.physics.string import DrillString


def rtf_system(t_end: float, string: bool) -> tuple[float, int]:
    s = DrillingSystem.from_preset("well-3km", controller="softspeed")
    if not string:
        s = DrillingSystem(DrillString(()), s.bit_params, s.td_params, step=s.h,
                           h_bit=s.bit.h)
    s.run(0.1)  # compile / warm up
    t0 = time.perf_counter()
    s.run(s.t + t_end)
    return t_end / (time.perf_counter() - t0), s.string.cells


def rtf_string_only(t_end: float) -> float:
    s = DrillingSystem.from_preset("well-3km", controller="softspeed")
    st = s.string
    n = int(round(t_end / s.h))
    st.advance(0.01)
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        st.omega_top = 6.3
        st.advance(0.01 + k * s.h)
        st.torque_top()
        st.omega_bottom()
    return t_end / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=100.0)
    args = ap.parse_args()
    runs = {"system (string)": [], "baseline (no string)": [], "string stepper alone": []}
    cells = 0
    for _ in range(3):
        r, cells = rtf_system(args.t_end, True)
        runs["system (string)"].append(r)
        runs["baseline (no string)"].append(rtf_system(args.t_end, False)[0])
        runs["string stepper alone"].append(rtf_string_only(args.t_end))
    print(f"well-3km, {cells} cells, 1 ms step, {args.t_end:g} s simulated; real-time factor:")
    med = {k: statistics.median(v) for k, v in runs.items()}
    for k, v in runs.items():
        print(f"  {k:<22} median {med[k]:8.1f}x   runs {', '.join(f'{x:.1f}' for x in v)}")
    print(f"  string system / baseline: {med['system (string)'] / med['baseline (no string)']:.2f}"
          f"   target >= 500x: {'met' if med['system (string)'] >= 500 else 'NOT met'}")


if __name__ == "__main__":
    main()
