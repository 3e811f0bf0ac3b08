"""The sweep file (JSON lines): header, records, resume (docs/studies.md, "The sweep file").

The file is read line by line (a resume keeps one bit per point, not the records), and the
run that writes it holds an exclusive lock on it (``fcntl.flock``): a second sweep on the same
file, with or without ``--resume``, is refused before any work instead of writing duplicate
lines.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import FileFormatError, ParameterError
from ..jsonutil import json_clean as clean
from .sweep_models import VOLATILE, SweepSpec
from .sweep_points import canonical, point_names, points_hash

FORMAT = 1
KIND = "fmu-drill sweep file"


def header(spec: SweepSpec, points: Sequence[dict]) -> dict:
    """The file's first line: identifies the sweep (model, spec, points)."""
    ph = points_hash(points)
    ident = spec.identity()
    sid = hashlib.sha256(canonical({"spec": ident, "points": ph}).encode()).hexdigest()[:16]
    return {"fmu_drill_sweep": FORMAT, "id": sid, "model": spec.model, "spec": ident,
            "names": point_names(points), "points": len(points), "points_hash": ph}


def _damaged(path: Path, k: int, why: str) -> FileFormatError:
    return FileFormatError(path, f"not an {KIND} (line {k + 1}: {why})", KIND)


def iter_lines(path: str | Path) -> Iterator[tuple[int, dict]]:
    """(line number from 0, object) of every complete line; a last line cut by a kill (no
    newline, or not JSON) ends the iteration. The generator's return value (``StopIteration``
    .value) is the length of the file's sound part."""
    path = Path(path)
    keep = 0
    pending = None  # a complete line that is not JSON: fine only if it is the last one
    with open(path, "rb") as f:
        for k, line in enumerate(f):
            if not line.endswith(b"\n"):
                break  # written partly before a crash
            if pending is not None:
                raise _damaged(path, pending[0], pending[1])
            try:
                obj = json.loads(line)
            except UnicodeDecodeError:
                raise _damaged(path, k, "binary data, not JSON text") from None
            except json.JSONDecodeError:
                pending = (k, "not one JSON object; the file is damaged")
                continue
            if not isinstance(obj, dict):
                raise _damaged(path, k, "not a JSON object")
            keep += len(line)
            yield k, obj
    return keep


def _records(path: Path) -> tuple[dict | None, list[dict], int]:
    head, recs = None, []
    it = iter_lines(path)
    while True:
        try:
            k, obj = next(it)
        except StopIteration as stop:
            return head, recs, stop.value
        if k == 0:
            head = obj
        else:
            recs.append(obj)


def _read(path: Path, what):
    """``what()``, with the errors of opening ``path`` as FileFormatError."""
    try:
        return what()
    except IsADirectoryError:
        raise FileFormatError(path, f"is a folder, not an {KIND}", KIND) from None
    except FileNotFoundError:
        raise FileFormatError(path, "no such file", KIND) from None
    except PermissionError:
        raise FileFormatError(path, "cannot be read (permission denied)", KIND) from None


def read_records(path: str | Path, repair: bool = False) -> tuple[dict | None, list[dict]]:
    """(header, point records) of a sweep file. A last line cut by a kill (no newline or not
    JSON) is ignored, and removed from the file when ``repair``."""
    path = Path(path)
    head, recs, keep = _read(path, lambda: _records(path))
    if repair and keep < path.stat().st_size:
        _truncate(path, keep)
    return head, recs


def _truncate(path: Path, size: int) -> None:
    with open(path, "r+b") as f:
        f.truncate(size)
        f.flush()
        os.fsync(f.fileno())


def _check_header(head, path: Path) -> None:
    if not isinstance(head, dict) or head.get("fmu_drill_sweep") != FORMAT:
        raise FileFormatError(path, f"not an {KIND} (no header line with fmu_drill_sweep "
                              f"= {FORMAT})", KIND)


def load_sweep(path: str | Path) -> tuple[dict, list[dict]]:
    """(header, records sorted by index) of a sweep file."""
    path = Path(path)
    head, recs = read_records(path)
    _check_header(head, path)
    if not all(isinstance(r.get("index"), int) for r in recs):
        raise FileFormatError(path, f"not an {KIND} (a record without an index)", KIND)
    return head, sorted(recs, key=lambda r: r["index"])


def first_error(path: str | Path) -> str | None:
    """The error of the first failed record of a sweep file (read line by line)."""
    for k, rec in iter_lines(path):
        if k and rec.get("error"):
            return str(rec["error"])
    return None


