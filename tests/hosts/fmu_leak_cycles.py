"""Child host for tests/test_fmu_leak.py: RSS over instantiate / initialize / 10 doStep /
terminate / freeInstance cycles of one FMU through fmpy (a fresh FMU2Slave per cycle, as fmpy
unloads the library in freeInstance).

Usage: python fmu_leak_cycles.py FMU CYCLES WARMUP. Prints one JSON line: points [(cycle, RSS
bytes)] taken after a garbage collection at 21 checkpoints, and the seconds taken.
"""

import gc
import json
import os
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

path, n, warm = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
md = read_model_description(path)
d = extract(path)
real_in = next(v for v in md.modelVariables if v.causality == "input" and v.type == "Real")
inp, x = real_in.valueReference, float(real_in.start or 0.0)
out = next(v.valueReference for v in md.modelVariables
           if v.causality == "output" and v.type == "Real")
page = os.sysconf("SC_PAGE_SIZE")


def rss():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * page


def cycle():
    f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="leak")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    for k in range(10):
        f.setReal([inp], [x])
        f.doStep(k * 1e-3, 1e-3)
        f.getReal([out])
    f.terminate()
    f.freeInstance()


for _ in range(warm):
    cycle()
gc.collect()
pts = []
t0 = time.perf_counter()
every = max(1, n // 20)
for i in range(n + 1):
    if i % every == 0:
        gc.collect()
        pts.append((i, rss()))
    if i < n:
        cycle()
print(json.dumps({"points": pts, "seconds": time.perf_counter() - t0}))
