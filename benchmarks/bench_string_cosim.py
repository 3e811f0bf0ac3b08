"""Benchmark of the three-FMU drilling system (issue 9, item 10).

1. 100 s of drilling on ``well-3km`` (934 cells at CFL 1, >= 100 required) at a 1 ms
   communication step, SoftSpeed at the preset's 60 rpm, TopDrive + DrillString + DrillBit
   through the fmpy master (Gauss-Seidel), every connected and drilling output recorded at
   every step: wall and CPU time and real-time factor, median of three fresh runs (target
   >= 40x); and the same with the connected outputs read every step but every 10th step
   recorded (``record_every=10``: the master then reads the Boolean outputs on the recorded
   steps only; the Real outputs of an FMU are one fmi2GetReal either way).
2. Master overhead: a bare fmpy loop (``FMU2Slave.setReal/doStep/getReal``, the same three
   FMUs, the same start values, connections and order, only the connected outputs read) over
   the same simulated time, in the same run: master / bare.
3. Where the time goes: each FMU alone through the master (inputs held), per step.
4. Baseline in the same run: today's two-FMU system (TopDrive + DrillBit, the same bit and
   controller, no string), interleaved with the three-FMU runs (A/B, so that the machine's
   load drifts equally over both): the ratio of their real-time factors.
5. The deviated J well (``well-j-2500``, 2470 m of string, 777 torsional and 478 axial cells)
   with the wall friction on every face (its survey and coefficients as DrillString
   parameters, issue 16 item 10: target >= 40x through the three FMUs), against the same
   three-FMU system with the friction off (friction_static = friction_dynamic = 0, the same
   survey), and with the friction on but the FMU's portable stepper instead of its AVX2
   build (``FMU_DRILL_PORTABLE_KERNEL=1``), interleaved in the same run, ``--well-t-end`` s
   each (median of ``--repeat``); and the DrillString FMU alone with and without friction:
   the cost of the friction per step, per face and per face in contact.

Run: python benchmarks/bench_string_cosim.py [--t-end 100] [--repeat 3] [--well-t-end 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_drill.cosim.build import build_fmus
from fmu_drill.cosim.master import FmuSpec, Master
from fmu_drill.cosim.string_system import CONNECTIONS, ORDER, RECORD, string_starts
from fmu_drill.cosim.system import CONNECTIONS as CONNECTIONS_2
from fmu_drill.cosim.system import RECORD as RECORD_2

PRESET = "well-3km"


def _open(name, path, start):
    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vars_ = {v.name: v for v in md.modelVariables}
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in start.items():
        var = vars_[k]
        if var.type == "Real":
            f.setReal([var.valueReference], [float(v)])
        elif var.type == "Integer":
            f.setInteger([var.valueReference], [int(v)])
        else:
            f.setBoolean([var.valueReference], [bool(v)])
    f.exitInitializationMode()
    return f, {k: v.valueReference for k, v in vars_.items()}


def bare_loop(fmus: dict, starts: dict, n: int, h: float) -> float:
    """The three FMUs stepped by hand with fmpy's FMU2Slave (Gauss-Seidel, as the master)."""
    td, vt = _open("topdrive", fmus["TopDrive"], starts["topdrive"])
    ds, vs = _open("drillstring", fmus["DrillString"], starts["drillstring"])
    db, vb = _open("drillbit", fmus["DrillBit"], starts["drillbit"])
    tau_top, w_bot = ds.getReal([vs["torque_top"], vs["omega_bottom"]])
    w_top = td.getReal([vt["omega_top"]])[0]
    t_bit = db.getReal([vb["torque_string"]])[0]
    it, ow = [vt["tau_string"]], [vt["omega_top"]]
    iw, ib = [vs["omega_top"], vs["torque_bottom"]], [vs["torque_top"], vs["omega_bottom"]]
    iwb, ot = [vb["omega_top"]], [vb["torque_string"]]
    t0 = time.perf_counter()
    for k in range(n):
        t = k * h
        td.setReal(it, [tau_top])
        td.doStep(t, h)
        w_top = td.getReal(ow)[0]
        ds.setReal(iw, [w_top, t_bit])
        ds.doStep(t, h)
        tau_top, w_bot = ds.getReal(ib)
        db.setReal(iwb, [w_bot])
        db.doStep(t, h)
        t_bit = db.getReal(ot)[0]
    wall = time.perf_counter() - t0
    for f in (td, ds, db):
        f.terminate()
        f.freeInstance()
    return wall


