"""Where the time of a co-simulation step goes (issue 9 item 10; docs/fmi.md, "Where the time
goes").

1. Per FMU (TopDrive, DrillString, DrillBit), instantiated and initialised as in the three-FMU
   system of ``benchmarks/bench_string_cosim.py``: the cost of each FMI call the master makes
   per communication step, through the same raw ctypes entry points (fmi2SetReal of the
   connected inputs, fmi2DoStep, fmi2GetReal of the connected outputs, fmi2GetReal of every
   recorded output, fmi2GetBoolean of the Boolean outputs), each measured as a loop of that
   call alone (doStep: with the inputs held), wall and CPU time, best of ``--repeat``; with
   the status guard's fast path (default) and through Python (``FMU_DRILL_FMI_FAST=0``).
2. pythonfmu's own cost per Python entry: the same calls on a trivial pythonfmu FMU (one
   input, one output, ``do_step`` returns True), without the status guard, and a bare ctypes
   call into libc for the cost of the call itself.
3. The whole system per step (100 s / 20 s of drilling at 1 ms): Python path and Python master
   loop (the state before the fast path), fast path and Python loop (``FMU_DRILL_MASTER_C=0``),
   fast path and the master's C loop (default).
4. cProfile of the master loop over the three FMUs (``--profile-steps`` steps): the Python
   functions the loop spends its time in (pythonfmu runs the slaves on the host's thread, so
   their Python frames show up).

Run: python benchmarks/profile_fmi_calls.py [--steps 20000] [--repeat 5] [--profile-steps 0]
"""

from __future__ import annotations

import argparse
import cProfile
import ctypes
import io
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fmu_drill.cosim.build import build_fmus
from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.string_system import CONNECTIONS, ORDER, RECORD, string_starts

TRIVIAL = (Path(__file__).parents[1] / "tests" / "fmus" / "fmu_drill_test_trivial.py").read_text()

# per FMU: (connected inputs, connected outputs) of the three-FMU system
PORTS = {"topdrive": (["tau_string"], ["omega_top"]),
         "drillstring": (["omega_top", "torque_bottom"], ["torque_top", "omega_bottom"]),
         "drillbit": (["omega_top"], ["torque_string"]),
         "trivial": (["u"], ["y"])}


def _timed(fn, n: int, repeat: int) -> tuple[float, float]:
    """(wall, cpu) seconds per call of ``fn(k)``, best of ``repeat`` loops of ``n``."""
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        for k in range(n):
            fn(k)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return min(walls) / n, min(cpus) / n


def per_call(name: str, path, start: dict, n: int, repeat: int, h: float = 1e-3) -> dict:
    """Cost of each FMI call of the master's step for the FMU ``name`` (us, wall and CPU)."""
    ins, outs = PORTS[name]
    m = Master([FmuSpec(name, path, start)], [], record=[])
    try:
        f = m.fmus[name]
        rec = [k.split(".", 1)[1] for k in RECORD if k.startswith(name + ".")] or outs
        bools = [v.name for v in f.md.modelVariables
                 if v.causality == "output" and v.type == "Boolean"]
        u32 = lambda names: np.array([f.vr(x) for x in names], dtype=np.uint32)  # noqa: E731
        vin, vout, vrec, vb = u32(ins), u32(outs), u32(rec), u32(bools)
        buf = np.zeros(64)
        bbuf = np.zeros(8, dtype=np.int32)
        f.get_real(f.comp, vin.ctypes.data, len(vin), buf.ctypes.data)  # the start inputs
        comp, a_in, a_out, a_rec, a_b = (f.comp, vin.ctypes.data, vout.ctypes.data,
                                         vrec.ctypes.data, vb.ctypes.data)
        pbuf, pb = buf.ctypes.data, bbuf.ctypes.data
        set_real, do_step, get_real, get_bool = f.set_real, f.do_step, f.get_real, f.get_bool
        t = [0.0]

        def step(k):
            st = do_step(comp, t[0], h, 1)
            t[0] += h
            if st:
                raise RuntimeError(f"{name}: doStep returned {st}")

        res = {"doStep": _timed(step, n, repeat),
               "setReal (connected inputs)": _timed(
                   lambda k: set_real(comp, a_in, len(vin), pbuf), n, repeat),
               "getReal (connected outputs)": _timed(
                   lambda k: get_real(comp, a_out, len(vout), pbuf + 256), n, repeat),
               f"getReal (recorded outputs, {len(vrec)})": _timed(
                   lambda k: get_real(comp, a_rec, len(vrec), pbuf + 256), n, repeat)}
        if len(vb):
            res[f"getBoolean ({len(vb)})"] = _timed(
                lambda k: get_bool(comp, a_b, len(vb), pb), n, repeat)
        return res
    finally:
        m.close()


