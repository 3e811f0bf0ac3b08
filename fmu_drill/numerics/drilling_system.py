"""The drilling system in one process: top drive + distributed string + bit-rock model.

    TopDrive.omega_top        -> String.omega_top          [rad/s]
    String.torque_top         -> TopDrive.tau_string       [N m]
    String.omega_bottom       -> DrillBit.omega_top        [rad/s]
    DrillBit.torque_string    -> String.torque_bottom      [N m]

The bit model (:class:`~fmu_drill.numerics.drillbit_model.DrillBitModel`) keeps its own
torsional spring C and inertia I: they are the lowest, lumped part of the BHA. Coupling at a
fixed communication step h, Gauss-Seidel in the order top drive, string, bit (the order of the
two-FMU master): the top drive and the bit output states only, the string has feedthrough, so
the loop has no algebraic loop; after the bit's step the string's top torque is evaluated again
with the new bit torque (it changes it only for a string without cells). With a string of zero
length this is exactly today's top drive + DrillBit system.

Metrics (MODEL.md section 7) over the settled part: :func:`drilling_metrics`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, check_positive
from ..physics.coupled import OFF_BOTTOM_MODES, STUCK_MODES, SIParams
from ..physics.string import DrillString, StringPreset, load_string_preset
from ..physics.topdrive import CONTROLLERS, TopDrive, TopDriveParams
from .drillbit_model import DrillBitModel
from .metrics import fundamental_period
from .string_kernel import StringModel, modes

RECORD = ("omega_top", "tau_motor", "torque_top", "omega_string_bottom", "omega_bit",
          "torque_string", "torque_bit", "wob", "rop", "depth", "mode")
RECORD_UNITS = {"omega_top": "rad/s", "tau_motor": "N m", "torque_top": "N m",
                "omega_string_bottom": "rad/s", "omega_bit": "rad/s", "torque_string": "N m",
                "torque_bit": "N m", "wob": "N", "rop": "m/s", "depth": "m", "mode": "1"}


@dataclass
class SystemResult:
    """Samples at the communication points (t [s], columns of :data:`RECORD`)."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    step: float
    steps: int
    wall_time: float
    units: dict = field(default_factory=lambda: dict(RECORD_UNITS))

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]


def first_mode_hz(string: DrillString, end_inertia: float = 0.0, cells: int = 400) -> float:
    """First natural frequency [Hz] of the discretised string, top clamped (the drive holds
    the speed), ``end_inertia`` [kg m^2] at the bottom."""
    m = StringModel(string.with_(end_inertia=end_inertia, sections=tuple(
        s.__class__(s.length, s.od, s.id, s.material, 0.0, s.name) for s in string.sections)),
        cells=cells)
    return float(modes(m, 1)[0])


