"""Benchmark of the co-simulation (issue 5, item 10).

1. 100 s of drilling at a 1 ms communication step with the SoftSpeed controller through the
   fmpy master: wall time and real-time factor (target >= 50x).
2. Master overhead: the master over two trivial pythonfmu FMUs against a bare fmpy loop
   (FMU2Slave.setReal/doStep/getReal) over the same FMUs, in the same run (target <= 2x).
3. Where the time goes: the DrillBit core per communication step with the kernel compiled
   ahead of time (numba.pycc, as inside the FMU), in pure Python (the FMU's fallback) and
   numba JIT-compiled (host only: JIT inside the FMU made the host abort at exit, see
   docs/fmi.md), the FMU call path, the TopDrive FMU.

Run: python benchmarks/bench_cosim.py [--t-end 100]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_drill.cosim.build import aot_kernel, build_fmus
from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.system import CONNECTIONS, RECORD

TRIVIAL = '''
from pythonfmu import Fmi2Slave, Real, Fmi2Causality
class {cls}(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
    def do_step(self, t, h):
        self.y = 0.5 * self.u + 1.0
        return True
'''


def build_trivial(d: Path) -> dict:
    out = {}
    for cls in ("BenchTrivialA", "BenchTrivialB"):
        script = d / f"fmu_drill_bench_{cls.lower()}.py"
        script.write_text(TRIVIAL.format(cls=cls))
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d",
                        str(d)], check=True, capture_output=True, cwd=d)
        out[cls] = d / f"{cls}.fmu"
    return out


def bare_loop(paths: dict, n: int, h: float) -> float:
    fm = []
    for name, p in paths.items():
        md = read_model_description(str(p))
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(p)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fm.append(f)
    a, b = fm
    ya = yb = 0.0
    t0 = time.perf_counter()
    for k in range(n):
        t = k * h
        a.setReal([0], [yb])
        a.doStep(t, h)
        ya = a.getReal([1])[0]
        b.setReal([0], [ya])
        b.doStep(t, h)
        yb = b.getReal([1])[0]
    wall = time.perf_counter() - t0
    for f in fm:
        f.terminate()
        f.freeInstance()
    return wall


def master_loop(paths: dict, n: int, h: float) -> float:
    specs = [FmuSpec("a", paths["BenchTrivialA"]), FmuSpec("b", paths["BenchTrivialB"])]
    with Master(specs, [("b.y", "a.u"), ("a.y", "b.u")]) as m:
        r = m.run(n * h, h)
    return r.wall_time


def core_cost(n: int, h: float, kernel: str = "python") -> float:
    """Seconds per communication step of the DrillBit core in its own process.

    kernel "python": pure Python (the FMU's fallback); "aot": the extension compiled ahead of
    time, as inside the FMU; "numba": JIT-compiled (first step, which compiles or loads the
    cache, not timed)."""
    ext = aot_kernel() if kernel == "aot" else None
    if kernel == "aot" and ext is None:
        return float("nan")
    code = textwrap.dedent(f"""
        import sys, time
        from fmu_drill.physics.coupled import load_preset
        from fmu_drill.numerics.drillbit_model import DrillBitModel
        m = DrillBitModel(load_preset("field"), perturbation=1.0)
        if {str(ext.parent) if ext else ""!r}:
            sys.path.insert(0, {str(ext.parent) if ext else ""!r})
            import _coupled_aot_ext
            m.integrator.use_kernel(_coupled_aot_ext.advance)
        m.set_inputs(6.283)
        m.advance({h})
        t0 = time.perf_counter()
        for k in range(2, {n} + 2):
            m.set_inputs(6.283)
            m.advance(k * {h})
            m.outputs()
        print((time.perf_counter() - t0) / {n})
    """)
    env = dict(os.environ, FMU_DRILL_NO_NUMBA="0" if kernel == "numba" else "1")
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                env=env, check=True).stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=100.0, help="simulated seconds (100)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step (1e-3 s)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the drilling system (3)")
    a = ap.parse_args(argv)
    n = round(a.t_end / a.step)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        fmus = build_fmus(d / "fmus")
        walls = []
        for _ in range(a.repeat):  # fresh instances each time; best and median reported
            with Master([FmuSpec("topdrive", fmus["TopDrive"], {"controller": 1}),
                         FmuSpec("drillbit", fmus["DrillBit"], {"perturbation": 1.0})],
                        CONNECTIONS, record=RECORD) as m:
                r = m.run(n * a.step, a.step)
            walls.append(r.wall_time)
        triv = build_trivial(d)
        bare = bare_loop(triv, n, a.step)
        mast = master_loop(triv, n, a.step)
        with Master([FmuSpec("topdrive", fmus["TopDrive"], {"controller": 1})], [],
                    record=["topdrive.omega_top"]) as m:
            td = m.run(min(n, 20000) * a.step, a.step).wall_time / min(n, 20000)
    core_aot = core_cost(n, a.step, "aot")
    core = core_cost(min(n, 20000), a.step)
    core_nb = core_cost(min(n, 20000), a.step, "numba")
    best, median = min(walls), sorted(walls)[len(walls) // 2]
    per = median / n
    rtf = a.t_end / median
    print(f"drilling, SoftSpeed, {a.t_end:g} s at h = {a.step:g} s, {n} steps, every output "
          f"recorded at every step: wall {', '.join(f'{w:.2f}' for w in walls)} s over "
          f"{len(walls)} runs (real-time factor best {a.t_end / best:.1f}x, median "
          f"{rtf:.1f}x)")
    print(f"master overhead: master {mast:.3f} s vs bare fmpy loop {bare:.3f} s (baseline, "
          f"same run) over two trivial FMUs, {n} steps")
    print(f"per communication step: whole system {per * 1e6:.1f} us; DrillBit core alone: "
          f"compiled ahead of time as in the FMU {core_aot * 1e6:.1f} us, pure Python (the "
          f"FMU's fallback) {core * 1e6:.1f} us, numba JIT (host only) {core_nb * 1e6:.1f} us; "
          f"TopDrive FMU alone {td * 1e6:.1f} us; trivial FMU pair through the master "
          f"{mast / n * 1e6:.1f} us")
    print(f"for 50x real time the whole step must take <= {a.step / 50 * 1e6:.0f} us")
    print(f"REAL-TIME FACTOR      {rtf:7.1f}x   (median of {len(walls)}; target >= 50x: "
          f"{'met' if rtf >= 50 else 'NOT met'})")
    print(f"MASTER OVERHEAD RATIO {mast / bare:7.2f}    (target <= 2: "
          f"{'met' if mast / bare <= 2 else 'NOT met'}; baseline: bare fmpy loop, same run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
