"""What an FMI 3.0 FMU's step costs against its FMI 2.0 twin (issue 18, item 4).

Both builds of each FMU (``fmu-drill build`` and ``build --fmi 3``: the same slave class, the
same cores) are loaded in this one process and driven by the same plain Python loop through
fmpy: per communication step, set the inputs (one call), doStep, get the connected outputs
(one call), as a master does. The FMUs:

* TopDrive (SoftSpeed; input tau_string, outputs omega_top, tau_motor, phi_top);
* DrillBit (the built-in field-like set, bit perturbed 0.3; outputs omega_bit,
  torque_string, rop, wob);
* DrillString (well-3km's string, 934 + 574 cells, steady at 60 rpm; inputs omega_top,
  torque_bottom, velocity_bottom; outputs torque_top, omega_bottom, force_bottom).

Each pair runs in rounds A B B A (A: FMI 2.0, B: FMI 3.0; a linear drift of the machine
cancels), ``--steps`` steps per run (1 ms), CPU time per step (``time.process_time``), the
medians and the ratio FMI 3.0 / FMI 2.0. The outputs of the last step of each variant are
compared (they must be equal: the same code). Also the cost of one fmi3GetFloat64 of the
five DrillString profiles (``profile_points`` = 50) after a step.

The FMI 2.0 FMUs have the status guard (``fmi2_guard.c``) whose fast path serves get/set of
values in C and calls the slave's step directly; the FMI 3.0 FMUs go through pythonfmu3's C++
layer, which builds Python lists for every get/set. That difference is what is measured.

Run: python benchmarks/bench_fmi3.py [--steps 3000] [--rounds 2] [--json]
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
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmu_drill.cosim.build import build_fmus
from fmu_drill.cosim.build3 import build_fmus3
from fmu_drill.cosim.string_system import string_starts
from fmu_drill.cosim.system import drillbit_start, topdrive_start

CASES = {
    "TopDrive": (["tau_string"], ["omega_top", "tau_motor", "phi_top"]),
    "DrillBit": ([], ["omega_bit", "torque_string", "rop", "wob"]),
    "DrillString": (["omega_top", "torque_bottom", "velocity_bottom"],
                    ["torque_top", "omega_bottom", "force_bottom"]),
}


def starts() -> dict:
    s = string_starts("well-3km", "softspeed")
    return {"TopDrive": topdrive_start("softspeed", 6.283),
            "DrillBit": {**drillbit_start(None), "perturbation": 0.3},
            "DrillString": s["drillstring"]}


class Driver:
    """One instance of an FMU (FMI 2.0 or 3.0) through fmpy, started."""

    def __init__(self, path: Path, start: dict, fmi: int):
        md = read_model_description(str(path))
        self.md, self.fmi = md, fmi
        d = extract(str(path))
        mid = md.coSimulation.modelIdentifier
        if fmi == 2:
            self.f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=mid,
                               instanceName=f"b{fmi}")
            self.f.instantiate()
            self.f.setupExperiment(startTime=0.0)
            self.f.enterInitializationMode()
        else:
            self.f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=mid,
                               instanceName=f"b{fmi}")
            self.f.instantiate(logMessage=lambda *a: None)
            self.f.enterInitializationMode(None, 0.0, None)
        vars_ = {v.name: v for v in md.modelVariables}
        for k, x in start.items():
            v = vars_[k]
            kind = v.type
            if kind in ("Real", "Float64"):
                (self.f.setReal if fmi == 2 else self.f.setFloat64)([v.valueReference],
                                                                    [float(x)])
            elif kind in ("Integer", "Int32"):
                self.f.setInteger([v.valueReference], [int(x)]) if fmi == 2 else \
                    self.f.setInt32([v.valueReference], [int(x)])
            else:
                self.f.setBoolean([v.valueReference], [bool(x)])
        self.f.exitInitializationMode()
        self.vars = vars_
        self.set = self.f.setReal if fmi == 2 else self.f.setFloat64
        self.get = self.f.getReal if fmi == 2 else self.f.getFloat64
        self.t = 0.0

    def vrs(self, names):
        return [self.vars[n].valueReference for n in names]

    def run(self, ins, outs, values, n, h=1e-3) -> tuple[float, list]:
        vi, vo = self.vrs(ins), self.vrs(outs)
        f, s, g = self.f, self.set, self.get
        t = self.t
        last = None
        c0 = time.process_time()
        for _ in range(n):
            if vi:
                s(vi, values)
            f.doStep(t, h)
            t += h
            last = g(vo)
        cpu = time.process_time() - c0
        self.t = t
        return cpu / n, last

    def close(self):
        self.f.terminate()
        self.f.freeInstance()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps per run (3000)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds A B B A (2)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    st = starts()
    inputs = {"TopDrive": [2000.0], "DrillBit": [],
              "DrillString": [st["DrillString"]["omega_init"], st["DrillString"]["torque_init"],
                              st["DrillString"]["velocity_init"]]}
    out: dict = {"steps": args.steps, "rounds": args.rounds, "fmus": {}}
    with tempfile.TemporaryDirectory(prefix="bench_fmi3_") as tmp:
        two = build_fmus(Path(tmp) / "fmi2")
        three = build_fmus3(Path(tmp) / "fmi3")
        for name, (ins, outs) in CASES.items():
            a = Driver(two[name], st[name], 2)
            b = Driver(three[name], st[name], 3)
            a.run(ins, outs, inputs[name], 50)  # warm-up (imports, first steps)
            b.run(ins, outs, inputs[name], 50)
            cost = {2: [], 3: []}
            last = {}
            for _ in range(args.rounds):
                for drv in (a, b, b, a):
                    c, last[drv.fmi] = drv.run(ins, outs, inputs[name], args.steps)
                    cost[drv.fmi].append(c)
            m2, m3 = statistics.median(cost[2]), statistics.median(cost[3])
            row = {"fmi2_us": [round(1e6 * c, 2) for c in cost[2]],
                   "fmi3_us": [round(1e6 * c, 2) for c in cost[3]],
                   "median_fmi2_us": round(1e6 * m2, 2), "median_fmi3_us": round(1e6 * m3, 2),
                   "ratio": round(m3 / m2, 3), "extra_us": round(1e6 * (m3 - m2), 2),
                   "same_outputs": bool(np.array_equal(last[2], last[3]))}
            if name == "DrillString":
                vrs = b.vrs(["profile_md", "torque_profile", "omega_profile",
                             "axial_force_profile", "axial_velocity_profile"])
                c0 = time.process_time()
                for _ in range(200):
                    b.f.getFloat64(vrs, 250)
                row["profiles_get_us"] = round(1e6 * (time.process_time() - c0) / 200, 1)
            out["fmus"][name] = row
            a.close()
            b.close()
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{args.steps} steps per run, rounds A B B A x {args.rounds}; CPU per step "
              "(set inputs + doStep + get outputs, fmpy)")
        print(f"{'FMU':12s} {'FMI 2.0 [us]':>14s} {'FMI 3.0 [us]':>14s} {'ratio':>7s} "
              f"{'extra [us]':>11s} same")
        for name, r in out["fmus"].items():
            print(f"{name:12s} {r['median_fmi2_us']:14.2f} {r['median_fmi3_us']:14.2f} "
                  f"{r['ratio']:7.3f} {r['extra_us']:11.2f} {r['same_outputs']}")
        if "profiles_get_us" in out["fmus"].get("DrillString", {}):
            print(f"DrillString: one fmi3GetFloat64 of the 5 profiles (50 points): "
                  f"{out['fmus']['DrillString']['profiles_get_us']} us")
    return 0 if all(r["same_outputs"] for r in out["fmus"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
