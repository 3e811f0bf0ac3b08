"""Benchmark of the redesign step (issue 15): this checkout against a baseline revision of the
repository (default: the commit before the redesign), the same workloads in fresh
subprocesses, interleaved A B B A (a drift of the machine's speed cancels), in one run.

Workloads (each timed as the best of a few repetitions inside its process, after a warm-up):

* axial: (27)-(28) at tau = 4.5, lambda = 10, v0 = 1, t = 0..400, h = 0.01 (Filippov), and
  its ratio to jitcdde on the same run (the arctan smoothing, rtol = 1e-8; timed in the same
  process; ``pip install -e '.[bench]'``): the ratio is the speed against a baseline in the
  same process, the issue's "bench_axial against jitcdde";
* coupled: the anti-resonance preset, t = 0..1000 (Filippov, default step): steps/s;
* well-3km in process: the drilling system (top drive + string + bit, the fused compiled
  loop), 20 s at 1 ms, SoftSpeed: real-time factor;
* three FMUs: TopDrive + DrillString + DrillBit through the master, 20 s at 1 ms: real-time
  factor (each tree builds and caches its FMUs first);
* cold compile: a copy of the tree's package without any numba cache, in a fresh process:
  the time to the first axial run, the first coupled run and the first system step.

Prints the medians of each tree and the ratios new / baseline (> 1: the new tree is faster,
for the compile time too: baseline / new). Measured on 2026-12-24 (two runs of
``--rounds 2`` against 90ea01b, the 2 cores loaded to 2-4 by other jobs): axial 1.28-1.55,
coupled 1.45-1.49, well-3km in process 1.32-1.33, three FMUs 1.32-1.36, cold compile 1.06 and
1.06 (medians; one of the four A/B pairs 0.96). Run from the repository root:

    python benchmarks/bench_redesign.py [--baseline-rev 90ea01b] [--rounds 2] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKLOAD = r'''
import json, sys, time
import numpy as np
which = sys.argv[1]
out = {}
def best(fn, n):
    return min(fn() for _ in range(n))
if which in ("axial", "all"):
    from fmu_drill.numerics.integrators import AxialIntegrator
    from fmu_drill.physics.axial import AxialParams, MethodOptions
    def ax():
        i = AxialIntegrator(AxialParams(4.5, 10.0, 1.0), MethodOptions(h=0.01))
        t = time.process_time(); i.advance(400.0); w = time.process_time() - t
        out["axial_steps"] = i.steps
        return w
    ax()
    out["axial_s"] = best(ax, 15)
    try:
        import symengine
        from jitcdde import jitcdde, t as tt, y
        f = [y(1, tt - 4.5) - y(1),
             y(0) + 5.0 * (1 - 2 / symengine.pi * symengine.atan(1e3 * (y(1) + 1.0)))]
        def jit():
            dde = jitcdde(f, verbose=False)
            dde.past_from_function(lambda s: [0.0, 0.1 * np.sin(np.sqrt(2) * s)])
            dde.compile_C(simplify=False, verbose=False)
            dde.set_integration_parameters(rtol=1e-8, atol=1e-8, max_step=0.5)
            dde.adjust_diff()
            t0 = time.perf_counter()
            for s in np.arange(0.01, 400.0 + 1e-9, 0.01):
                dde.integrate(s)
            return time.perf_counter() - t0
        out["jitcdde_s"] = best(jit, 3)
    except ImportError:
        out["jitcdde_s"] = None
if which in ("coupled", "all"):
    from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions
    from fmu_drill.physics.coupled import as_dimensionless, load_preset
    p = as_dimensionless(load_preset("anti-resonance"))
    def cp():
        i = CoupledIntegrator(p, CoupledOptions(), record_stride=1)
        t = time.process_time(); i.advance(1000.0); w = time.process_time() - t
        out["coupled_steps"] = i.steps
        return w
    cp()
    out["coupled_s"] = best(cp, 5)
if which in ("system", "all"):
    from fmu_drill.numerics.drilling_system import DrillingSystem
    def sysrun():
        s = DrillingSystem.from_preset("well-3km", "softspeed", step=1e-3)
        t = time.process_time(); s.run(20.0); return time.process_time() - t
    sysrun()
    out["system_x"] = 20.0 / best(sysrun, 3)
if which in ("fmus", "all"):
    try:
        from fmu_drill.cosim.string_system import cosimulate_string
    except ImportError:
        from fmu_drill.fmi.string_system import cosimulate_string
    def fm():
        t = time.perf_counter()
        cosimulate_string("well-3km", "softspeed", t_end=20.0, step=1e-3)
        return time.perf_counter() - t
    fm()
    out["fmus_x"] = 20.0 / best(fm, 3)
if which == "compile":
    from fmu_drill.numerics.integrators import AxialIntegrator
    from fmu_drill.physics.axial import AxialParams, MethodOptions
    from fmu_drill.numerics.coupled_integrator import CoupledIntegrator, CoupledOptions
    from fmu_drill.physics.coupled import as_dimensionless, load_preset
    from fmu_drill.numerics.drilling_system import DrillingSystem
    t0 = time.perf_counter()
    AxialIntegrator(AxialParams(4.5, 10.0, 1.0), MethodOptions(h=0.01)).advance(1.0)
    t1 = time.perf_counter()
    CoupledIntegrator(as_dimensionless(load_preset("anti-resonance"))).advance(1.0)
    t2 = time.perf_counter()
    DrillingSystem.from_preset("well-3km", "softspeed", step=1e-3).run(0.01)
    t3 = time.perf_counter()
    out.update(compile_axial_s=t1 - t0, compile_coupled_s=t2 - t1, compile_system_s=t3 - t2,
               compile_s=t3 - t0)
print("RESULT " + json.dumps(out))
'''


def tree_env(src: Path | None) -> dict:
    """The environment of a workload process: ``src`` first on the path (None: this
    checkout, as installed)."""
    env = dict(os.environ)
    env.pop("FMU_DRILL_NO_NUMBA", None)
    if src is not None:
        env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def run(which: str, src: Path | None, cwd: Path) -> dict:
    r = subprocess.run([sys.executable, "-c", WORKLOAD, which], capture_output=True, text=True,
                       env=tree_env(src), cwd=cwd, timeout=3600)
    lines = [x for x in r.stdout.splitlines() if x.startswith("RESULT ")]
    if r.returncode != 0 or not lines:
        raise RuntimeError(f"{which} in {src or 'this checkout'} failed:\n{r.stderr[-3000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def baseline_tree(rev: str, tmp: Path) -> Path:
    """A checkout of ``rev`` (git worktree, detached) under ``tmp``."""
    dst = tmp / f"baseline-{rev}"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(dst), rev],
                   check=True, capture_output=True)
    return dst


def cold_copy(src: Path, tmp: Path, tag: str) -> Path:
    """The tree's package (and its data folders) copied without any compiled cache."""
    dst = tmp / f"cold-{tag}"
    if dst.exists():
        shutil.rmtree(dst)
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.so", "*.pyc")
    for name in ("fmu_drill", "models", "analyzers"):
        if (src / name).is_dir():
            shutil.copytree(src / name, dst / name, ignore=ignore)
    if (dst / "models").is_dir() and not (dst / "fmu_drill_models").exists():
        (dst / "fmu_drill_models").symlink_to(dst / "models")
    return dst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-rev", default="90ea01b",
                    help="the revision to compare with (default: the commit before issue 15)")
    ap.add_argument("--baseline-src", default=None,
                    help="a checkout to compare with instead of --baseline-rev")
    ap.add_argument("--rounds", type=int, default=2, help="A B B A rounds (2)")
    ap.add_argument("--quick", action="store_true", help="skip the FMUs and the cold compile")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fmu_drill_bench_") as t:
        tmp = Path(t)
        base = Path(args.baseline_src) if args.baseline_src else baseline_tree(
            args.baseline_rev, tmp)
        try:
            return _compare(base, tmp, args)
        finally:
            if not args.baseline_src:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(base)], capture_output=True)


