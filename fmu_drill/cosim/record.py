"""What a co-simulation run keeps: :class:`CosimResult` (the recorded trajectory on the
communication grid) and :class:`Recorder` (every K-th communication point of a trailing window,
collected block by block from the master's working buffer, so memory is bounded whatever the
length of the run). Used by :mod:`.master`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError


@dataclass
class CosimResult:
    """Recorded co-simulation on the communication grid.

    t [s]: (N,) times; data: {"instance.variable": (N,) values in the variable's unit};
    units: {"instance.variable": unit}; steps: communication steps; rejected: steps redone
    after a rollback; wall_time [s]; algorithm; step [s]; meta (start values, FMU paths);
    kept: what the record keeps of the run (``t_start``, ``t_end``, ``run_start`` [s],
    ``record_every`` (every K-th communication point), ``keep`` [s], ``rows``, ``complete``).
    """

    t: np.ndarray
    data: dict
    units: dict
    steps: int
    rejected: int
    wall_time: float
    algorithm: str
    step: float
    meta: dict = field(default_factory=dict)
    kept: dict = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]

    def save(self, path) -> None:
        import json

        np.savez_compressed(path, t=self.t, **{k.replace(".", "__"): v
                                                for k, v in self.data.items()},
                            meta=np.array(json.dumps({
                                "units": self.units, "steps": self.steps,
                                "rejected": self.rejected, "wall_time": self.wall_time,
                                "algorithm": self.algorithm, "step": self.step,
                                "meta": self.meta, "kept": self.kept})))


class Recorder:
    """What a run keeps of its communication points: every ``record_every``-th one inside the
    trailing window of ``keep`` seconds (None: the whole run), collected block by block, so
    its memory is bounded by the window whatever the length of the run."""

    BLOCK = 4096  # rows of the master's working buffer

    def __init__(self, n: int, step: float, t0: float, record_every: int = 1,
                 keep: float | None = None):
        if int(record_every) != record_every or record_every < 1:
            raise ParameterError("record_every", record_every, "an integer >= 1")
        if keep is not None and not (keep > 0 and np.isfinite(keep)):
            raise ParameterError("keep", keep, "a time > 0 s (or None: the whole run)")
        self.n, self.step, self.t0 = n, step, t0
        self.every = int(record_every)
        self.keep = keep
        first = 0 if keep is None else max(0, n - int(np.floor(keep / step + 1e-9)))
        # first kept index: a multiple of record_every, at most the last one (never empty)
        self.first = min(-(-first // self.every) * self.every, n - n % self.every)
        self.rows: list[np.ndarray] = []
        self.brows: list[np.ndarray] = []
        self.index: list[np.ndarray] = []

    def add(self, rec: np.ndarray, brec: np.ndarray, k0: int, count: int) -> None:
        """Rows 0..count-1 of the working buffers are communication points k0..k0+count-1."""
        lo = max(self.first, k0)
        lo += (-lo) % self.every
        if lo >= k0 + count:
            return
        sel = np.arange(lo - k0, count, self.every)
        self.rows.append(rec[sel].copy())
        self.brows.append(brec[sel].copy())
        self.index.append(sel + k0)

    def result(self, ncol: int, nbool: int):
        """(times, real rows, boolean rows, kept) of everything added."""
        idx = np.concatenate(self.index) if self.index else np.zeros(0, dtype=int)
        rec = np.concatenate(self.rows) if self.rows else np.zeros((0, max(ncol, 1)))
        brec = (np.concatenate(self.brows) if self.brows
                else np.zeros((0, max(nbool, 1)), dtype=np.int32))
        t = self.t0 + self.step * idx
        kept = {"t_start": float(t[0]) if t.size else self.t0,
                "t_end": float(t[-1]) if t.size else self.t0, "run_start": self.t0,
                "record_every": self.every, "keep": self.keep, "rows": int(t.size),
                "complete": self.first == 0 and self.every == 1}
        return t, rec, brec, kept