def trivial_fmu(d: Path) -> Path:
    (d / "fmu_drill_trivial_profile.py").write_text(TRIVIAL)
    subprocess.run([sys.executable, "-c", "from pythonfmu.builder import FmuBuilder; "
                    "FmuBuilder.build_FMU('fmu_drill_trivial_profile.py', dest='.')"],
                   cwd=d, check=True, capture_output=True, timeout=300)
    return d / "Trivial.fmu"


def bare_ctypes(n: int, repeat: int) -> tuple[float, float]:
    labs = ctypes.CDLL(None).labs
    labs.argtypes, labs.restype = [ctypes.c_long], ctypes.c_long
    return _timed(labs, n, repeat)


def profile_master(fmus: dict, starts: dict, steps: int, h: float = 1e-3) -> str:
    with Master([FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
                 FmuSpec("drillstring", fmus["DrillString"], starts["drillstring"]),
                 FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])],
                CONNECTIONS, order=ORDER, record=RECORD) as m:
        pr = cProfile.Profile()
        pr.enable()
        m.run(steps * h, h)
        pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(18)
    return s.getvalue()


def system_step(fmus: dict, starts: dict, steps: int, repeat: int, fast: bool, c_loop: bool,
                h: float = 1e-3) -> tuple[float, float]:
    """(wall, cpu) seconds per communication step of the three-FMU system (best of repeat)."""
    os.environ["FMU_DRILL_FMI_FAST"] = "1" if fast else "0"
    os.environ["FMU_DRILL_MASTER_C"] = "1" if c_loop else "0"
    walls, cpus = [], []
    try:
        for _ in range(repeat):
            with Master([FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
                         FmuSpec("drillstring", fmus["DrillString"], starts["drillstring"]),
                         FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])],
                        CONNECTIONS, order=ORDER, record=RECORD) as m:
                c0 = time.process_time()
                walls.append(m.run(steps * h, h).wall_time)
                cpus.append(time.process_time() - c0)
    finally:
        os.environ.pop("FMU_DRILL_FMI_FAST")
        os.environ.pop("FMU_DRILL_MASTER_C")
    return min(walls) / steps, min(cpus) / steps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="calls per timed loop (20000)")
    ap.add_argument("--repeat", type=int, default=5, help="loops per call, best kept (5)")
    ap.add_argument("--profile-steps", type=int, default=0, help="cProfile steps (0: none)")
    a = ap.parse_args(argv)
    starts = string_starts("well-3km", "softspeed", step=1e-3)
    with tempfile.TemporaryDirectory() as tmp:
        fmus = build_fmus(Path(tmp) / "fmus")
        fmus["Trivial"] = trivial_fmu(Path(tmp))
        print(f"bare ctypes call into libc (labs): {bare_ctypes(a.steps, a.repeat)[0] * 1e6:.2f}"
              " us")
        for fast in (False, True):
            os.environ["FMU_DRILL_FMI_FAST"] = "1" if fast else "0"
            print("status guard's fast path" if fast else "through Python "
                  "(FMU_DRILL_FMI_FAST=0)")
            total = {}
            for name, fmu in (("topdrive", "TopDrive"), ("drillstring", "DrillString"),
                              ("drillbit", "DrillBit"), ("trivial", "Trivial")):
                if fast and name == "trivial":
                    continue  # no guard, no fast path: the same as above
                res = per_call(name, fmus[fmu], starts.get(name, {}), a.steps, a.repeat)
                print(f"  {name}:")
                for call, (w, c) in res.items():
                    print(f"    {call:34s} wall {w * 1e6:6.2f} us   cpu {c * 1e6:6.2f} us")
                total[name] = sum(c for k, (_, c) in res.items()
                                  if k.startswith(("doStep", "setReal", "getReal (rec")))
            os.environ.pop("FMU_DRILL_FMI_FAST")
            print("  per step, CPU (setReal + doStep + getReal of the recorded outputs): "
                  + ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in total.items()
                              if k != "trivial"))
        print("whole system per communication step (best of 3 runs of "
              f"{a.steps * 1e-3:g} s):")
        for fast, cl, what in ((False, False, "Python path, Python master loop"),
                               (True, False, "fast path, Python master loop"),
                               (True, True, "fast path, C master loop (default)")):
            w, c = system_step(fmus, starts, a.steps, 3, fast, cl)
            print(f"  {what:36s} wall {w * 1e6:6.1f} us   cpu {c * 1e6:6.1f} us   "
                  f"({1e-3 / c:.1f}x real time in CPU)")
        if a.profile_steps:
            print(f"\ncProfile of the master loop, three FMUs, {a.profile_steps} steps:")
            print(profile_master(fmus, starts, a.profile_steps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
