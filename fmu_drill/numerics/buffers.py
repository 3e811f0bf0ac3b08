"""What every resumable kernel driver shares: its buffers, their snapshot and serialization.

A driver owns plain arrays (history, output, events, integer state, parameters) that its
compiled kernel modifies in place; ``_STATE`` names them and ``_K`` is the kernel module
(for the indices ``S_NREC``/``S_NEV`` of its integer state). Snapshots are deep copies, and
serialization is an .npz archive, so both reproduce a continuation bit for bit.

What is kept of the record is bounded: ``keep`` (a trailing window in the driver's time
unit, None: everything) and ``keep_nodes`` (a cap on the retained nodes) drop whole flushed
chunks that lie entirely before the window, so the retained nodes (and events) never exceed
the window plus one chunk; :meth:`recorded` trims to the window exactly. Column 0 of the
output and event buffers is time. ``dropped_nodes``/``dropped_events`` count what was
discarded (part of the state).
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
    _ERROR: type = RuntimeError  # the driver's IntegrationError
    keep: float | None = None  # trailing window kept (time units of the driver), None: all
    keep_nodes: int | None = None  # at most this many nodes kept, None: no cap
    dropped_nodes: int = 0
    dropped_events: int = 0

    def _bind(self) -> None:
        """Hook: re-derive cached views of the buffers after they were replaced."""

    def set_keep(self, keep: float | None = None, keep_nodes: int | None = None) -> None:
        """Keep only the trailing ``keep`` time units and at most ``keep_nodes`` nodes of the
        record (None: no limit). Events are kept over the same window."""
        from ..errors import ParameterError

        if keep is not None and not (keep > 0 and np.isfinite(keep)):
            raise ParameterError("keep", keep, "a finite time > 0 (or None: everything)")
        if keep_nodes is not None and (int(keep_nodes) != keep_nodes or keep_nodes < 2):
            raise ParameterError("keep_nodes", keep_nodes, "an integer >= 2 (or None)")
        self.keep = None if keep is None else float(keep)
        self.keep_nodes = None if keep_nodes is None else int(keep_nodes)

    def _window_start(self, t_now: float) -> float:
        return -np.inf if self.keep is None else t_now - self.keep

    def _drop_old(self, chunks: list, current: int, nodes: bool) -> None:
        """Drop leading chunks that lie entirely before the window (or beyond the node cap)."""
        if not chunks:
            return
        t_now = float(chunks[-1][-1, 0])
        t_cut = self._window_start(t_now)
        cap = self.keep_nodes if nodes else None
        total = sum(c.shape[0] for c in chunks) + current
        while len(chunks) > 1:
            first = chunks[0].shape[0]
            before = float(chunks[1][0, 0]) <= t_cut
            over = cap is not None and total - first >= cap
            if not (before or over):
                break
            chunks.pop(0)
            total -= first
            if nodes:
                self.dropped_nodes += first
            else:
                self.dropped_events += first

    def held_bytes(self) -> int:
        """Bytes of record, events and history this driver holds now."""
        return (sum(c.nbytes for c in self._chunks) + sum(c.nbytes for c in self._ev_chunks)
                + sum(getattr(self, k).nbytes for k in self._STATE))

    def _check_memory(self, extra: int = 0) -> None:
        """Stop (the driver's IntegrationError) before the buffers pass the memory budget.

        The budget checks before a run refuse parameters whose history or kept record is too
        large; this catches what only the run shows: events or steps far denser than the
        step suggests (chattering in a band narrower than the step, say), which would grow
        the buffers until the machine runs out of memory."""
        from . import budget

        held, limit = self.held_bytes() + extra, budget.memory_limit()
        if held <= limit:
            return
        nodes = sum(c.shape[0] for c in self._chunks)
        events = sum(c.shape[0] for c in self._ev_chunks)
        raise self._ERROR(
            f"the run holds {budget.human_bytes(held)} of record and history at t = "
            f"{self.t:.9g} ({nodes} nodes, {events} events kept), over the limit "
            f"FMU_DRILL_MEMORY_LIMIT = {budget.human_bytes(limit)}: events or steps are far "
            "denser than the step h (chattering, e.g. a switch band narrower than the step); "
            "widen the band, lower h, keep a shorter window, or raise the limit")

    def _flush_out(self) -> None:
        r = self.S[self._K.S_NREC]
        if r:
            self._chunks.append(self.OUT[:r].copy())
        self.S[self._K.S_NREC] = 0
        self._drop_old(self._chunks, 0, True)
        self._check_memory(self.OUT.nbytes)  # room for the next chunk

    def _flush_events(self) -> None:
        r = self.S[self._K.S_NEV]
        if r:
            self._ev_chunks.append(self.EV[:r].copy())
        self.S[self._K.S_NEV] = 0
        # events are dropped with the nodes' window (their times), never by count
        if self.keep is not None:
            self._drop_old(self._ev_chunks, 0, False)
        self._check_memory(self.EV.nbytes)

    def _grow_history(self) -> None:
        cap = self.HT.shape[0] * 2
        self._check_memory(sum(getattr(self, k).nbytes for k in self._HISTORY))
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
        arrays["scalars"] = (self.status, self.wall_time, self.dropped_nodes,
                             self.dropped_events)
        return IntegratorState(arrays)

    def set_state(self, state: IntegratorState) -> None:
        a = state.arrays
        for k in self._STATE:
            setattr(self, k, a[k].copy())
        self._chunks = [c.copy() for c in a["chunks"]]
        self._ev_chunks = [c.copy() for c in a["ev_chunks"]]
        self.status, self.wall_time = a["scalars"][:2]
        self.dropped_nodes, self.dropped_events = (a["scalars"][2:] or (0, 0))
        self._bind()

    def to_bytes(self) -> bytes:
        """Serialize the complete state (delay history included) exactly, as .npz bytes."""
        buf = io.BytesIO()
        extra = {f"chunk{i}": c for i, c in enumerate(self._chunks)}
        extra.update({f"evchunk{i}": c for i, c in enumerate(self._ev_chunks)})
        np.savez(buf, **{k: getattr(self, k) for k in self._STATE},
                 scalars=np.array([self.status, self.wall_time, self.dropped_nodes,
                                   self.dropped_events]), **extra)
        return buf.getvalue()

    def from_bytes(self, data: bytes) -> None:
        with np.load(io.BytesIO(data)) as z:
            for k in self._STATE:
                setattr(self, k, z[k].copy())
            self.status = int(z["scalars"][0])
            self.wall_time = float(z["scalars"][1])
            sc = z["scalars"]
            self.dropped_nodes = int(sc[2]) if sc.size > 2 else 0
            self.dropped_events = int(sc[3]) if sc.size > 3 else 0
            nc = sum(1 for k in z.files if k.startswith("chunk"))
            ne = sum(1 for k in z.files if k.startswith("evchunk"))
            self._chunks = [z[f"chunk{i}"].copy() for i in range(nc)]
            self._ev_chunks = [z[f"evchunk{i}"].copy() for i in range(ne)]
        self._bind()

    def recorded(self) -> tuple[np.ndarray, np.ndarray]:
        """(nodes, events) recorded so far: arrays with the kernel's OUT/EV columns, trimmed
        to the kept window (its first node is the last one at or before t - keep)."""
        out = self._chunks + [self.OUT[: self.S[self._K.S_NREC]]]
        ev = self._ev_chunks + [self.EV[: self.S[self._K.S_NEV]]]
        nodes = np.concatenate(out, axis=0)
        events = np.concatenate(ev, axis=0)
        if nodes.shape[0] == 0 or (self.keep is None and self.keep_nodes is None):
            return nodes, events
        t = nodes[:, 0]
        k = max(int(np.searchsorted(t, self._window_start(float(t[-1])), side="right")) - 1, 0)
        if self.keep_nodes is not None:
            k = max(k, t.size - self.keep_nodes)
        if k:
            nodes = nodes[k:]
        if events.shape[0] and k:
            events = events[events[:, 0] >= nodes[0, 0]]
        return nodes, events

    def kept(self, nodes: np.ndarray, run_start: float = 0.0) -> dict:
        """What ``nodes`` (from :meth:`recorded`) keep of the run: the window [t_start, t_end],
        the decimation ``record_every``, the settings, and whether it is the complete run."""
        held = int(self.S[self._K.S_NREC]) + sum(c.shape[0] for c in self._chunks)
        dropped = int(self.dropped_nodes + held - nodes.shape[0])
        return {"t_start": float(nodes[0, 0]) if nodes.shape[0] else run_start,
                "t_end": float(nodes[-1, 0]) if nodes.shape[0] else run_start,
                "run_start": float(run_start), "record_every": int(self.S[self._K.S_STRIDE]),
                "keep": self.keep, "keep_nodes": self.keep_nodes, "nodes": int(nodes.shape[0]),
                "dropped_nodes": dropped, "dropped_events": int(self.dropped_events),
                "complete": dropped == 0}
