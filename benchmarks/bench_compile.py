"""Cold compile time of the drilling system with the string (issue 15, item 3).

Each measurement is a fresh interpreter with an empty numba cache (``NUMBA_CACHE_DIR`` a new
temporary folder) that builds the in-process well-3km system and runs 0.1 s through the
compiled loop and 0.01 s step by step (everything numba compiles on that path: the bit
kernel, the string stepper, the coupling loop), and, separately, numba.pycc compiling the
DrillString FMU's stepper extension (``string_aot.compile_extension``). The figure is the
child's CPU time (user + system). ``--baseline PYTHON`` runs the same children with another
interpreter (a checkout of the code before the change, installed in its own venv) in
alternation with this one, round by round, and prints the paired ratios: on a machine shared
with other work the rounds vary by +-20 %, the pairs much less.

Run: python benchmarks/bench_compile.py [--rounds 3] [--baseline /path/to/python]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile

SYSTEM = """
from fmu_drill.numerics.drilling_system import DrillingSystem
s = DrillingSystem.from_preset("well-3km")
s.run(0.1)
s.run(s.t + 0.01, fused=False)
"""
AOT = """
import sys
from fmu_drill.numerics.string_aot import compile_extension
compile_extension(sys.argv[1])
"""


def child_cpu(python: str, code: str) -> float:
    """CPU seconds (user + system) of ``python -c code`` with an empty numba cache."""
    with tempfile.TemporaryDirectory(prefix="bench_compile_") as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        env.pop("FMU_DRILL_NO_NUMBA", None)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([python, "-c", code, os.path.join(tmp, "aot")], check=True, env=env,
                       cwd=tmp, capture_output=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--baseline", default=None, help="the interpreter of the code before")
    a = ap.parse_args(argv)
    runs: dict = {}
    for _ in range(a.rounds):
        for who, py in (("this", sys.executable), ("baseline", a.baseline)):
            if py is None:
                continue
            for what, code in (("system", SYSTEM), ("aot", AOT)):
                runs.setdefault((who, what), []).append(child_cpu(py, code))
        print("round:", {"/".join(k): round(v[-1], 1) for k, v in runs.items()}, flush=True)
    for what in ("system", "aot"):
        mine = runs[("this", what)]
        line = (f"{what}: this {statistics.median(mine):.1f} s CPU "
                f"({', '.join(f'{x:.1f}' for x in mine)})")
        if a.baseline:
            base = runs[("baseline", what)]
            ratios = [x / y for x, y in zip(mine, base, strict=True)]
            line += (f"; baseline {statistics.median(base):.1f} s "
                     f"({', '.join(f'{x:.1f}' for x in base)}); paired ratios "
                     f"{', '.join(f'{r:.3f}' for r in ratios)} (median "
                     f"{statistics.median(ratios):.3f})")
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
