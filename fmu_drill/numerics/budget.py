"""Work and memory budgets of a run: estimated before it starts, refused beyond the limits.

A run whose delay history, kept record or number of steps would exceed the budget is refused
with a :class:`~fmu_drill.errors.ParameterError` that names the parameter the user gave and
the limit it must respect, in the user's terms (never an internal array size). Long but
feasible runs show a progress bar (tqdm, on a terminal only).

Limits (environment variables override them): ``FMU_DRILL_MEMORY_LIMIT`` bytes for one
buffer that grows with the parameters (default 2 GiB), ``FMU_DRILL_STEP_LIMIT`` integration
steps of one run (default 2e9, about 10 min of the axial kernel).

What is kept of a long run by default: the trailing :data:`KEEP_TIME` time units (the
measures use the settled part of the run inside that window) and at most
:data:`KEEP_BYTES` of recorded nodes.
"""

from __future__ import annotations

import os

from ..errors import ParameterError

KEEP_TIME = 1000.0  # default trailing window kept of a trajectory (dimensionless time)
KEEP_BYTES = 256 * 2**20  # default cap of the kept record
COSIM_KEEP = 100.0  # default trailing window kept of a co-simulation record [s]
PROGRESS_STEPS = 2e7  # runs estimated above this show a progress bar


def memory_limit() -> float:
    return float(os.environ.get("FMU_DRILL_MEMORY_LIMIT", 2 * 2**30))


def step_limit() -> float:
    return float(os.environ.get("FMU_DRILL_STEP_LIMIT", 2e9))


def human_bytes(n: float) -> str:
    for unit, scale in (("GB", 2**30), ("MB", 2**20), ("kB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def refuse(name: str, value, allowed: str, need: str) -> ParameterError:
    """The error for a run beyond the budget: ``name = value``, the limit, and why."""
    return ParameterError(name, value, f"{allowed} ({need})")


def keep_nodes(bytes_per_node: float, keep_bytes: float | None = None) -> int:
    """Default cap of the kept nodes for a record of ``bytes_per_node``."""
    return max(1024, int((KEEP_BYTES if keep_bytes is None else keep_bytes) / bytes_per_node))


def progress_bar(total: float, desc: str):
    """A tqdm bar on stderr (disabled when stderr is not a terminal), or None."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit="t", leave=False, disable=None)
