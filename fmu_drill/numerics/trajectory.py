"""Trajectory of the axial equation: nodes, dense output, modes, events, invariant, Jacobians.

The nodes are those of the integrator (with left and right derivatives, which differ at
events), so the dense output is the integrator's own cubic Hermite interpolant. Times and
states are dimensionless (MODEL.md section 3).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ..errors import npz_kind, reading
from ..physics.axial import AxialParams, MethodOptions, jacobians, saltation
from . import axial_model as K

EVENT_DTYPE = np.dtype([("t", float), ("mode_from", int), ("mode_to", int), ("w1", float),
                        ("w2", float), ("w2_delayed", float), ("surface", int)])


def event_kind(mode_from: int, mode_to: int) -> str:
    """Human name of a switching event."""
    names = {
        (K.VPLUS, K.VMINUS): "cross T- (V+ -> V-)",
        (K.VMINUS, K.VPLUS): "cross T+ (V- -> V+)",
        (K.VPLUS, K.SLIDE): "enter sliding from V+",
        (K.VMINUS, K.SLIDE): "enter sliding from V-",
        (K.SLIDE, K.VPLUS): "leave sliding at w1 = 0 into V+",
        (K.SLIDE, K.VMINUS): "leave sliding at w1 = -lambda into V-",
    }
    return names.get((mode_from, mode_to),
                     f"{K.MODE_NAMES[mode_from]} -> {K.MODE_NAMES[mode_to]}")


@dataclass
class Trajectory:
    """Recorded solution of (27)-(28).

    t: node times; y: (N, 2) states (w1, w2); fm, fp: left/right derivatives at the nodes;
    mode: mode of the segment that starts at each node; events: structured array
    (``EVENT_DTYPE``); history: initial (theta, w2, dw2 left, dw2 right) on [-tau, 0];
    invariant0: I at t = 0; window: what the record keeps of the run (``t_start``, ``t_end``,
    ``record_every``, ``keep``, ``keep_nodes``, ``nodes``, ``dropped_nodes``, ``complete``);
    a trajectory that is not complete starts at ``t_start`` > 0 and its dense output of w2
    does not reach back before it (the initial history is used only by a complete one).
    """

    params: AxialParams
    options: MethodOptions
    t: np.ndarray
    y: np.ndarray
    fm: np.ndarray
    fp: np.ndarray
    mode: np.ndarray
    events: np.ndarray
    history: tuple
    invariant0: float
    steps: int
    wall_time: float
    bounded: bool
    record_stride: int = 1
    meta: dict = field(default_factory=dict)
    window: dict = field(default_factory=dict)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_integrator(cls, integ) -> Trajectory:
        nodes, ev = integ.recorded()
        window = integ.kept(nodes, 0.0)
        events = np.zeros(len(ev), dtype=EVENT_DTYPE)
        for i, name in enumerate(EVENT_DTYPE.names):
            events[name] = ev[:, i]
        return cls(params=integ.params, options=integ.options, t=nodes[:, 0].copy(),
                   y=nodes[:, 1:3].copy(), fm=nodes[:, 3:5].copy(), fp=nodes[:, 5:7].copy(),
                   mode=nodes[:, 7].astype(int), events=events, history=integ.initial_history,
                   invariant0=float(integ.invariant0), steps=integ.steps,
                   wall_time=integ.wall_time, bounded=integ.bounded,
                   record_stride=int(integ.S[K.S_STRIDE]), window=window)

    @property
    def complete(self) -> bool:
        """The record holds the run from t = 0 (nothing dropped by ``keep``)."""
        return bool(self.window.get("complete", True))

    @property
    def t_start(self) -> float:
        """Start of the kept window (0 for a complete record)."""
        return float(self.t[0]) if self.t.size else 0.0

    # -- dense output ------------------------------------------------------------------
    @property
    def w1(self) -> np.ndarray:
        return self.y[:, 0]

    @property
    def w2(self) -> np.ndarray:
        return self.y[:, 1]

    def _all_nodes(self):
        """Initial-history nodes followed by the solution nodes (w2 component).

        Built once and cached (keyed on the arrays), so dense evaluations cost O(log N)."""
        key = (id(self.t), id(self.y), id(self.fm), id(self.fp), self.t.size, self.complete)
        hit = self._cache.get("all")
        if hit is not None and hit[0] == key:
            return hit[1]
        if self.complete:
            th, y, dyl, dyr = self.history
            t = np.concatenate([th[:-1], self.t])
            v = np.concatenate([y[:-1], self.y[:, 1]])
            fm = np.concatenate([dyl[:-1], self.fm[:, 1]])
            fp = np.concatenate([dyr[:-1], self.fp[:, 1]])
        else:
            t, v, fm, fp = self.t, self.y[:, 1], self.fm[:, 1], self.fp[:, 1]
        self._cache["all"] = (key, (t, v, fm, fp))
        self._cache.pop("cum", None)
        return t, v, fm, fp

    def _nodes(self, component: int):
        if component == 1:
            return self._all_nodes()
        return self.t, self.y[:, 0], self.fm[:, 0], self.fp[:, 0]

    def __call__(self, s, component: int = 1) -> np.ndarray:
        """Dense output (cubic Hermite) of w1 (component 0) or w2 (1) at times s >= 0.

        For w2, times in [-tau, 0) use the initial history.
        """
        s = np.asarray(s, dtype=float)
        t, v, fm, fp = self._nodes(component)
        k = np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2)
        h = t[k + 1] - t[k]
        th = np.where(h > 0, (s - t[k]) / np.where(h > 0, h, 1.0), 1.0)
        th2, th3 = th * th, th * th * th
        return ((2 * th3 - 3 * th2 + 1) * v[k] + (th3 - 2 * th2 + th) * h * fp[k]
                + (-2 * th3 + 3 * th2) * v[k + 1] + (th3 - th2) * h * fm[k + 1])

    def slope(self, s, component: int = 1) -> np.ndarray:
        """Derivative of the dense output at times s (the left limit at a node)."""
        s = np.asarray(s, dtype=float)
        t, v, fm, fp = self._nodes(component)
        k = np.clip(np.searchsorted(t, s, side="left") - 1, 0, t.size - 2)
        h = t[k + 1] - t[k]
        hh = np.where(h > 0, h, 1.0)
        x = (s - t[k]) / hh
        return ((6 * x * x - 6 * x) * (v[k] - v[k + 1]) / hh + (3 * x * x - 4 * x + 1) * fp[k]
                + (3 * x * x - 2 * x) * fm[k + 1])

    def integral_w2(self, a, b) -> np.ndarray:
        """Exact integral of the dense w2 over [a, b] (vectorized over a, b)."""
        t, v, fm, fp = self._all_nodes()
        h = np.diff(t)
        cum = self._cache.get("cum")
        if cum is None or cum.size != t.size:
            seg = h * (v[:-1] + v[1:]) / 2 + h * h * (fp[:-1] - fm[1:]) / 12
            cum = self._cache["cum"] = np.concatenate([[0.0], np.cumsum(seg)])

        def prim(s):
            s = np.asarray(s, dtype=float)
            k = np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2)
            hk = h[k]
            th = np.where(hk > 0, (s - t[k]) / np.where(hk > 0, hk, 1.0), 0.0)
            th2, th3, th4 = th**2, th**3, th**4
            part = hk * ((0.5 * th4 - th3 + th) * v[k] + (0.25 * th4 - 2 * th3 / 3 + 0.5 * th2)
                         * hk * fp[k] + (-0.5 * th4 + th3) * v[k + 1]
                         + (0.25 * th4 - th3 / 3) * hk * fm[k + 1])
            return cum[k] + part

        return prim(b) - prim(a)

    def invariant(self) -> np.ndarray:
        """I(t) = w1(t) + int_{t - tau}^{t} w2 at the nodes (needs record_stride = 1); NaN
        where t - tau lies before a kept window's start."""
        out = self.y[:, 0] + self.integral_w2(self.t - self.params.tau, self.t)
        if not self.complete:
            out[self.t - self.params.tau < self.t_start] = np.nan
        return out

    # -- modes and Jacobians -------------------------------------------------------------
    def segment_durations(self) -> np.ndarray:
        return np.diff(self.t)

    def jacobians(self):
        """(A, B) at the nodes: d f/d x and d f/d x(t - tau) of the mode leaving each node."""
        return jacobians(self.mode, self.y[:, 1], self.params, self.options)

    def saltation_matrices(self) -> np.ndarray:
        """Saltation matrices (n_events, 2, 2) of the recorded events."""
        out = np.zeros((len(self.events), 2, 2))
        for i, e in enumerate(self.events):
            out[i] = saltation(int(e["mode_from"]), int(e["mode_to"]), float(e["w1"]),
                               float(e["w2"]), float(e["w2_delayed"]), self.params, self.options)
        return out

    # -- persistence ---------------------------------------------------------------------
    def save(self, path) -> None:
        """Write an .npz file (arrays, plus parameters and options as JSON)."""
        meta = {"params": self.params.to_dict(), "options": self.options.__dict__,
                "invariant0": self.invariant0, "steps": self.steps,
                "wall_time": self.wall_time, "bounded": self.bounded,
                "record_stride": self.record_stride, "meta": self.meta,
                "window": self.window, "units": "dimensionless (MODEL.md section 3)"}
        np.savez_compressed(path, t=self.t, y=self.y, fm=self.fm, fp=self.fp, mode=self.mode,
                            events=self.events, hist_theta=self.history[0],
                            hist_w2=self.history[1], hist_dw2=self.history[2],
                            hist_dw2_right=self.history[3],
                            meta=np.array(json.dumps(meta)))

    @classmethod
    def load(cls, path) -> Trajectory:
        """Read a file written by :meth:`save`; a missing, corrupted or other kind of file
        raises :class:`~fmu_drill.errors.FileFormatError`."""
        with reading(path, "an fmu-drill axial trajectory file") as r:
            with np.load(path, allow_pickle=False) as z:
                if not {"meta", "t", "y", "hist_theta"} <= set(z.files):
                    raise r.fail(npz_kind(z.files))
                meta = json.loads(str(z["meta"]))
                tr = cls(params=AxialParams(**meta["params"]),
                         options=MethodOptions(**meta["options"]), t=z["t"], y=z["y"],
                         fm=z["fm"], fp=z["fp"], mode=z["mode"], events=z["events"],
                         history=(z["hist_theta"], z["hist_w2"], z["hist_dw2"],
                                  z["hist_dw2_right"]),
                         invariant0=meta["invariant0"], steps=meta["steps"],
                         wall_time=meta["wall_time"], bounded=meta["bounded"],
                         record_stride=meta["record_stride"], meta=meta["meta"],
                         window=meta.get("window", {}))
            n = tr.t.size
            if (tr.t.ndim != 1 or n < 2 or tr.y.shape != (n, 2) or tr.fm.shape != (n, 2)
                    or tr.fp.shape != (n, 2) or tr.mode.shape != (n,)
                    or tr.events.dtype != EVENT_DTYPE
                    or len({len(a) for a in tr.history}) != 1):
                raise r.fail("arrays of inconsistent shapes")
        return tr
