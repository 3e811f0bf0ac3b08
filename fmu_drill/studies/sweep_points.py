"""Sweep points: grid axes (``NAME=START:STOP:N``), list files (JSON lines, JSON, CSV) and
their product (docs/studies.md).

The product is never built: :class:`PointSet` computes point ``i`` from the axes and the list
rows when it is asked for, so a sweep's memory does not grow with its number of points. A
sweep holds at most :func:`max_points` points (``FMU_DRILL_MAX_POINTS``, default 1e6: about
21 h of 75 ms points on 2 cores); a larger grid or list is refused naming ``--grid`` or
``--list`` before anything is allocated.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
from collections.abc import Iterator, Sequence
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
        if len(vals) > max_points():
            raise ParameterError(f"--grid {name}", f"{len(vals)} values", f"at most "
                                 f"{max_points()} values ({_CAP})")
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
    return GridAxis(name, _range_values(name, spec, a, b, n, spacing), spacing)


def _range_values(name: str, spec: str, a: float, b: float, n: int, spacing: str) -> tuple:
    """The N values from START to STOP, checked first (N capped before anything is built)."""
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"--grid {name}", spec, "finite START and STOP")
    if n < 1:
        raise ParameterError(f"--grid {name} N", n, "an integer >= 1")
    if n > max_points():
        raise ParameterError(f"--grid {name} N", n, f"an integer in [1, {max_points()}] "
                             f"({_CAP})")
    if n == 1:
        if a != b:
            raise ParameterError(f"--grid {name}", spec, "START = STOP when N = 1 (one value)")
        return (a,)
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
    return tuple(float(v) for v in vals)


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
    CSV with a header row of parameter names (``.csv``). Read line by line; more than
    :func:`max_points` rows are refused."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("--list", str(path), "an existing .jsonl, .json or .csv file")
    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = _csv_rows(path, f) if path.suffix.lower() == ".csv" else _json_rows(path, f)
    except UnicodeDecodeError:
        raise ParameterError("--list", str(path), "a text file of points (it holds binary "
                             "data, not UTF-8 text)") from None
    if not rows:
        raise ParameterError("--list", str(path), "a file with at least one point")
    return rows


def _too_many(path: Path) -> ParameterError:
    return ParameterError("--list", str(path), f"a file of at most {max_points()} points "
                          f"({_CAP})")


def _csv_rows(path: Path, f) -> list[dict]:
    reader = csv.DictReader(f)
    if not reader.fieldnames:
        raise ParameterError("--list", str(path), "a CSV file with a header row of names")
    rows = []
    for k, row in enumerate(reader, start=2):
        if None in row or any(v is None for v in row.values()):
            raise ParameterError(f"--list {path.name} line {k}", row,
                                 "as many fields as the header")
        if len(rows) == max_points():
            raise _too_many(path)
        rows.append({n.strip(): _scalar(v.strip()) for n, v in row.items()})
    return rows


def _json_rows(path: Path, f) -> list[dict]:
    first = f.read(4096)
    f.seek(0)
    if first.lstrip().startswith("["):  # one JSON list: read whole, so its size is capped
        if path.stat().st_size > JSON_LIST_BYTES:
            raise ParameterError("--list", str(path), f"a JSON list of at most "
                                 f"{JSON_LIST_BYTES >> 20} MB (use JSON lines for more)")
        try:
            data = json.loads(f.read())
        except json.JSONDecodeError as exc:
            raise ParameterError("--list", str(path), f"valid JSON ({exc})") from None
        if not isinstance(data, list):
            raise ParameterError("--list", str(path), "a JSON list of objects")
        if len(data) > max_points():
            raise _too_many(path)
        items: Iterator = enumerate(data, start=1)
    else:
        items = _json_lines(path, f)
    rows = []
    for k, obj in items:
        if not isinstance(obj, dict) or not obj:
            raise ParameterError(f"--list {path.name} line {k}", obj,
                                 "a JSON object of parameter values")
        if len(rows) == max_points():
            raise _too_many(path)
        rows.append(obj)
    return rows


def _json_lines(path: Path, f) -> Iterator[tuple[int, object]]:
    for k, line in enumerate(f, start=1):
        if line.strip():
            try:
                yield k, json.loads(line)
            except json.JSONDecodeError as exc:
                raise ParameterError(f"--list {path.name} line {k}", line[:60],
                                     f"one JSON object ({exc.msg})") from None


def build_points(axes: Sequence[GridAxis] = (), rows: Sequence[dict] | None = None
                 ) -> PointSet:
    """The Cartesian product of the grid axes (first axis slowest), times the list rows (the
    rows vary slowest): a :class:`PointSet`, of at most :func:`max_points` points."""
    names = [a.name for a in axes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ParameterError("--grid", sorted(dup)[0], "given once")
    rows = tuple(rows) if rows else ({},)
    clash = set(names) & set().union(*(r.keys() for r in rows))
    if clash:
        raise ParameterError("--grid", sorted(clash)[0], "not also a column of --list")
    if not axes and rows == ({},):
        raise ParameterError("sweep", "no points", "at least one --grid or a --list")
    sizes = [len(a.values) for a in axes]
    total = len(rows) * math.prod(sizes)
    if total > max_points():
        what = " x ".join(str(n) for n in ([len(rows)] if len(rows) > 1 else []) + sizes)
        raise ParameterError("--grid", f"{what} = {total} points",
                             f"at most {max_points()} points in all ({_CAP})")
    return PointSet(tuple(axes), rows)


class PointSet(Sequence):
    """The points of a sweep, computed on demand: point ``i`` is list row ``i // G`` merged
    with grid point ``i % G`` (``G`` grid points, the first axis slowest), exactly the order
    of ``[{**r, **g} for r in rows for g in product(*axes)]``. Indexing gives a fresh dict;
    a slice gives a list."""

    def __init__(self, axes: tuple[GridAxis, ...], rows: tuple[dict, ...]):
        self.axes, self.rows = axes, rows
        self._sizes = [len(a.values) for a in axes]
        self._grid = math.prod(self._sizes)

    def __len__(self) -> int:
        return len(self.rows) * self._grid

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(i)
        r, g = divmod(i, self._grid)
        vals = []
        for a, size in zip(reversed(self.axes), reversed(self._sizes), strict=True):
            g, k = divmod(g, size)
            vals.append((a.name, a.values[k]))
        return {**self.rows[r], **dict(reversed(vals))}

    def __iter__(self) -> Iterator[dict]:
        return (self[i] for i in range(len(self)))

    def __eq__(self, other) -> bool:
        if isinstance(other, Sequence) and len(other) == len(self):
            return all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def key_sets(self) -> Iterator[tuple[int, list[str]]]:
        """(index of a point, its names) for one point of each list row: every point has the
        names of its row and of the axes."""
        axis_names = [a.name for a in self.axes]
        for r, row in enumerate(self.rows):
            yield r * self._grid, [*row, *axis_names]


def point_names(points: Sequence[dict]) -> list[str]:
    """The names of all points in the order of their first appearance."""
    if isinstance(points, PointSet):
        return list(dict.fromkeys(k for _, keys in points.key_sets() for k in keys))
    return list(dict.fromkeys(k for p in points for k in p))


def points_hash(points: Sequence[dict]) -> str:
    """sha256 of the canonical JSON of the list of points (16 hex digits), computed point by
    point: the same bytes as ``canonical(list(points))``, in constant memory."""
    h = hashlib.sha256(b"[")
    for k, p in enumerate(points):
        if k:
            h.update(b",")
        h.update(canonical(p).encode())
    h.update(b"]")
    return h.hexdigest()[:16]


def max_points() -> int:
    """The most points a sweep may hold (``FMU_DRILL_MAX_POINTS``, default 1e6)."""
    return int(float(os.environ.get("FMU_DRILL_MAX_POINTS", 1e6)))


_CAP = "a sweep holds at most that many points; FMU_DRILL_MAX_POINTS raises the cap"
JSON_LIST_BYTES = 256 << 20  # a --list file holding one JSON list is parsed whole


def canonical(obj) -> str:
    return json.dumps(clean(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)