def comparable(rec: dict) -> dict:
    """A record without its machine-dependent entries (timings)."""
    return {k: v for k, v in rec.items() if k not in VOLATILE}


@dataclass
class Finished:
    """The points a resumed file holds already: one flag per point, their count, how many of
    them failed, and the first error seen."""

    flags: bytearray
    count: int = 0
    failed: int = 0
    first_error: str | None = None

    def __contains__(self, i: int) -> bool:
        return bool(self.flags[i])

    def __len__(self) -> int:
        return self.count

    def add(self, i: int, error) -> None:
        if not self.flags[i]:
            self.flags[i] = 1
            self.count += 1
            if error:
                self.failed += 1
                self.first_error = self.first_error or str(error)


def prepare_output(path: str | Path, head: dict, points: Sequence[dict], resume: bool
                   ) -> Finished:
    """Check the output file before any work; return the points it holds already.

    Without ``resume`` an existing file is refused; with it, the file must hold the same
    sweep (same id) and its records the same params as the points. A last line cut by a kill
    is removed. Read line by line: memory does not grow with the file."""
    path = Path(path)
    done = Finished(bytearray(len(points)))
    if path.is_dir():
        raise ParameterError("--out", str(path), "a file, not a folder")
    if not (path.exists() and path.stat().st_size > 0):
        if path.parent and not path.parent.exists():
            raise ParameterError("--out", str(path), "a file in an existing folder")
        return done
    if not resume:
        raise ParameterError("--out", str(path), "a new file (it exists: add --resume to "
                             "continue that sweep, or remove it)")
    try:
        keep = _read(path, lambda: _resume_records(path, head, points, done))
    except FileFormatError as exc:
        raise ParameterError("--resume", str(path), f"a file written by fmu-drill sweep "
                             f"({exc.problem})") from None
    if keep < path.stat().st_size:
        _truncate(path, keep)  # drop a line cut by the kill
    return done


def _resume_records(path: Path, head: dict, points, done: Finished) -> int:
    it = iter_lines(path)
    try:
        _, old = next(it)
    except StopIteration:
        old = None
    if not old or old.get("fmu_drill_sweep") != FORMAT:
        raise ParameterError("--resume", str(path), "a file written by fmu-drill sweep")
    if old.get("id") != head["id"]:
        diff = [k for k in ("model", "spec", "points_hash") if old.get(k) != head.get(k)]
        raise ParameterError("--resume", str(path), "a file of this sweep (it holds sweep "
                             f"{old.get('id')}, this is {head['id']}; different "
                             f"{', '.join(diff) or 'id'})")
    while True:
        try:
            _, r = next(it)
        except StopIteration as stop:
            return stop.value
        i = r.get("index")
        if not isinstance(i, int) or not 0 <= i < len(points) or \
                r.get("params") != clean(points[i]):
            raise ParameterError("--resume", str(path), f"records of this sweep (record "
                                 f"{i} does not match point {i})")
        done.add(i, r.get("error"))


@contextlib.contextmanager
def locked(path: str | Path):
    """Hold an exclusive lock on the sweep file ``path`` for the run (created empty if it does
    not exist, and removed again if it is still empty at the end). Yields the lock's file
    descriptor (forked pool workers close their copy). Where ``fcntl`` is missing (Windows)
    nothing is locked."""
    path = Path(path)
    created = False
    try:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666)
            created = True
        except FileExistsError:
            fd = os.open(path, os.O_RDWR)
    except IsADirectoryError:
        raise ParameterError("--out", str(path), "a file, not a folder") from None
    except FileNotFoundError:
        raise ParameterError("--out", str(path), "a file in an existing folder") from None
    except OSError as exc:
        raise ParameterError("--out", str(path), f"a file this process can write "
                             f"({os.strerror(exc.errno) if exc.errno else exc})") from None
    try:
        _lock(fd, path)
        yield fd
    finally:
        try:
            if created and os.fstat(fd).st_size == 0:
                path.unlink(missing_ok=True)
        finally:
            os.close(fd)


def _lock(fd: int, path: Path) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise ParameterError("--out", str(path), "a file no other sweep is writing "
                                 "(another fmu-drill sweep holds its lock: wait for it to "
                                 "end or stop it, then --resume)") from None
        raise


class Writer:
    """Appends one line per record, flushed and fsynced at once."""

    def __init__(self, path: Path, head: dict | None):
        try:
            self.f = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise ParameterError("--out", str(path), f"a file this process can write "
                                 f"({os.strerror(exc.errno) if exc.errno else exc})") from None
        if head is not None:
            self.write(head)

    def write(self, obj: dict) -> None:
        self.f.write(json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()
