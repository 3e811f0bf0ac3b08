"""TEMPORARY STUB of ``fmu_drill.physics.drillbit.DrillBitModel`` (coupled-model contract).

The coupled model (issue 4) is written in parallel; until it lands, the DrillBit FMU is
developed against this stand-in, which follows the contract's interface exactly but not its
numerics: semi-implicit Euler with a fixed step, linear interpolation of the history, smoothed
contact (the friction name is accepted but ignored), no surface tracking after a bounce.
Delete this module when ``fmu_drill/physics/drillbit.py`` exists.
"""

from __future__ import annotations

import io
import math
from bisect import bisect_left
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StubSIParams:
    """Field-like SI set (Richard et al. style): see the contract's ``SIParams``."""

    a: float = 0.108
    n: int = 4
    eps: float = 60e6
    zeta: float = 0.6
    sigma: float = 60e6
    l: float = 1.2e-3
    mu: float = 0.6
    gamma: float = 1.0
    I: float = 116.0
    M: float = 40e3
    C: float = 939.0
    W0: float = 50e3
    Omega0: float = 10.47


class StubDrillBitModel:
    """Interface of the contract's ``DrillBitModel`` (SI, seconds)."""

    state_names = ("phi_bit", "omega_bit", "depth", "rop")

    def __init__(self, params, friction: str = "filippov", h: float | None = None,
                 perturbation: float = 0.0):
        p = params
        self.p = p
        self.friction = friction
        self.h = float(h) if h else 1e-4
        self.kc = p.n * p.a * p.zeta * p.eps  # N/m: d Wc / d d
        self.kt = p.n * p.a * p.a / 2 * p.eps  # N: d Tc / d d
        self.wf = p.n * p.a * p.l * p.sigma  # N: full contact force
        self.tf = p.mu * p.gamma * p.a / 2 * self.wf  # N m: full contact torque
        self.veps = 1e-4  # m/s: contact smoothing width
        d0 = (p.W0 - self.wf) / self.kc
        tn0 = 2 * math.pi / (p.n * p.Omega0)
        v0 = d0 / tn0
        t0 = self.kt * d0 + self.tf * self._contact(v0)
        self.t = 0.0
        self.x = [0.0, p.Omega0, 0.0, v0]
        self.phi_top = t0 / p.C
        self.omega_top = p.Omega0
        self.wob_in = p.W0
        self.stuck = 0
        self.tn = tn0
        m = int(math.ceil(2.0 * tn0 / self.h)) + 2
        self.ht = [-(m - 1 - k) * self.h for k in range(m)]
        self.hphi = [p.Omega0 * s for s in self.ht]
        self.hu = [v0 * s for s in self.ht]
        self.head = 0
        self._aux = self._forces(self.x, self._delayed()[1])

    # -- physics of the stub -------------------------------------------------------------
    def _contact(self, v):
        return 0.5 * (1.0 + (2.0 / math.pi) * math.atan(v / self.veps))

    def _contact_slope(self, v):
        r = v / self.veps
        return (1.0 / math.pi) / (self.veps * (1.0 + r * r))

    def _delayed(self):
        """(t_n, U(t - t_n), Phi(t - t_n)) by inverse interpolation of Phi on the history."""
        target = self.x[0] - 2.0 * math.pi / self.p.n
        k = bisect_left(self.hphi, target, self.head)
        if k <= self.head:
            k = self.head + 1
        if k >= len(self.hphi):
            k = len(self.hphi) - 1
        p0, p1 = self.hphi[k - 1], self.hphi[k]
        th = 0.0 if p1 == p0 else (target - p0) / (p1 - p0)
        s = self.ht[k - 1] + th * (self.ht[k] - self.ht[k - 1])
        ud = self.hu[k - 1] + th * (self.hu[k] - self.hu[k - 1])
        return self.t - s, ud, target

    def _forces(self, x, ud):
        d = x[2] - ud
        if d <= 0.0:
            return d, 0.0, 0.0
        c = self._contact(x[3])
        return d, self.kc * d + self.wf * c, self.kt * d + self.tf * c

    def rhs(self, x, xd, omega_top, phi_top=None):
        """Slip-phase field x' = f(x, x(t - t_n), omega_top), x = (Phi, Phi', U, U')."""
        p = self.p
        pt = self.phi_top if phi_top is None else phi_top
        if self.stuck:
            return np.zeros(4)
        _, w, tq = self._forces(x, xd[2])
        return np.array([x[1], (p.C * (pt - x[0]) - tq) / p.I, x[3], (self.wob_in - w) / p.M])

    # -- contract ------------------------------------------------------------------------
    def set_inputs(self, omega_top: float, wob: float | None = None) -> None:
        self.omega_top = float(omega_top)
        if wob is not None:
            self.wob_in = float(wob)

    def advance(self, t_end: float) -> None:
        p, h = self.p, self.h
        while self.t < t_end - 1e-12 * (1.0 + abs(t_end)):
            dt = min(h, t_end - self.t)
            tn, ud, _ = self._delayed()
            self.tn = tn
            x = self.x
            self.phi_top += dt * self.omega_top
            d, w, tq = self._forces(x, ud)
            ts = p.C * (self.phi_top - x[0])
            if self.stuck:
                if ts > tq:
                    self.stuck = 0
            if not self.stuck:
                om = x[1] + dt * (ts - tq) / p.I
                v = x[3] + dt * (self.wob_in - w) / p.M
                if om <= 0.0:
                    om, v, self.stuck = 0.0, 0.0, 1
                x[1], x[3] = om, v
                x[0] += dt * om
                x[2] += dt * v
            self.t += dt
            self.ht.append(self.t)
            self.hphi.append(x[0] if x[0] > self.hphi[-1] else self.hphi[-1])
            self.hu.append(x[2])
            self._trim()
        self.tn, ud, _ = self._delayed()
        self._aux = self._forces(self.x, ud)

    def _trim(self):
        # bounded memory: drop nodes older than the delay (keep two spare nodes)
        target = self.x[0] - 2.0 * math.pi / self.p.n
        k = bisect_left(self.hphi, target, self.head) - 2
        if k > self.head:
            self.head = k
        if self.head > 4096 and self.head > len(self.ht) // 2:
            for name in ("ht", "hphi", "hu"):
                setattr(self, name, getattr(self, name)[self.head:])
            self.head = 0

    def outputs(self) -> dict[str, float]:
        d, w, tq = self._aux
        x = self.x
        return {"omega_bit": x[1], "torque_string": self.p.C * (self.phi_top - x[0]),
                "torque_bit": tq, "wob": w, "depth_of_cut": d, "rop": x[3], "depth": x[2],
                "t_n": self.tn, "stuck": float(self.stuck), "off_bottom": float(d <= 0.0),
                "phi_bit": x[0], "phi_top": self.phi_top}

    def jacobian(self) -> dict[str, np.ndarray]:
        p = self.p
        A = np.zeros((4, 4))
        B = np.zeros((4, 4))
        Bu = np.zeros(4)
        if self.stuck:
            return {"A": A, "B": B, "Bu": Bu}
        A[0, 1] = 1.0
        A[2, 3] = 1.0
        A[1, 0] = -p.C / p.I
        d = self._aux[0]
        if d > 0.0:
            cs = self._contact_slope(self.x[3])
            A[1, 2] = -self.kt / p.I
            B[1, 2] = self.kt / p.I
            A[1, 3] = -self.tf * cs / p.I
            A[3, 2] = -self.kc / p.M
            B[3, 2] = self.kc / p.M
            A[3, 3] = -self.wf * cs / p.M
        return {"A": A, "B": B, "Bu": Bu}

    def delayed_state(self) -> np.ndarray:
        tn, ud, phid = self._delayed()
        return np.array([phid, np.nan, ud, np.nan])

    def get_state(self):
        return (self.t, list(self.x), self.phi_top, self.omega_top, self.wob_in, self.stuck,
                self.tn, list(self.ht), list(self.hphi), list(self.hu), self.head, self._aux)

    def set_state(self, s) -> None:
        (self.t, x, self.phi_top, self.omega_top, self.wob_in, self.stuck, self.tn, ht, hphi,
         hu, self.head, self._aux) = s
        self.x, self.ht, self.hphi, self.hu = list(x), list(ht), list(hphi), list(hu)

    def to_bytes(self) -> bytes:
        s = self.get_state()
        sc = np.array([s[0], *s[1], s[2], s[3], s[4], s[5], s[6], s[10], *s[11]])
        buf = io.BytesIO()
        np.savez(buf, sc=sc, ht=np.array(s[7]), hphi=np.array(s[8]), hu=np.array(s[9]))
        return buf.getvalue()

    def from_bytes(self, b: bytes) -> None:
        with np.load(io.BytesIO(b)) as z:
            sc = z["sc"]
            self.t = float(sc[0])
            self.x = [float(v) for v in sc[1:5]]
            self.phi_top, self.omega_top, self.wob_in = (float(v) for v in sc[5:8])
            self.stuck, self.tn, self.head = int(sc[8]), float(sc[9]), int(sc[10])
            self._aux = tuple(float(v) for v in sc[11:14])
            self.ht, self.hphi, self.hu = (z[k].tolist() for k in ("ht", "hphi", "hu"))
