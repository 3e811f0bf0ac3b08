"""What soft-string torque and drag costs (issue 16, item 2; docs/well.md "Cost").

For well-j-2500 (2500 m) and a 10 km string of the same pipe in a J well stretched to 10 km:
the wall time of :func:`fmu_drill.physics.torque_drag.torque_drag` (the five profiles:
static, pick-up, slack-off, rotating, break-off) at dx = 1, 0.5, 0.25 m (median of 5), its
cost per cell and per profile, and the ratio of each time to the time at twice the cell
length (2.0 = linear in the number of cells), all measured in this run. Also the static API
(``static_normal_force`` at 10 000 depths).

Run: python benchmarks/bench_torque_drag.py
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace

import numpy as np

from fmu_drill.physics import torque_drag as td
from fmu_drill.physics.string import load_string_preset
from fmu_drill.physics.well import Trajectory, Well


def _median(f, n=5) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main() -> None:
    j = load_string_preset("well-j-2500")
    secs = j.string.sections
    pipe_length = 10000.0 - secs[1].length - j.lumped_length
    long_string = replace(j.string, sections=(replace(secs[0], length=pipe_length), secs[1]))
    survey = [[0, 0, 0], [1500, 0, 0], [2100, 60, 0], [10000, 60, 0]]
    long = replace(j, string=long_string, well=Well(Trajectory(survey), 0.3, 0.2))
    assert abs(long.length - 10000.0) < 1e-9
    print(f"{'preset':<14} {'dx [m]':>7} {'cells':>7} {'time [s]':>9} {'us/cell/profile':>16} "
          f"{'ratio to 2dx':>13}")
    for name, p in (("well-j-2500", j), ("J 10 km", long)):
        prev = None
        for dx in (1.0, 0.5, 0.25):
            cells = len(td.grid(p.well.trajectory, td.pipe_of(p), dx)) - 1
            t = _median(lambda p=p, dx=dx: td.torque_drag(p, dx=dx))
            ratio = f"{t / prev:.2f}" if prev else "-"
            print(f"{name:<14} {dx:>7g} {cells:>7d} {t:>9.4f} {t / cells / 5 * 1e6:>16.2f} "
                  f"{ratio:>13}")
            prev = t
    md = np.linspace(0.0, j.length, 10_000)
    t = _median(lambda: td.static_normal_force(j, md, 45e3))
    print(f"static_normal_force at 10 000 depths: {t * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
