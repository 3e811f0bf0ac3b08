"""Benchmark of the in-process drilling system with the distributed string (issue 9, item 10).

100 s of drilling on ``well-3km`` (>= 100 cells: one CFL-1 cell per 1 ms of travel time,
934 torsional and 574 axial cells), 1 ms communication step, SoftSpeed: real-time factor
(simulated time over elapsed time), median of three, for

* the fused loop (``DrillingSystem.run``, numba: top drive, string (torsional and axial waves)
  and bit kernel in one compiled loop), recording every step and every 10th step, and with
  the axial string off (``axial=False``: the bit's weight held at W0, the loop before the
  axial waves);
* baselines in the same run: **today's fused loop** (``benchmarks/baseline_fused.py``, the
  loop of commit 90ea01b with its 50 positional arguments and its own ring stepper, run on a
  copy of the same system: the ratio new / today, and its record checked equal bit for
  bit), the step-by-step system (``run(fused=False)``: one call of the loop per step) and
  the two-body system (top drive + DrillBit model, the same bit and step, no string);
* the parts of the fused loop alone, each in a compiled loop over the same number of steps:
  the bit kernel (``coupled_kernel.advance`` once per communication step, fed the string's
  bottom speed and weight on bit of a fused run, ``coupled_kernel.set_weight``), the
  string's CFL-1 step (``string_stepper.advance_to``, torsional, axial), the top-drive law;
* the cost of a call of the loop from Python (the records' dispatch: ``step_once``).

Elapsed time is given two ways: wall clock (``perf_counter``), and the process's CPU time
(``process_time``). On a shared machine the wall clock counts the time other processes hold
the cores; the CPU-time factor is what the code achieves when it has a core to itself. The
load average is printed with the results. Target: >= 500x real time.

Run: python benchmarks/bench_string.py [--t-end 100] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from fmu_drill.jit import ENABLED

if ENABLED:  # the loops below are compiled afresh each run: numba's disk cache of a function
    # is not invalidated when a kernel it calls (in another file) changes, so a cached loop
    # would time the kernel of an earlier build
    from numba import njit
else:  # pragma: no cover
    from fmu_drill.jit import njit
from fmu_drill.numerics import coupled_kernel as K
from fmu_drill.numerics.drilling_system import RECORD, DrillingSystem
from fmu_drill.numerics.string_stepper import I_N, S_T, advance_to
from fmu_drill.physics.coupled import P_OMTOP
from fmu_drill.physics.string import DrillString
from fmu_drill.physics.topdrive import topdrive_step

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline_fused import run_baseline  # noqa: E402 - the benchmarks' own module

PRESET = "well-3km"
CONTROLLER = "softspeed"


def _timed(fn) -> tuple[float, float]:
    """(wall, cpu) seconds of fn()."""
    c0, w0 = time.process_time(), time.perf_counter()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def _system(string: bool = True, axial: bool = True) -> DrillingSystem:
    s = DrillingSystem.from_preset(PRESET, controller=CONTROLLER, axial=axial)
    if not string:
        s = DrillingSystem(DrillString(()), s.bit_params, s.td_params, step=s.h,
                           h_bit=s.bit.h)
    s.run(0.1)  # compile / warm up
    return s


def run_system(t_end: float, fused: bool, every: int = 1, string: bool = True,
               axial: bool = True):
    s = _system(string, axial)
    return _timed(lambda: s.run(s.t + t_end, record_every=every, fused=fused))


_SAME: list = []


def run_today(t_end: float):
    """Today's fused loop on a system like the others: (wall, cpu); its record is compared
    with the package's loop bit for bit (once)."""
    s = _system()
    t0 = s.t
    rec, tt, w, c = run_baseline(s, t0 + t_end)
    if not _SAME:
        ref = _system()
        r = ref.run(t0 + t_end)
        _SAME.append(bool(np.array_equal(tt, r.t) and all(
            np.array_equal(rec[:, i], r[k], equal_nan=True) for i, k in enumerate(RECORD))))
    return w, c


