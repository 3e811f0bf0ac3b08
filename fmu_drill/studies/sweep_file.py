"""The sweep file (JSON lines): header, records, resume (docs/studies.md, "The sweep file")."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path

from ..errors import ParameterError
from ..jsonutil import json_clean as clean
from .sweep_models import VOLATILE, SweepSpec
from .sweep_points import canonical

FORMAT = 1


def header(spec: SweepSpec, points: Sequence[dict]) -> dict:
    """The file's first line: identifies the sweep (model, spec, points)."""
    ph = hashlib.sha256(canonical(points).encode()).hexdigest()[:16]
    ident = spec.identity()
    sid = hashlib.sha256(canonical({"spec": ident, "points": ph}).encode()).hexdigest()[:16]
    names = list(dict.fromkeys(k for p in points for k in p))  # order of first appearance
    return {"fmu_drill_sweep": FORMAT, "id": sid, "model": spec.model, "spec": ident,
            "names": names, "points": len(points), "points_hash": ph}



def read_records(path: str | Path, repair: bool = False) -> tuple[dict | None, list[dict]]:
    """(header, point records) of a sweep file. A last line cut by a kill (no newline or not
    JSON) is ignored, and removed from the file when ``repair``."""
    path = Path(path)
    data = path.read_bytes()
    if not data:
        return None, []
    lines = data.split(b"\n")
    complete = lines[:-1]  # the part after the last newline is unfinished (or empty)
    keep = len(data) - len(lines[-1])
    recs: list[dict] = []
    head = None
    for k, line in enumerate(complete):
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            if k == len(complete) - 1:  # written partly before a crash: drop it
                keep -= len(line) + 1
                break
            raise ParameterError("sweep file", f"{path} line {k + 1}", "one JSON object per "
                                 "line (the file is damaged)") from None
        if k == 0:
            head = obj
        else:
            recs.append(obj)
    if repair and keep < len(data):
        with open(path, "r+b") as f:
            f.truncate(keep)
            f.flush()
            os.fsync(f.fileno())
    return head, recs


def load_sweep(path: str | Path) -> tuple[dict, list[dict]]:
    """(header, records sorted by index) of a sweep file."""
    head, recs = read_records(path)
    if not head or head.get("fmu_drill_sweep") != FORMAT:
        raise ParameterError("sweep file", str(path), "a file written by fmu-drill sweep "
                             "(header line with fmu_drill_sweep = 1)")
    return head, sorted(recs, key=lambda r: r["index"])


def comparable(rec: dict) -> dict:
    """A record without its machine-dependent entries (timings)."""
    return {k: v for k, v in rec.items() if k not in VOLATILE}


def prepare_output(path: str | Path, head: dict, points: Sequence[dict], resume: bool
                   ) -> dict[int, dict]:
    """Check the output file before any work; return the finished records (by index).

    Without ``resume`` an existing file is refused; with it, the file must hold the same
    sweep (same id) and its records the same params as the points."""
    path = Path(path)
    if path.exists() and path.stat().st_size > 0:
        if not resume:
            raise ParameterError("--out", str(path), "a new file (it exists: add --resume to "
                                 "continue that sweep, or remove it)")
        old, recs = read_records(path, repair=False)
        if not old or old.get("fmu_drill_sweep") != FORMAT:
            raise ParameterError("--resume", str(path), "a file written by fmu-drill sweep")
        if old.get("id") != head["id"]:
            diff = [k for k in ("model", "spec", "points_hash") if old.get(k) != head.get(k)]
            raise ParameterError("--resume", str(path), "a file of this sweep (it holds sweep "
                                 f"{old.get('id')}, this is {head['id']}; different "
                                 f"{', '.join(diff) or 'id'})")
        done: dict[int, dict] = {}
        for r in recs:
            i = r.get("index")
            if not isinstance(i, int) or not 0 <= i < len(points) or \
                    r.get("params") != clean(points[i]):
                raise ParameterError("--resume", str(path), f"records of this sweep (record "
                                     f"{i} does not match point {i})")
            done.setdefault(i, r)
        read_records(path, repair=True)  # drop a line cut by the kill
        return done
    if path.parent and not path.parent.exists():
        raise ParameterError("--out", str(path), "a file in an existing folder")
    return {}


class Writer:
    """Appends one line per record, flushed and fsynced at once."""

    def __init__(self, path: Path, head: dict | None):
        self.f = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        if head is not None:
            self.write(head)

    def write(self, obj: dict) -> None:
        self.f.write(json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()


