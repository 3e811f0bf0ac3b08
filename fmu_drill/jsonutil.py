"""JSON-ready values: numpy scalars and arrays to Python, non-finite floats to null.

Base layer (docs/architecture.md): used by the CLI (``--json``), the analyzers' results and the
run reports, so it may import nothing of fmu_drill.
"""

from __future__ import annotations

import json
import math

import numpy as np


def json_clean(o):
    """``o`` with dicts, lists, tuples and arrays converted recursively to plain JSON values;
    NaN and infinities become None (JSON has no non-finite numbers)."""
    if isinstance(o, dict):
        return {k: json_clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_clean(v) for v in o]
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return json_clean(o.tolist())
    return o


def dumps(obj, **kw) -> str:
    """``json.dumps`` of :func:`json_clean` (obj), strict: no NaN or Infinity in the text."""
    return json.dumps(json_clean(obj), allow_nan=False, **kw)
