"""Memory per instance: instantiate / initialize / 10 doStep / terminate / freeInstance cycles
through fmpy, RSS measured in a child host process (tests/hosts/fmu_leak_cycles.py).

pythonfmu 0.7 itself keeps memory per instantiation (docs/fmi.md, "Memory"): a trivial
pythonfmu FMU (one input, one output, built here) grows the host by about 7 kB per cycle,
because the slave script is executed again and the class it defines is never freed. The
DrillBit, TopDrive and DrillString scripts reuse one class, so they must stay well below that
floor. Measured (500 cycles, three runs each, 2026-12-23): trivial 6.77-6.92 kB/cycle;
DrillBit 0.20-0.25, TopDrive 1.14-1.15, DrillString 0.25-0.31 (before its script reused the
class: 4.2; the issue's probe saw 6.4). Each FMU is held to its own bound, about twice the
largest value measured (:data:`BOUND`), and to half the floor measured in the same test.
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


# bytes per cycle: about twice the largest of three measured runs (module docstring)
BOUND = {"DrillBit": 600.0, "TopDrive": 2400.0, "DrillString": 700.0}


def test_fmus_stay_below_the_pythonfmu_floor(fmus):
    floor = _slope(fmus["Trivial"])
    assert floor > 3000.0, floor  # the harness sees pythonfmu's own leak (positive control)
    slopes = {name: _slope(fmus[name]) for name in BOUND}
    for name, ours in slopes.items():
        assert ours < min(BOUND[name], 0.5 * floor), (name, ours, floor, slopes)
