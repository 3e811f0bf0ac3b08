"""Trajectory of the coupled model (8)-(11): nodes, dense output, modes, events, Jacobians.

Dimensionless (MODEL.md section 2): time tau = t/t*, state z = (u, u', phi, phi', phi_top),
surface rho, delay tau_n, perturbed depth of cut D. The nodes are the integrator's own, with
left and right derivatives, so the dense output is its cubic Hermite interpolant.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ..errors import npz_kind, reading
from ..physics.laws import get as get_law
from ..physics.laws import law_of
from ..physics.laws.base import P_WIN
from . import coupled_model as K

EVENT_DTYPE = np.dtype([("t", float), ("mode_from", int), ("mode_to", int), ("kind", int),
                        ("u", float), ("up_before", float), ("up_after", float),
                        ("phi", float), ("phip", float), ("phi_top", float), ("D", float),
                        ("tau_n", float)])


def event_name(kind: int, law=None) -> str:
    """Name of event type ``kind`` of ``law`` (None: the default law)."""
    return (law or get_law()).event_names[int(kind)]


@dataclass
class CoupledTrajectory:
    """Recorded solution of (8)-(11).

    t: node times; y: (N, 6) values (u, u', phi, phi', rho, phi_top); fm, fp: (N, 6) left/
    right derivatives (fm[:, 0] is u' before a jump, fp[:, 0] after); mode: mode leaving each
    node; tau_n, sigma = t - tau_n, D, omega_top, w_in, omega_d (= omega0 + phi'(sigma)),
    vel_d (= v0 + rho'(sigma)) per node; events: ``EVENT_DTYPE``; history: initial (s, (u,
    u', phi, phi'), (u'', phi'')); window: what the record keeps of the run (``t_start``,
    ``t_end``, ``run_start``, ``record_every``, ``keep``, ``keep_nodes``, ``nodes``,
    ``dropped_nodes``, ``complete``; empty: the complete run).
    """

    params: object  # the law's dimensionless parameters (e.g. DimParams)
    options: dict
    t: np.ndarray
    y: np.ndarray
    fm: np.ndarray
    fp: np.ndarray
    mode: np.ndarray
    tau_n: np.ndarray
    D: np.ndarray
    omega_top: np.ndarray
    w_in: np.ndarray
    omega_d: np.ndarray
    vel_d: np.ndarray
    events: np.ndarray
    history: tuple
    steps: int
    wall_time: float
    status: int
    record_stride: int = 1
    meta: dict = field(default_factory=dict)
    window: dict = field(default_factory=dict)

    @classmethod
    def from_integrator(cls, integ) -> CoupledTrajectory:
        nodes, ev = integ.recorded()
        window = integ.kept(nodes, 0.0)
        events = np.zeros(len(ev), dtype=EVENT_DTYPE)
        for i, name in enumerate(EVENT_DTYPE.names):
            events[name] = ev[:, i]
        c = nodes.T
        return cls(params=integ.params, options=integ.options_dict(), t=c[K.O_T].copy(),
                   y=nodes[:, K.O_Y:K.O_Y + K.NC].copy(),
                   fm=nodes[:, K.O_FM:K.O_FM + K.NC].copy(),
                   fp=nodes[:, K.O_FP:K.O_FP + K.NC].copy(), mode=c[K.O_MODE].astype(int),
                   tau_n=c[K.O_TAUN].copy(), D=c[K.O_D].copy(), omega_top=c[K.O_OMTOP].copy(),
                   w_in=c[K.O_WIN].copy(), omega_d=c[K.O_OMD].copy(),
                   vel_d=c[K.O_VELD].copy(), events=events, history=integ.initial_history,
                   steps=integ.steps, wall_time=integ.wall_time, status=int(integ.status),
                   record_stride=int(integ.S[K.S_STRIDE]), window=window)

    @property
    def complete(self) -> bool:
        """The record holds the run from its start (nothing dropped by ``keep``)."""
        return bool(self.window.get("complete", True))

    @property
    def run_start(self) -> float:
        """Start time of the run (the first node of a complete record)."""
        return float(self.t[0]) if self.complete else float(self.window.get("run_start", 0.0))

    # -- columns -------------------------------------------------------------------------
    @property
    def u(self):
        return self.y[:, K.C_U]

    @property
    def up(self):
        return self.y[:, K.C_UP]

    @property
    def phi(self):
        return self.y[:, K.C_PHI]

    @property
    def phip(self):
        return self.y[:, K.C_PHIP]

    @property
    def rho(self):
        return self.y[:, K.C_RHO]

    @property
    def phi_top(self):
        return self.y[:, K.C_PHIT]

    @property
    def bounded(self) -> bool:
        return self.status != K.ST_UNBOUNDED

    @property
    def delta(self):
        """Depth of cut over L*, D + delta0 (<= 0: off bottom)."""
        return self.D + self.params.delta0

    # -- dense output --------------------------------------------------------------------
    def __call__(self, s, name: str = "u") -> np.ndarray:
        """Dense output at times s in [t0, t_end] of 'u', 'phi', 'rho' (Hermite with their
        derivatives) or "up", "phip" (Hermite of the velocities with the accelerations, using
        the one-sided values at jumps)."""
        s = np.asarray(s, dtype=float)
        t = self.t
        k = np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2)
        h = t[k + 1] - t[k]
        pos = {"u": K.C_U, "phi": K.C_PHI, "rho": K.C_RHO, "phi_top": K.C_PHIT}
        if name in pos:
            c = pos[name]
            y0, y1 = self.y[k, c], self.y[k + 1, c]
            f0, f1 = self.fp[k, c], self.fm[k + 1, c]
        elif name in ("up", "phip"):
            c = K.C_U if name == "up" else K.C_PHI
            y0, y1 = self.fp[k, c], self.fm[k + 1, c]
            f0, f1 = self.fp[k, c + 1], self.fm[k + 1, c + 1]
        else:
            raise ValueError(f"name = {name!r}: one of u, up, phi, phip, rho, phi_top")
        hs = np.where(h > 0, h, 1.0)
        th = np.where(h > 0, (s - t[k]) / hs, 1.0)
        th2, th3 = th * th, th * th * th
        return ((2 * th3 - 3 * th2 + 1) * y0 + (th3 - 2 * th2 + th) * h * f0
                + (-2 * th3 + 3 * th2) * y1 + (th3 - th2) * h * f1)

    def mode_fraction(self, modes, t_from: float = 0.0) -> float:
        """Fraction of [t_from, t_end] spent in the given modes."""
        dt = np.diff(self.t)
        sel = self.t[:-1] >= t_from
        tot = dt[sel].sum()
        if tot <= 0:
            return 0.0
        return float(dt[sel & np.isin(self.mode[:-1], modes)].sum() / tot)

    @property
    def law(self):
        """The bit-rock law of the run (from its parameters)."""
        return law_of(self.params)

    def mode_names(self) -> list[str]:
        names = self.law.mode_names
        return [names[m] for m in self.mode]

    # -- Jacobians -----------------------------------------------------------------------
    def jacobians(self):
        """(A, B, Bu) at the nodes, shapes (N, 5, 5), (N, 5, 5), (N, 5, 2).

        z = (u, u', phi, phi', phi_top); A = d f/d z, B = d f/d z(t - tau_n) (delay
        eliminated through (10), see :func:`fmu_drill.physics.coupled.jacobians`), Bu = d f/d
        (omega_top, w_in), for the mode leaving each node.
        """
        o = self.options
        n = self.t.size
        A = np.zeros((n, 5, 5))
        B = np.zeros((n, 5, 5))
        Bu = np.zeros((n, 5, 2))
        law = self.law
        P = law.param_vector(self.params, o["h"], 1e300, o["eps"], o["eta"], o["tau_s"],
                             o["frozen"])
        for i in range(n):
            P[P_WIN] = self.w_in[i]
            A[i], B[i], Bu[i] = law.jacobians(int(self.mode[i]), float(self.up[i]),
                                              float(self.phip[i]), float(self.D[i]),
                                              float(self.omega_d[i]), float(self.vel_d[i]), P)
        return A, B, Bu

    # -- persistence ---------------------------------------------------------------------
    _ARRAYS = ("t", "y", "fm", "fp", "mode", "tau_n", "D", "omega_top", "w_in", "omega_d",
               "vel_d", "events")

    def save(self, path) -> None:
        """Write an .npz file (arrays, plus parameters and options as JSON)."""
        meta = {"law": self.law.name, "params": self.params.to_dict(),
                "options": self.options, "steps": self.steps,
                "wall_time": self.wall_time, "status": self.status,
                "record_stride": self.record_stride, "meta": self.meta,
                "window": self.window, "units": "dimensionless (MODEL.md section 2)"}
        np.savez_compressed(path, **{k: getattr(self, k) for k in self._ARRAYS},
                            hist_s=self.history[0], hist_y=self.history[1],
                            hist_acc=self.history[2], meta=np.array(json.dumps(meta)))

    @classmethod
    def load(cls, path) -> CoupledTrajectory:
        """Read a file written by :meth:`save`; a missing, corrupted or other kind of file
        raises :class:`~fmu_drill.errors.FileFormatError`."""
        with reading(path, "an fmu-drill coupled trajectory file") as r:
            with np.load(path, allow_pickle=False) as z:
                if not {"meta", "tau_n", "hist_s", *cls._ARRAYS} <= set(z.files):
                    raise r.fail(npz_kind(z.files))
                meta = json.loads(str(z["meta"]))
                arrays = {k: z[k] for k in cls._ARRAYS}
                try:
                    params = get_law(meta.get("law")).dim_class(**meta["params"])
                except (TypeError, ValueError) as exc:
                    raise r.fail(f"parameters of another kind ({exc})") from None
                tr = cls(params=params, options=meta["options"],
                         history=(z["hist_s"], z["hist_y"], z["hist_acc"]),
                         steps=meta["steps"], wall_time=meta["wall_time"],
                         status=meta["status"], record_stride=meta["record_stride"],
                         meta=meta["meta"], window=meta.get("window", {}), **arrays)
            n = tr.t.size
            if (tr.t.ndim != 1 or n < 2 or tr.y.ndim != 2 or tr.y.shape[0] != n
                    or tr.fm.shape != tr.y.shape or tr.fp.shape != tr.y.shape
                    or any(getattr(tr, k).shape != (n,) for k in cls._ARRAYS[4:-1])
                    or tr.events.dtype != EVENT_DTYPE or not isinstance(tr.options, dict)):
                raise r.fail("arrays of inconsistent shapes")
        return tr