@njit
def _string_loop(F, I, n, h):  # noqa: E741
    t = F[2 * I[I_N] + S_T]
    for k in range(n):
        advance_to(F, I, t + (k + 1) * h)


def dispatch_cost(reps: int = 2000) -> float:
    """CPU seconds per ``step_once`` (a call of the compiled loop from Python with the
    per-component records, one communication step) minus the step itself."""
    s = _system()
    s.run(s.t + 0.01)
    c0 = time.process_time()
    for _ in range(reps):
        s.step_once()
    per = (time.process_time() - c0) / reps
    c1 = time.process_time()
    s.run(s.t + reps * s.h)
    return per - (time.process_time() - c1) / reps


@njit
def _bit_loop(k0, h, ts, w_in, wob, w0, wsc, HT, HY, HFM, HFP, OUT, EV, S, FS, P):
    for k in range(w_in.size):
        P[P_OMTOP] = w_in[k] * ts
        K.set_weight((wob[k] - w0) / wsc, HT, HY, HFP, S, FS, P)
        st = K.advance((k0 + k + 1) * h / ts, HT, HY, HFM, HFP, OUT, EV, S, FS, P)
        if st != K.ST_DONE:
            return k
    return w_in.size


@njit
def _td_loop(n, h, X, ctrl, sp, J, jc, kp, ki, tmax, Z, kzt, fhp, tau):
    o, p, ie, hp, t0, tm, ac = X[0], X[1], X[2], X[3], X[4], X[5], X[6]
    for k in range(n):
        o, p, ie, hp, t0, tm, ac = topdrive_step(ctrl, h, tau + 0.1 * (k % 7), o, p, ie, hp,
                                                 t0, tm, ac, sp, J, jc, kp, ki, tmax, Z,
                                                 kzt, fhp)
    X[0], X[1], X[2], X[3], X[4], X[5], X[6] = o, p, ie, hp, t0, tm, ac


