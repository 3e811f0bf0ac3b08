"""Sweep points: grid axes (``NAME=START:STOP:N``), list files (JSON lines, JSON, CSV) and
their product (docs/studies.md)."""

from __future__ import annotations

import csv
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..jsonutil import json_clean as clean


@dataclass(frozen=True)
class GridAxis:
    """One axis of a grid: a parameter name and its values."""

    name: str
    values: tuple
    spacing: str = "linear"  # linear, log or list


def parse_grid(text: str) -> GridAxis:
    """``NAME=START:STOP:N`` (linear), ``NAME=START:STOP:N:log`` (geometric), ``NAME=V`` or
    ``NAME=V1,V2,...`` (the values as given; numbers or words)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise ParameterError("--grid", text, "NAME=START:STOP:N, NAME=START:STOP:N:log, "
                             "NAME=VALUE or NAME=V1,V2,...")
    if ":" not in spec:
        vals = tuple(_scalar(v.strip()) for v in spec.split(","))
        if any(v == "" for v in vals):
            raise ParameterError(f"--grid {name}", spec, "a comma-separated list of values")
        return GridAxis(name, vals, "list")
    parts = [s.strip() for s in spec.split(":")]
    spacing = "linear"
    if len(parts) == 4 and parts[3].lower() in ("log", "lin", "linear"):
        spacing = "log" if parts[3].lower() == "log" else "linear"
        parts = parts[:3]
    if len(parts) != 3:
        raise ParameterError(f"--grid {name}", spec, "START:STOP:N or START:STOP:N:log")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(f"--grid {name}", spec, "START:STOP:N with numbers START < STOP"
                             ) from None
    try:
        n = int(parts[2])
    except ValueError:
        raise ParameterError(f"--grid {name} N", parts[2], "an integer >= 1") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"--grid {name}", spec, "finite START and STOP")
    if n < 1:
        raise ParameterError(f"--grid {name} N", n, "an integer >= 1")
    if n == 1:
        if a != b:
            raise ParameterError(f"--grid {name}", spec, "START = STOP when N = 1 (one value)")
        return GridAxis(name, (a,), spacing)
    if b < a:
        raise ParameterError(f"--grid {name}", spec, "START < STOP (the range is reversed)")
    if b == a:
        raise ParameterError(f"--grid {name}", spec, "START < STOP (the range is empty)")
    if spacing == "log":
        if a <= 0:
            raise ParameterError(f"--grid {name}", spec, "START > 0 for log spacing")
        vals = np.geomspace(a, b, n)
    else:
        vals = np.linspace(a, b, n)
    return GridAxis(name, tuple(float(v) for v in vals), spacing)


def _scalar(s: str):
    """A number if the text is one (int if integral in form), else the text."""
    low = s.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def read_list(path: str | Path) -> list[dict]:
    """Points from a file: JSON lines (one object per line; ``.json`` may hold one list) or
    CSV with a header row of parameter names (``.csv``)."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("--list", str(path), "an existing .jsonl, .json or .csv file")
    text = path.read_text()
    rows: list[dict] = []
    if path.suffix.lower() == ".csv":
        reader = csv.DictReader(text.splitlines())
        if not reader.fieldnames:
            raise ParameterError("--list", str(path), "a CSV file with a header row of names")
        for k, row in enumerate(reader, start=2):
            if None in row or any(v is None for v in row.values()):
                raise ParameterError(f"--list {path.name} line {k}", row,
                                     "as many fields as the header")
            rows.append({n.strip(): _scalar(v.strip()) for n, v in row.items()})
    else:
        stripped = text.strip()
        if stripped.startswith("["):
            try:
                data = json.loads(stripped)
            except json.JSONDecodeError as exc:
                raise ParameterError("--list", str(path), f"valid JSON ({exc})") from None
            items = list(enumerate(data, start=1))
        else:
            items = []
            for k, line in enumerate(text.splitlines(), start=1):
                if line.strip():
                    try:
                        items.append((k, json.loads(line)))
                    except json.JSONDecodeError as exc:
                        raise ParameterError(f"--list {path.name} line {k}", line[:60],
                                             f"one JSON object ({exc.msg})") from None
        for k, obj in items:
            if not isinstance(obj, dict) or not obj:
                raise ParameterError(f"--list {path.name} line {k}", obj,
                                     "a JSON object of parameter values")
            rows.append(obj)
    if not rows:
        raise ParameterError("--list", str(path), "a file with at least one point")
    return rows


def build_points(axes: Sequence[GridAxis] = (), rows: Sequence[dict] | None = None
                 ) -> list[dict]:
    """The Cartesian product of the grid axes (first axis slowest), times the list rows."""
    names = [a.name for a in axes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ParameterError("--grid", sorted(dup)[0], "given once")
    grid = [dict(zip(names, vals, strict=True))
            for vals in itertools.product(*(a.values for a in axes))] if axes else [{}]
    rows = list(rows) if rows else [{}]
    clash = set(names) & set().union(*(r.keys() for r in rows))
    if clash:
        raise ParameterError("--grid", sorted(clash)[0], "not also a column of --list")
    points = [{**r, **g} for r in rows for g in grid]
    if points == [{}]:
        raise ParameterError("sweep", "no points", "at least one --grid or a --list")
    return points



def canonical(obj) -> str:
    return json.dumps(clean(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)