class DrillingSystem:
    """Top drive + string + bit, advanced by communication steps of ``step`` [s].

    string_dt: internal step of the string (cell travel time) [s], default = ``step`` (each
    communication step is one exact CFL-1 step); friction, h_bit: the bit model's friction
    law and internal step [s] (None: its default); perturbation: the bit model's initial
    history perturbation (0: steady drilling).
    """

    def __init__(self, string: DrillString, bit: SIParams, topdrive: TopDriveParams,
                 step: float = 1e-3, string_dt: float | None = None,
                 friction: str = "filippov", h_bit: float | None = None,
                 perturbation: float = 0.0):
        self.h = check_positive("step", step, "s")
        if not isinstance(bit, SIParams):
            raise ParameterError("bit", type(bit).__name__, "an SIParams")
        self.string = StringModel(string, dt=string_dt or self.h)
        self.bit = DrillBitModel(bit, friction=friction, h=h_bit, perturbation=perturbation)
        self.td = TopDrive(topdrive, omega0=bit.Omega0)
        self.bit_params = bit
        self.td_params = topdrive
        # steady drilling: bit torque T0, string twisted to carry it, drive preloaded
        t0 = self.bit.output_values()[1]
        self.string.set_steady(bit.Omega0, t0)
        self._tau_top = self.string.output_values()[0]
        self.td.preload(self._tau_top)
        self.t = 0.0
        self.k = 0  # communication steps taken (time = k h, no accumulated round-off)

    @classmethod
    def from_preset(cls, preset: str | StringPreset, controller: str = "softspeed",
                    rpm: float | None = None, wob: float | None = None, step: float = 1e-3,
                    **kw) -> DrillingSystem:
        """The system of a string preset (models/presets/strings); SoftSpeed's f_t defaults to
        the string's first mode (top clamped, the bit inertia I at the bottom) and Z of the
        controllers to the top section's impedance."""
        p = load_string_preset(preset) if isinstance(preset, str) else preset
        if controller not in CONTROLLERS:
            raise ParameterError("controller", controller, "one of " + ", ".join(CONTROLLERS))
        rpm = p.rpm if rpm is None else rpm
        omega = rpm * math.pi / 30.0
        bit = dict(p.bit)
        bit["Omega0"] = omega
        if wob is not None:
            bit["W0"] = wob
        bitp = SIParams(**bit)
        td = dict(p.topdrive)
        td.setdefault("Z", p.string.sections[0].Z)
        if "f_t" not in td:
            td["f_t"] = first_mode_hz(p.string, end_inertia=bitp.I)
        tdp = TopDriveParams(controller=controller, omega_sp=omega, **td)
        kw.setdefault("h_bit", min(step, bitp.t_star))  # one bit step per communication step
        return cls(p.string, bitp, tdp, step=step, **kw)

    # -- stepping ----------------------------------------------------------------------
    def step_once(self) -> None:
        """One communication step (Gauss-Seidel: top drive, string, bit)."""
        t1 = (self.k + 1) * self.h
        td, st, bit = self.td, self.string, self.bit
        td.step(self.h, self._tau_top)
        st.set_inputs(omega_top=td.omega)
        st.advance(t1)
        bit.set_inputs(st.omega_bottom())
        bit.advance(t1)
        st.set_inputs(torque_bottom=bit.output_values()[1])
        self._tau_top = st.torque_top()
        self.t = t1
        self.k += 1

    def run(self, t_end: float, record_every: int = 1) -> SystemResult:
        """Advance to ``t_end`` [s] (a multiple of the step from now), recording every
        ``record_every`` steps."""
        n = int(round((t_end - self.t) / self.h))
        if n < 1 or abs(self.t + n * self.h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ParameterError("t_end", t_end, f"the current time plus a positive multiple "
                                 f"of the step {self.h:g} s")
        every = max(1, int(record_every))
        rows = n // every + 1
        rec = np.zeros((rows, len(RECORD)))
        tt = np.zeros(rows)
        td, st, bit, h = self.td, self.string, self.bit, self.h
        t = self.t
        rec[0] = self._row()
        tt[0] = t
        tau_top = self._tau_top
        k0 = self.k
        w0 = time.perf_counter()
        r = 1
        for k in range(1, n + 1):
            t1 = (k0 + k) * h
            td.step(h, tau_top)
            st.omega_top = td.omega
            st.advance(t1)
            bit.set_inputs(st.omega_bottom())
            bit.advance(t1)
            ob = bit.output_values()
            st.torque_bottom = ob[1]
            tau_top = st.torque_top()
            t = t1
            if k % every == 0:
                self._tau_top, self.t, self.k = tau_top, t, k0 + k
                rec[r] = self._row(ob)
                tt[r] = t
                r += 1
        self._tau_top, self.t, self.k = tau_top, t, k0 + n
        wall = time.perf_counter() - w0
        data = {c: rec[:r, i].copy() for i, c in enumerate(RECORD)}
        return SystemResult(t=tt[:r], data=data, step=h * every, steps=n, wall_time=wall)

    def _row(self, ob=None) -> tuple:
        ob = self.bit.output_values() if ob is None else ob
        so = self.string.output_values()
        return (self.td.omega, self.td.tau_m, so[0], so[3], ob[0], ob[1], ob[2], ob[3], ob[5],
                ob[6], ob[12])

    # -- state (rollback) --------------------------------------------------------------
    def get_state(self):
        return (self.td.get_state(), self.string.get_state(), self.bit.get_state(),
                self._tau_top, self.t, self.k)

    def set_state(self, s) -> None:
        td, st, bit, self._tau_top, self.t, self.k = s
        self.td.set_state(td)
        self.string.set_state(st)
        self.bit.set_state(bit)


def drilling_metrics(res: SystemResult, a: float, settle: float = 0.5) -> dict:
    """MODEL.md section 7 over the last ``1 - settle`` of the run.

    ssi = (max - min omega_bit)/(2 mean omega_bit); stick_fraction, bounce_fraction: time
    fractions (from the bit mode); rop [m/s]; mse [Pa] = (mean(T_bit omega_bit) +
    mean(W rop))/(pi a^2 mean rop); stick_slip_period [s] (fundamental period of omega_bit
    when the bit sticks, else None); torque_range [N m] of the surface torque.
    """
    k = int(settle * (res.t.size - 1))
    w = res["omega_bit"][k:]
    rop = res["rop"][k:]
    mode = res["mode"][k:]
    mw = float(np.mean(w))
    mrop = float(np.mean(rop))
    mse = ((float(np.mean(res["torque_bit"][k:] * w)) + float(np.mean(res["wob"][k:] * rop)))
           / (math.pi * a * a * mrop) if mrop > 0 else math.inf)
    stick = float(np.mean(np.isin(mode, STUCK_MODES)))
    period = fundamental_period(w, res.step) if stick > 0 else math.nan
    tq = res["torque_top"][k:]
    return {"ssi": float((w.max() - w.min()) / (2 * mw)) if mw > 0 else math.inf,
            "stick_fraction": stick,
            "bounce_fraction": float(np.mean(np.isin(mode, OFF_BOTTOM_MODES))),
            "rop": mrop, "mse": mse, "omega_bit_mean": mw,
            "stick_slip_period": None if not math.isfinite(period) else period,
            "torque_range": float(tq.max() - tq.min())}


__all__ = ["DrillingSystem", "SystemResult", "drilling_metrics", "first_mode_hz", "RECORD"]
