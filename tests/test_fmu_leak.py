"""Memory per instance: instantiate / initialize / 10 doStep / terminate / freeInstance cycles
through fmpy, RSS measured in a child host process (tests/hosts/fmu_leak_cycles.py).

pythonfmu 0.7 itself keeps memory per instantiation (docs/fmi.md, "Memory"): a trivial
pythonfmu FMU (one input, one output, built here) grows the host by about 7 kB per cycle,
because the slave script is executed again and the class it defines is never freed. The
DrillBit, TopDrive and DrillString scripts, rendered from the template, reuse one class, so
they stay well below that floor. Measured (2026-12-23, 500 cycles, three runs; docs/fmi.md):
trivial 6.85-6.88 kB/cycle (7.3 at 800, 7.6 at 3000), DrillBit 1.52-1.53 (1.55, 1.59),
TopDrive 1.18 (1.24, 1.34), DrillString 1.6 (one 500-cycle run): 0.22, 0.17 and 0.23 of the
floor. The bounds are about 1.3x the largest of these, as a fraction of the floor measured in
the same test (the reference) and in bytes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_fmu_build import built_fmus

CYCLES, WARMUP = 500, 60
_HOST = Path(__file__).with_name("hosts") / "fmu_leak_cycles.py"

TRIVIAL = (Path(__file__).with_name("fmus") / "fmu_drill_test_trivial.py").read_text()


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = dict(built_fmus(tmp_path_factory))
    d = tmp_path_factory.mktemp("trivial")
    (d / "fmu_drill_trivial_leak.py").write_text(TRIVIAL)
    subprocess.run([sys.executable, "-c", "from pythonfmu.builder import FmuBuilder; "
                    "FmuBuilder.build_FMU('fmu_drill_trivial_leak.py', dest='.')"],
                   cwd=d, check=True, capture_output=True, timeout=300)
    out["Trivial"] = d / "Trivial.fmu"
    return out


def _slope(path) -> float:
    """Growth of the host's RSS in bytes per cycle (least squares over the checkpoints)."""
    proc = subprocess.run([sys.executable, str(_HOST), str(path), str(CYCLES), str(WARMUP)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    pts = np.array(json.loads(proc.stdout.strip().splitlines()[-1])["points"], dtype=float)
    return float(np.polyfit(pts[:, 0], pts[:, 1], 1)[0])


# per-cycle bound of each FMU: (fraction of the trivial FMU's floor, bytes)
BOUNDS = {"DrillBit": (0.29, 2000.0), "TopDrive": (0.23, 1600.0),
          "DrillString": (0.30, 2100.0)}


def test_fmus_stay_below_the_pythonfmu_floor(fmus):
    floor = _slope(fmus["Trivial"])
    # the harness sees pythonfmu's own leak (positive control): 6.9-7.6 kB/cycle measured
    assert 5000.0 < floor < 9000.0, floor
    for name, (share, size) in BOUNDS.items():
        ours = _slope(fmus[name])
        print(f"{name}: {ours:.0f} B/cycle, {ours / floor:.3f} of the floor ({floor:.0f})")
        assert ours < share * floor and ours < size, (name, ours, floor)