def alone(fmus: dict, starts: dict, name: str, fmu: str, n: int, h: float) -> float:
    with Master([FmuSpec(name, fmus[fmu], starts[name])], [], record=[]) as m:
        return m.run(n * h, h).wall_time / n


WELL = "well-j-2500"


def _system(fmus, starts):
    return Master([FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
                   FmuSpec("drillstring", fmus["DrillString"], starts["drillstring"]),
                   FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])],
                  CONNECTIONS, order=ORDER, record=RECORD)


def well_runs(fmus: dict, a) -> dict:
    """Section 5: the J well's three-FMU system with and without the wall friction (A/B,
    fresh instances each run), and the DrillString FMU alone both ways."""
    n = round(a.well_t_end / a.step)
    on = string_starts(WELL, a.controller, step=a.step)
    off = {k: dict(v) for k, v in on.items()}
    off["drillstring"].update(friction_static=0.0, friction_dynamic=0.0)
    walls = {"on": [], "off": [], "portable": []}
    cells = ""
    for _ in range(a.repeat):
        for key, st in (("on", on), ("off", off), ("portable", on)):
            # "portable": the DrillString FMU's portable stepper instead of its AVX2 build
            os.environ["FMU_DRILL_PORTABLE_KERNEL"] = "1" if key == "portable" else "0"
            with _system(fmus, st) as m:
                if not cells:
                    cells = next((msg for name, _, msg in m.log if name == "drillstring"
                                  and "cells" in msg), "")
                walls[key].append(m.run(n * a.step, a.step).wall_time)
    os.environ.pop("FMU_DRILL_PORTABLE_KERNEL")
    m_alone = min(n, 10000)
    alone_on = alone(fmus, on, "drillstring", "DrillString", m_alone, a.step)
    alone_off = alone(fmus, off, "drillstring", "DrillString", m_alone, a.step)
    return {"n": n, "walls": walls, "cells": cells, "alone_on": alone_on,
            "alone_off": alone_off}


def contact_faces(preset: str) -> int:
    """The faces the face pass steps in both families of ``preset``'s string (from the
    first face in contact down: string_friction.first_contact), as the FMU builds them."""
    from fmu_drill.numerics.drilling_system import DrillingSystem
    from fmu_drill.numerics.string_wall import faces_stepped
    from fmu_drill.physics.string import load_string_preset

    return faces_stepped(DrillingSystem.from_preset(load_string_preset(preset)).strings)