def _compare(base: Path, tmp: Path, args) -> int:
    works = ["axial", "coupled", "system"] + ([] if args.quick else ["fmus"])
    trees = {"new": None, "baseline": base}
    res: dict = {k: {} for k in trees}
    print(f"baseline: {base}; new: {ROOT}; load {os.getloadavg()[0]:.1f}")
    for r in range(args.rounds):
        for which in works:
            order = ("new", "baseline") if r % 2 == 0 else ("baseline", "new")
            for name in order + order[::-1]:
                for k, v in run(which, trees[name], tmp).items():
                    res[name].setdefault(k, []).append(v)
    if not args.quick:
        for r in range(args.rounds):
            for name in (("new", "baseline") if r % 2 == 0 else ("baseline", "new")):
                src = ROOT if name == "new" else base
                cold = cold_copy(src, tmp, f"{name}-{r}")
                for k, v in run("compile", cold, tmp).items():
                    res[name].setdefault(k, []).append(v)
    med = {n: {k: statistics.median(v) for k, v in d.items() if None not in v}
           for n, d in res.items()}
    rows = [("axial 400 units [ms]", "axial_s", 1e3, False),
            ("coupled 1000 units [ms]", "coupled_s", 1e3, False),
            ("well-3km in process [x real time]", "system_x", 1.0, True),
            ("three FMUs [x real time]", "fmus_x", 1.0, True),
            ("cold compile, total [s]", "compile_s", 1.0, False),
            ("  axial kernel [s]", "compile_axial_s", 1.0, False),
            ("  coupled kernel [s]", "compile_coupled_s", 1.0, False),
            ("  fused system loop [s]", "compile_system_s", 1.0, False)]
    print(f"{'workload':36} {'baseline':>10} {'new':>10} {'speed new/base':>15}")
    for label, key, scale, higher in rows:
        if key not in med["new"] or key not in med["baseline"]:
            continue
        b, n = med["baseline"][key], med["new"][key]
        speed = n / b if higher else b / n
        print(f"{label:36} {b * scale:10.4g} {n * scale:10.4g} {speed:15.3f}")
    for name in trees:
        d = med[name]
        if d.get("jitcdde_s"):
            print(f"axial against jitcdde ({name}): jitcdde {d['jitcdde_s'] * 1e3:.1f} ms, "
                  f"ratio jitcdde / kernel {d['jitcdde_s'] / d['axial_s']:.2f}")
    print("RESULT " + json.dumps({"median": med, "runs": res}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