def run_parts(t_end: float, w_in: np.ndarray, wob: np.ndarray
              ) -> dict[str, tuple[float, float]]:
    """(wall, cpu) seconds of each part of the fused loop over t_end/h steps."""
    s = _system()
    n = int(round(t_end / s.h))
    it = s.bit.integrator
    bp = s.bit_params
    ts = bp.t_star
    out = {}

    def bit():
        k = 0
        while k < n:  # on a full event buffer let the driver flush, then go on
            k += _bit_loop(s.k + k, s.h, ts, w_in[k:n], wob[k:n], bp.W0, bp.W_scale, it.HT,
                           it.HY, it.HFM, it.HFP, it.OUT, it.EV, it.S, it.FS, it.P)
            if k < n:
                s.bit.advance((s.k + k + 1) * s.h)
                k += 1

    out["bit kernel"] = _timed(bit)
    for name, m in (("string step (torsional)", s.string), ("string step (axial)", s.axial)):
        _string_loop(m.F, m.I, 2, s.h)
        out[name] = _timed(lambda m=m: _string_loop(m.F, m.I, n, s.h))
    td, p = s.td, s.td_params
    x = np.array(td.get_state())
    args = (td.ctrl, p.omega_sp, p.J, td.jc, td.kp, td.ki, p.tau_max, p.Z, p.k_zt, p.f_hp,
            float(s.string.torque_top()))
    _td_loop(10, s.h, x.copy(), *args)
    out["top drive"] = _timed(lambda: _td_loop(n, s.h, x, *args))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    T = args.t_end
    ref = _system()
    cells = ref.strings.cells
    run_baseline(_system(), 0.2)  # compile today's loop (it is not cached)
    r = ref.run(ref.t + T)
    w_in = r["omega_string_bottom"][1:].copy()  # the bit's input sequence
    wob = r["force_bottom"][1:].copy()
    cases = {
        "fused, record every step": lambda: run_system(T, True, 1),
        "today's fused loop": lambda: run_today(T),
        "fused, record every 10th": lambda: run_system(T, True, 10),
        "fused, axial string off": lambda: run_system(T, True, 1, axial=False),
        "step by step (baseline)": lambda: run_system(T, False, 1),
        "two-body, no string": lambda: run_system(T, False, 1, string=False),
    }
    wall = {k: [] for k in cases}
    cpu = {k: [] for k in cases}
    parts_wall: dict[str, list] = {}
    parts_cpu: dict[str, list] = {}
    load = [os.getloadavg()[0]]
    for _ in range(3):
        for k, f in cases.items():
            w, c = f()
            wall[k].append(T / w)
            cpu[k].append(T / c)
        for k, (w, c) in run_parts(T, w_in, wob).items():
            parts_wall.setdefault(k, []).append(w / T * 1e3)  # us per 1 ms step
            parts_cpu.setdefault(k, []).append(c / T * 1e3)
        load.append(os.getloadavg()[0])
    med = {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in cases}
    pmed = {k: (statistics.median(parts_wall[k]), statistics.median(parts_cpu[k]))
            for k in parts_wall}
    fused = med["fused, record every step"]
    base = med["step by step (baseline)"]
    today = med["today's fused loop"]
    ratios = [a / b for a, b in zip(cpu["fused, record every step"], cpu["today's fused loop"],
                                    strict=True)]
    disp = dispatch_cost()
    if args.json:
        print(json.dumps({"preset": PRESET, "cells": cells, "t_end": T, "step": ref.h,
                          "rtf_wall": {k: v[0] for k, v in med.items()},
                          "rtf_cpu": {k: v[1] for k, v in med.items()},
                          "runs_wall": wall, "runs_cpu": cpu,
                          "parts_us_per_step_wall": {k: v[0] for k, v in pmed.items()},
                          "parts_us_per_step_cpu": {k: v[1] for k, v in pmed.items()},
                          "cpu_ratio_to_today": ratios, "same_record_as_today": _SAME[0],
                          "step_once_call_us": disp * 1e6, "load": load}))
        return
    print(f"{PRESET}, {cells[0]} torsional + {cells[1]} axial cells, 1 ms step, {T:g} s "
          f"simulated, {CONTROLLER}; load average {', '.join(f'{x:.1f}' for x in load)} on "
          f"{os.cpu_count()} cores")
    print("real-time factor, median of three (runs):     wall clock          CPU time")
    for k in cases:
        print(f"  {k:<27} {med[k][0]:8.1f}x ({', '.join(f'{x:.0f}' for x in wall[k])})"
              f"  {med[k][1]:8.1f}x ({', '.join(f'{x:.0f}' for x in cpu[k])})")
    print("parts of the fused loop alone, us per communication step (wall / CPU):")
    for k, (w, c) in pmed.items():
        print(f"  {k:<27} {w:7.3f} / {c:7.3f}")
    print(f"  fused loop, all parts       {1e3 / fused[0]:7.3f} / {1e3 / fused[1]:7.3f}")
    print(f"against today's fused loop, same run: CPU ratio per run "
          f"{', '.join(f'{r:.3f}' for r in ratios)} (median of the factors "
          f"{fused[1] / today[1]:.3f}; > 1: faster); record equal bit for bit: {_SAME[0]}")
    print(f"a call of the loop from Python (step_once, records' dispatch): {disp * 1e6:.1f} us")
    print(f"fused / step by step: {fused[0] / base[0]:.1f}x (wall), {fused[1] / base[1]:.1f}x "
          f"(CPU); target >= 500x: wall {'met' if fused[0] >= 500 else 'NOT met'}, CPU "
          f"{'met' if fused[1] >= 500 else 'NOT met'}")


if __name__ == "__main__":
    main()