def report_well(w: dict, a) -> None:
    med = {k: statistics.median(v) for k, v in w["walls"].items()}
    rtf = {k: a.well_t_end / v for k, v in med.items()}
    n = w["n"]
    faces = None
    if w["cells"]:  # "...; 486 torsional and 478 axial cells, dt = ..."
        part = w["cells"].split("; ", 1)[-1].split(" cells")[0].split()
        faces = int(part[0]) - 1 + int(part[3]) - 1
    per_face = (w["alone_on"] - w["alone_off"]) / faces * 1e9 if faces else float("nan")
    contact = contact_faces(WELL)
    per_contact = (w["alone_on"] - w["alone_off"]) / contact * 1e9
    print(f"{WELL}, {a.controller}, {a.well_t_end:g} s at h = {a.step:g} s, {n} steps; "
          f"DrillString: {w['cells'].split('; ', 1)[-1] if w['cells'] else '?'}")
    for k, label in (("on", "wall friction on every face"), ("off", "friction off"),
                     ("portable", "wall friction on, the portable stepper (no AVX2)")):
        print(f"  three FMUs, {label}: wall "
              f"{', '.join(f'{x:.2f}' for x in w['walls'][k])} s (median {rtf[k]:.1f}x)")
    print(f"  DrillString FMU alone per step: friction on {w['alone_on'] * 1e6:.1f} us, off "
          f"{w['alone_off'] * 1e6:.1f} us: the friction costs "
          f"{(w['alone_on'] - w['alone_off']) * 1e6:.1f} us a step, {per_face:.1f} ns per "
          f"face ({faces} faces, both families, with the exchange), {per_contact:.1f} ns per "
          f"face in contact ({contact} stepped: the vertical part has no normal force)")
    print(f"J WELL REAL-TIME FACTOR {rtf['on']:7.1f}x   (three FMUs, wall friction on; "
          f"without it {rtf['off']:.1f}x, ratio {rtf['on'] / rtf['off']:.2f}, same run; "
          f"target >= 40x: {'met' if rtf['on'] >= 40 else 'NOT met'})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=100.0, help="simulated seconds (100)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step (1e-3 s)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of the system (3)")
    ap.add_argument("--controller", default="softspeed", help="controller (softspeed)")
    ap.add_argument("--well-t-end", type=float, default=30.0,
                    help="simulated seconds of each J-well run (30; 0: skip section 5)")
    a = ap.parse_args(argv)
    n = round(a.t_end / a.step)
    starts = string_starts(PRESET, a.controller, step=a.step)
    with tempfile.TemporaryDirectory() as tmp:
        fmus = build_fmus(Path(tmp) / "fmus")
        walls, cpus, walls10, cpus10, walls2, cells = [], [], [], [], [], None
        for _ in range(a.repeat):  # fresh instances each run, A/B with the two-FMU system
            with Master([FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
                         FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])],
                        CONNECTIONS_2, record=RECORD_2) as m:
                walls2.append(m.run(n * a.step, a.step).wall_time)
            for every, ws, cs in ((1, walls, cpus), (10, walls10, cpus10)):
                with Master([FmuSpec("topdrive", fmus["TopDrive"], starts["topdrive"]),
                             FmuSpec("drillstring", fmus["DrillString"],
                                     starts["drillstring"]),
                             FmuSpec("drillbit", fmus["DrillBit"], starts["drillbit"])],
                            CONNECTIONS, order=ORDER, record=RECORD) as m:
                    if cells is None:
                        cells = next((msg for name, _, msg in m.log if name == "drillstring"
                                      and "cells" in msg), "")
                    c0 = time.process_time()
                    r = m.run(n * a.step, a.step, record_every=every)
                    cs.append(time.process_time() - c0)
                ws.append(r.wall_time)
        master = statistics.median(walls)
        cpu = statistics.median(cpus)
        two = statistics.median(walls2)
        bare = bare_loop(fmus, starts, n, a.step)
        m_alone = min(n, 20000)
        per = {name: alone(fmus, starts, name, fmu, m_alone, a.step)
               for name, fmu in (("topdrive", "TopDrive"), ("drillstring", "DrillString"),
                                 ("drillbit", "DrillBit"))}
        well = well_runs(fmus, a) if a.well_t_end > 0 else None
    rtf = a.t_end / master
    print(f"{PRESET}, {a.controller}, {a.t_end:g} s at h = {a.step:g} s, {n} steps; "
          f"DrillString: {cells.split('; ', 1)[-1] if cells else '?'}")
    print(f"three-FMU system through the master, every output recorded every step: wall "
          f"{', '.join(f'{w:.2f}' for w in walls)} s (real-time factor best "
          f"{a.t_end / min(walls):.1f}x, median {rtf:.1f}x); CPU "
          f"{', '.join(f'{c:.2f}' for c in cpus)} s (median {a.t_end / cpu:.1f}x)")
    print(f"  connected outputs every step, recorded every 10th: wall "
          f"{', '.join(f'{w:.2f}' for w in walls10)} s (median "
          f"{a.t_end / statistics.median(walls10):.1f}x); CPU "
          f"{', '.join(f'{c:.2f}' for c in cpus10)} s (median "
          f"{a.t_end / statistics.median(cpus10):.1f}x)")
    print(f"bare fmpy loop over the same FMUs (connected outputs only): {bare:.2f} s "
          f"({a.t_end / bare:.1f}x), same run")
    print("per communication step, each FMU alone through the master: " + ", ".join(
        f"{k} {v * 1e6:.1f} us" for k, v in per.items()) + f"; whole system "
        f"{master / n * 1e6:.1f} us (40x needs <= {a.step / 40 * 1e6:.0f} us)")
    print(f"two-FMU system (TopDrive + DrillBit, same bit and controller, interleaved): wall "
          f"{', '.join(f'{w:.2f}' for w in walls2)} s (median {a.t_end / two:.1f}x); "
          f"three-FMU / two-FMU real-time factor {two / master:.2f}")
    print(f"REAL-TIME FACTOR      {rtf:7.1f}x   (wall, median of {len(walls)}; CPU "
          f"{a.t_end / cpu:.1f}x; target >= 40x: {'met' if rtf >= 40 else 'NOT met'})")
    print(f"MASTER OVERHEAD RATIO {master / bare:7.2f}    (master / bare fmpy loop over the "
          f"same three FMUs, same run; < 1: the master is faster than the bare loop)")
    if well is not None:
        report_well(well, a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
