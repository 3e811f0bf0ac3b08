"""What every resumable kernel driver shares: its buffers, their snapshot and serialization.

A driver owns plain arrays (history, output, events, integer state, parameters) that its
compiled kernel modifies in place; ``_STATE`` names them and ``_K`` is the kernel module
(for the indices ``S_NREC``/``S_NEV`` of its integer state). Snapshots are deep copies, and
serialization is an .npz archive, so both reproduce a continuation bit for bit.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np


@dataclass
class IntegratorState:
    """A complete snapshot (deep copy) of an integrator."""

    arrays: dict


class BufferedKernelDriver:
    """Mixin: output/event flushing, history growth, exact state copy and serialization."""

    _STATE: tuple[str, ...] = ()
    _HISTORY: tuple[str, ...] = ("HT", "HY", "HFM", "HFP")
    _K = None  # the kernel module

    def _bind(self) -> None:
        """Hook: re-derive cached views of the buffers after they were replaced."""

    def _flush_out(self) -> None:
        r = self.S[self._K.S_NREC]
        if r:
            self._chunks.append(self.OUT[:r].copy())
        self.S[self._K.S_NREC] = 0

    def _flush_events(self) -> None:
        r = self.S[self._K.S_NEV]
        if r:
            self._ev_chunks.append(self.EV[:r].copy())
        self.S[self._K.S_NEV] = 0

    def _grow_history(self) -> None:
        cap = self.HT.shape[0] * 2
        for name in self._HISTORY:
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:])
            new[: old.shape[0]] = old
            setattr(self, name, new)
        self._bind()

    def get_state(self) -> IntegratorState:
        arrays = {k: getattr(self, k).copy() for k in self._STATE}
        arrays["chunks"] = [c.copy() for c in self._chunks]
        arrays["ev_chunks"] = [c.copy() for c in self._ev_chunks]
        arrays["scalars"] = (self.status, self.wall_time)
        return IntegratorState(arrays)

    def set_state(self, state: IntegratorState) -> None:
        a = state.arrays
        for k in self._STATE:
            setattr(self, k, a[k].copy())
        self._chunks = [c.copy() for c in a["chunks"]]
        self._ev_chunks = [c.copy() for c in a["ev_chunks"]]
        self.status, self.wall_time = a["scalars"]
        self._bind()

    def to_bytes(self) -> bytes:
        """Serialize the complete state (delay history included) exactly, as .npz bytes."""
        buf = io.BytesIO()
        extra = {f"chunk{i}": c for i, c in enumerate(self._chunks)}
        extra.update({f"evchunk{i}": c for i, c in enumerate(self._ev_chunks)})
        np.savez(buf, **{k: getattr(self, k) for k in self._STATE},
                 scalars=np.array([self.status, self.wall_time]), **extra)
        return buf.getvalue()

    def from_bytes(self, data: bytes) -> None:
        with np.load(io.BytesIO(data)) as z:
            for k in self._STATE:
                setattr(self, k, z[k].copy())
            self.status = int(z["scalars"][0])
            self.wall_time = float(z["scalars"][1])
            nc = sum(1 for k in z.files if k.startswith("chunk"))
            ne = sum(1 for k in z.files if k.startswith("evchunk"))
            self._chunks = [z[f"chunk{i}"].copy() for i in range(nc)]
            self._ev_chunks = [z[f"evchunk{i}"].copy() for i in range(ne)]
        self._bind()

    def recorded(self) -> tuple[np.ndarray, np.ndarray]:
        """(nodes, events) recorded so far: arrays with the kernel's OUT/EV columns."""
        out = self._chunks + [self.OUT[: self.S[self._K.S_NREC]]]
        ev = self._ev_chunks + [self.EV[: self.S[self._K.S_NEV]]]
        return np.concatenate(out, axis=0), np.concatenate(ev, axis=0)
