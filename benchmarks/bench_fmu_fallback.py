"""What the FMUs cost without their ahead-of-time compiled kernels (issue 15, item 5).

numba's AOT compiler (``numba.pycc``) is pending deprecation. If it goes, ``fmu-drill build``
cannot compile the coupled kernel (DrillBit.fmu) and the string stepper (DrillString.fmu): it
logs a warning and builds the FMUs without them, and they run their pure-Python / numpy code
(docs/fmi.md, "If numba.pycc goes"). This benchmark runs both variants in one process:

* A: the regular FMUs, running the compiled kernels they ship;
* B: the same FMUs with the parameter ``compiled_kernel = false`` on DrillBit and DrillString:
  the code path of an FMU built without the extensions (the loader finds none and takes the
  same branch; tests/test_fmu_aot.py checks that such a build gives the same answers). Two
  builds cannot be compared in one process: the second FMU of a name reuses the bundled
  runtime the first one imported (its private package name is per FMU, not per build).
  The TopDrive is pure Python in both.

and runs the three-FMU system (TopDrive + DrillString + DrillBit, Gauss-Seidel, the fmpy
master with its C loop) on ``well-3km`` (934 + 574 cells at CFL 1), SoftSpeed at the preset's
60 rpm, 10 s at a 1 ms communication step, every drilling output recorded, in rounds
A B B A ... (a linear drift of the machine's speed cancels). It reports wall and CPU time
(``time.process_time``) per run, the medians, the real-time factors and the ratio B / A, and
checks from the FMUs' own log lines which kernel each variant ran.

Run: python benchmarks/bench_fmu_fallback.py [--t-end 10] [--rounds 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fmu_drill.cosim.build import build_fmus
from fmu_drill.cosim.string_system import make_string_master, string_starts

PRESET = "well-3km"


def run_once(fmus: Path, starts: dict, t_end: float, step: float) -> dict:
    """One fresh three-FMU run: wall and CPU seconds, the kernels' log lines, the bit speed."""
    with make_string_master(starts, fmus) as m:
        kernels = sorted({msg for _, _, msg in m.log
                          if "coupled kernel:" in msg or "string stepper:" in msg})
        c0 = time.process_time()
        res = m.run(t_end, step)
        cpu = time.process_time() - c0
    return {"wall": res.wall_time, "cpu": cpu, "kernels": kernels,
            "omega_bit": res["drillbit.omega_bit"], "steps": res.steps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=10.0, help="simulated seconds (10)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step (1e-3 s)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds A B B A (2: four runs each)")
    ap.add_argument("--json", action="store_true", help="print one JSON object at the end")
    a = ap.parse_args(argv)
    starts = string_starts(PRESET, "softspeed", step=a.step)
    starts_py = {k: dict(v) for k, v in starts.items()}
    starts_py["drillbit"]["compiled_kernel"] = False
    starts_py["drillstring"]["compiled_kernel"] = False
    variant = {"compiled": starts, "fallback": starts_py}
    runs: dict[str, list[dict]] = {"compiled": [], "fallback": []}
    with tempfile.TemporaryDirectory() as tmp:
        fmus = build_fmus(Path(tmp) / "fmus")["DrillBit"].parent
        for _ in range(a.rounds):
            for kind in ("compiled", "fallback", "fallback", "compiled"):
                runs[kind].append(run_once(fmus, variant[kind], a.t_end, a.step))
    out = {"preset": PRESET, "t_end": a.t_end, "step": a.step, "steps": runs["compiled"][0][
        "steps"], "runs_each": len(runs["compiled"])}
    for kind, rs in runs.items():
        wall = statistics.median(r["wall"] for r in rs)
        cpu = statistics.median(r["cpu"] for r in rs)
        out[kind] = {"wall": [round(r["wall"], 3) for r in rs],
                     "cpu": [round(r["cpu"], 3) for r in rs], "wall_median": wall,
                     "cpu_median": cpu, "real_time_factor_wall": a.t_end / wall,
                     "real_time_factor_cpu": a.t_end / cpu,
                     "per_step_cpu_us": cpu / rs[0]["steps"] * 1e6,
                     "kernels": rs[0]["kernels"]}
    c, f = out["compiled"], out["fallback"]
    out["ratio_cpu"] = f["cpu_median"] / c["cpu_median"]
    out["ratio_wall"] = f["wall_median"] / c["wall_median"]
    w_c, w_f = runs["compiled"][0]["omega_bit"], runs["fallback"][0]["omega_bit"]
    out["max_abs_diff_omega_bit"] = float(np.max(np.abs(w_c - w_f)))
    assert any("compiled ahead of time" in k for k in c["kernels"]), c["kernels"]
    assert not any("compiled ahead of time" in k for k in f["kernels"]), f["kernels"]
    print(f"{PRESET}, SoftSpeed, {a.t_end:g} s at h = {a.step:g} s ({out['steps']} steps), "
          f"three FMUs, {out['runs_each']} runs each (rounds A B B A)")
    for kind, label in (("compiled", "A compiled kernels"), ("fallback", "B pure Python/numpy")):
        r = out[kind]
        print(f"{label:22s} wall {', '.join(f'{w:.2f}' for w in r['wall'])} s (median "
              f"{r['real_time_factor_wall']:.1f}x), CPU {', '.join(f'{x:.2f}' for x in r['cpu'])}"
              f" s (median {r['real_time_factor_cpu']:.1f}x, {r['per_step_cpu_us']:.1f} us a "
              f"step)")
        for k in r["kernels"]:
            print(f"{'':24s}{k}")
    print(f"FALLBACK / COMPILED   CPU {out['ratio_cpu']:.2f}x, wall {out['ratio_wall']:.2f}x; "
          f"bit speed, largest difference between the variants "
          f"{out['max_abs_diff_omega_bit']:.3g} rad/s")
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
